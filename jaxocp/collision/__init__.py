"""Collision avoidance from an MJCF model's own geoms (see :class:`jaxocp.Collision`).

:mod:`~jaxocp.collision.scene` finds the pairs MuJoCo would collide (C MuJoCo), :mod:`~jaxocp.collision.distance`
gives their signed distances as JAX functions of q, :mod:`jaxocp.transcription.clearance` turns them into
constraint rows on the exported trajectory, :mod:`~jaxocp.collision.check` measures every pair densely on a plan,
and :mod:`~jaxocp.collision.rounds` solves from clear starts in rounds until that check passes.
"""
