"""The minimum-time point-to-point problem: data and validation, no JAX tracing.

    minimise t_f  subject to  xdot = f(x, u, load),  x(0) = (q0, qd0),  x(t_f) = (qf, qdf),
                              q_lo <= q <= q_hi,  qd_lo <= qd <= qd_hi,  u_lo <= u <= u_hi,  t_f in [tf_min, tf_max].

Units: q in rad, qd in rad/s, u in the model's control units (V or A), load in kg, times in s.
All checks run in :meth:`TimeOptimalProblem.__post_init__`, before anything is compiled.
"""

from __future__ import annotations

import dataclasses
from dataclasses import InitVar, dataclass
from functools import cached_property
from pathlib import Path

from jaxocp.dynamics.base import Dynamics
from jaxocp.errors import JaxocpInputError
from jaxocp.lgl import MIN_POINTS
from jaxocp.mesh import MAX_SEGMENT_POINTS, Mesh, node_batch

import numpy as np

MAX_NODES = 400
TF_BOUNDS = (1e-3, 100.0)
"""Default (min, max) final time in s: wide enough for any arm move; a tighter max is a duration the user gave."""
DEFAULT_EFFORT_WEIGHT = 1e-4
"""Effort weight (s) of problems on users' MJCF arms: on the 7-joint test arm at 15 nodes IPOPT then converges in
41 iterations (t_f +1.9e-6 s over the unregularised point, which stopped 'acceptable' after 524 iterations)."""
QD_HINT = "custom numeric jaxocp_qd_max (MJCF has no velocity limits: pass them, CLI --qd-max)"


def _vector(name: str, value, size: int) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    if arr.shape != (size,):
        raise JaxocpInputError(f"{name} must have {size} entries, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise JaxocpInputError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def _interval(name: str, value, size: int, names) -> np.ndarray:
    """Bounds as (size, 2) [lower, upper]: a scalar or (size,) v means [-v, v]; (size, 2) is taken as given."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise JaxocpInputError(f"{name} must be numbers, got {value!r}") from None
    if arr.ndim <= 1:
        half = _vector(name, arr, size)
        if np.any(half <= 0):
            raise JaxocpInputError(f"{name} must be > 0 everywhere (symmetric bounds [-v, v]), got {half.tolist()}")
        return np.stack([-half, half], axis=1)
    if arr.shape != (size, 2):
        raise JaxocpInputError(f"{name} must have shape ({size}, 2) ([lower, upper] per entry), got {arr.shape}")
    bad = np.nonzero(~np.all(np.isfinite(arr), axis=1))[0]
    if bad.size:
        i = int(bad[0])
        raise JaxocpInputError(
            f"{name}[{i}] ({names[i]}) = {arr[i].tolist()} is not finite: the model gives no limit there, so pass "
            f"finite [lower, upper] bounds for it"
        )
    bad = np.nonzero(arr[:, 0] >= arr[:, 1])[0]
    if bad.size:
        i = int(bad[0])
        raise JaxocpInputError(f"{name}[{i}] ({names[i]}) = {arr[i].tolist()} must satisfy lower < upper")
    return arr


def _check_within(
    name: str, value: np.ndarray, bounds: np.ndarray, bounds_name: str, names, degrees_file: str | None = None
) -> None:
    """``degrees_file``: the MJCF the bounds came from, when it gives angles in degrees (named in the error)."""
    bad = np.nonzero((value < bounds[:, 0]) | (value > bounds[:, 1]))[0]
    if bad.size:
        i = int(bad[0])
        note = ""
        if degrees_file:
            lo, hi = np.degrees(bounds[i])
            note = (
                f'; {degrees_file} gives angles in degrees (MuJoCo\'s default without <compiler angle="radian"/>), '
                f"so it reads this range as [{lo:.6g}, {hi:.6g}] deg; {name} is in rad"
            )
        raise JaxocpInputError(
            f"{name}[{i}] ({names[i]}) = {value[i]:.6g} is outside [{bounds[i, 0]:.6g}, {bounds[i, 1]:.6g}] "
            f"given by {bounds_name}{note}"
        )


_SHORTHAND = {"q_bounds": "q_max", "qd_bounds": "qd_max", "u_bounds": "u_max"}


@dataclass(frozen=True, eq=False)
class Waypoint:
    """A point a task passes on its way: joint positions ``q`` (nq,) in rad, passed with a free velocity, or
    held at rest (``stop``), or passed with the given velocity ``qd`` (nq,) in rad/s. ``dwell_s`` (s, with
    ``stop``) holds the arm at rest there that long (a leg of fixed duration whose controls hold the pose)."""

    q: np.ndarray
    qd: np.ndarray | None = None
    stop: bool = False
    dwell_s: float = 0.0

    @property
    def mode(self) -> str:
        """ "pass" (velocity free), "stop" (at rest) or "velocity" (the given qd)."""
        return "stop" if self.stop else ("velocity" if self.qd is not None else "pass")

    def fixed_qd(self) -> np.ndarray | None:
        """The velocity (nq,) rad/s the waypoint fixes, or None when it is free."""
        if self.stop:
            return np.zeros_like(self.q)
        return self.qd

    def to_dict(self) -> dict:
        qd = None if self.qd is None else self.qd.tolist()
        return {"q": self.q.tolist(), "mode": self.mode, "qd": qd, "dwell_s": self.dwell_s}


def _waypoint(j: int, value, nq: int, dyn: Dynamics) -> Waypoint:
    """A validated :class:`Waypoint` from a Waypoint, a dict ({"q", "qd", "stop", "dwell_s"}), a keyframe name or
    q itself."""
    if isinstance(value, Waypoint):
        q, qd, stop, dwell = value.q, value.qd, value.stop, value.dwell_s
    elif isinstance(value, dict):
        unknown = set(value) - {"q", "qd", "stop", "dwell_s"}
        if unknown or "q" not in value:
            raise JaxocpInputError(
                f"via[{j}] must give q (and optionally qd, stop or dwell_s), got keys {sorted(value)}"
            )
        q, qd, stop, dwell = value["q"], value.get("qd"), bool(value.get("stop", False)), value.get("dwell_s", 0.0)
    else:
        q, qd, stop, dwell = value, None, False, 0.0
    try:
        dwell = float(dwell or 0.0)
    except (TypeError, ValueError):
        raise JaxocpInputError(f"via[{j}].dwell_s must be a number of seconds, got {dwell!r}") from None
    if not (np.isfinite(dwell) and dwell >= 0.0):
        raise JaxocpInputError(f"via[{j}].dwell_s must be a finite time >= 0 s, got {dwell!r}")
    if dwell > 0.0 and not stop:
        raise JaxocpInputError(f"via[{j}]: a dwell (dwell_s = {dwell:g} s) holds the arm at rest: give stop too")
    if isinstance(q, str):
        q = _keyframe(dyn, f"via[{j}]", q)
    q = _vector(f"via[{j}].q", q, nq)
    if qd is not None:
        if stop:
            raise JaxocpInputError(f"via[{j}]: give stop or a velocity qd, not both (stop means qd = 0)")
        qd = _vector(f"via[{j}].qd", qd, nq)
    return Waypoint(q, qd, bool(stop), dwell)


@dataclass(frozen=True, eq=False)
class TimeOptimalProblem:
    """A minimum-time point-to-point task for one robot.

    Bounds are intervals: ``q_bounds`` (nq, 2) [lower, upper] in rad (m for slide joints), ``qd_bounds``
    (nq, 2) in rad/s, ``u_bounds`` (nu, 2) in control units. Each also accepts a scalar or an (n,) vector v for
    the symmetric [-v, v], and the keywords ``q_max``, ``qd_max``, ``u_max`` are that shorthand.

    Attributes:
      dynamics: the right-hand side (MJX, closed form or FMU).
      nodes: number of LGL points (the paper's "nodes"), 3..400.
      q0, qf: start and goal joint positions (nq,) in rad; an MJCF keyframe name as ``"key:NAME"``.
      qd0, qdf: start and goal joint velocities (nq,) in rad/s (default 0).
      q_bounds: joint position bounds (default: the model's joint ranges).
      qd_bounds: joint velocity bounds (default: +-``jaxocp_qd_max`` of the model).
      u_bounds: control bounds (default: the model's actuator input bounds, see ``dynamics.actuators``).
      load_kg: payload mass in kg (>= 0).
      tf_bounds: (min, max) final time in s; min = max fixes the duration (with effort_weight > 0: the motion
        of least control effort that takes exactly that long).
      tf_guess: initial guess of t_f in s (default: 1.5 x the speed-limit lower bound).
      name: label used in results.
      jerk_max: optional jerk limit (nq,) in rad/s^3 (m/s^3), a scalar for all joints: |d^2 qd/dt^2| of the
        planned motion, enforced between the nodes too (see :mod:`jaxocp.transcription.paths`; solver "ipopt").
      udot_max: optional control-rate limit (nu,) in control units/s (V/s, A/s, N m/s), likewise.
      mesh: optional multi-segment LGL mesh (:class:`jaxocp.mesh.Mesh`: points per segment and the initial
        split of t_f; the breakpoints are free, solver "ipopt"); ``nodes`` is then its node total. A
        one-segment mesh is the same as ``nodes`` alone. :func:`jaxocp.refine` builds meshes adaptively.
      via: waypoints between q0 and qf (:class:`Waypoint`, or q vectors passed with a free velocity): the task
        is q0 -> via[0] -> ... -> qf in one NLP, one LGL segment of ``nodes`` points per leg (the mesh, built
        from them), q and qd continuous at the junctions, each leg's duration free, their sum minimised
        (solver "ipopt"). ``nodes`` is then the count per leg; the problem's ``nodes`` becomes the total.
      collision: collision avoidance from the model's own geoms (:class:`jaxocp.Collision`, see
        :mod:`jaxocp.collision`): "auto" (default: on when the MJCF has geoms that can meet), True or a dict of
        settings ({"margin_m": 0.01, ...}), or False. Every kept pair stays ``margin_m`` (m) apart along the
        exported trajectory (solver "ipopt"); resolved to a :class:`jaxocp.Collision` or None.
      effort_weight: weight (s) of the mean squared scaled control added to t_f (0: pure minimum time). A small
        weight makes the controls unique where t_f leaves them free (non-critical joints), which IPOPT and ipm
        need to converge on many-joint arms; it raises t_f by at most ``effort_weight`` s over the minimum
        (the term is <= 1). :func:`from_mjcf` problems default to :data:`DEFAULT_EFFORT_WEIGHT`.
    """

    dynamics: Dynamics
    nodes: int
    q0: np.ndarray
    qf: np.ndarray
    qd0: np.ndarray | None = None
    qdf: np.ndarray | None = None
    q_bounds: np.ndarray | None = None
    qd_bounds: np.ndarray | None = None
    u_bounds: np.ndarray | None = None
    load_kg: float = 0.0
    tf_bounds: tuple[float, float] = TF_BOUNDS
    tf_guess: float | None = None
    name: str = "problem"
    effort_weight: float = 0.0
    jerk_max: np.ndarray | None = None
    udot_max: np.ndarray | None = None
    mesh: Mesh | None = None
    via: tuple[Waypoint, ...] = ()
    collision: object = "auto"
    q_max: InitVar[np.ndarray | float | None] = None
    qd_max: InitVar[np.ndarray | float | None] = None
    u_max: InitVar[np.ndarray | float | None] = None

    def __post_init__(self, q_max=None, qd_max=None, u_max=None) -> None:
        dyn = self.dynamics
        if not isinstance(dyn, Dynamics):
            raise JaxocpInputError(f"dynamics must be a jaxocp Dynamics, got {type(dyn).__name__}")
        nq, nu = dyn.nq, dyn.nu
        if self.mesh is not None:
            mesh = self.mesh if isinstance(self.mesh, Mesh) else _mesh_from(self.mesh)
            object.__setattr__(self, "mesh", mesh if mesh.segments > 1 else None)
            object.__setattr__(self, "nodes", mesh.n)
        if isinstance(self.nodes, bool) or not isinstance(self.nodes, int | np.integer):
            raise JaxocpInputError(f"nodes must be an integer in [{MIN_POINTS}, {MAX_NODES}], got {self.nodes!r}")
        if not MIN_POINTS <= self.nodes <= MAX_NODES:
            raise JaxocpInputError(
                f"nodes must be in [{MIN_POINTS}, {MAX_NODES}], got {self.nodes}"
                + (f" ({memory_estimate(self.nodes, 2 * nq, nu)})" if self.nodes > MAX_NODES else "")
            )
        set_ = object.__setattr__
        set_(self, "nodes", int(self.nodes))

        q_range_of_model = self.q_bounds is None and q_max is None
        shorthand = {"q_bounds": q_max, "qd_bounds": qd_max, "u_bounds": u_max}
        defaults = {"q_bounds": dyn.q_range, "qd_bounds": dyn.qd_max, "u_bounds": dyn.ctrl_range}
        sources = {
            "q_bounds": "the model's joint ranges",
            "qd_bounds": f"the model's {QD_HINT}",
            "u_bounds": "the model's actuator limits",
        }
        labels = {"q_bounds": dyn.joint_names, "qd_bounds": dyn.joint_names, "u_bounds": dyn.actuator_names}
        for key, size in (("q_bounds", nq), ("qd_bounds", nq), ("u_bounds", nu)):
            value, short = getattr(self, key), shorthand[key]
            if value is not None and short is not None:
                raise JaxocpInputError(f"give {key} or its shorthand {_SHORTHAND[key]}, not both")
            label = key
            if value is None and short is not None:
                value, label = short, _SHORTHAND[key]
            if value is None:
                value = defaults[key]
                if value is None:
                    raise JaxocpInputError(
                        f"{key} is required: the model {dyn.name} does not define it ({sources[key]}); pass "
                        f"{key}=[[lo, hi], ...] or {_SHORTHAND[key]}=..."
                    )
            set_(self, key, _interval(label, value, size, labels[key]))

        names = dyn.joint_names
        for key in ("q0", "qf"):
            value = getattr(self, key)
            if isinstance(value, str):
                value = _keyframe(dyn, key, value)
            set_(self, key, _vector(key, value, nq))
        for key in ("qd0", "qdf"):
            value = getattr(self, key)
            set_(self, key, _vector(key, np.zeros(nq) if value is None else value, nq))
        from_degrees = dyn.mjcf_degrees and q_range_of_model
        degrees_file = (dyn.mjcf_path.name if dyn.mjcf_path else "the MJCF") if from_degrees else None
        _check_within("q0", self.q0, self.q_bounds, "q_bounds", names, degrees_file)
        _check_within("qf", self.qf, self.q_bounds, "q_bounds", names, degrees_file)
        _check_within("qd0", self.qd0, self.qd_bounds, "qd_bounds", names)
        _check_within("qdf", self.qdf, self.qd_bounds, "qd_bounds", names)

        load = float(self.load_kg) if np.ndim(self.load_kg) == 0 else np.nan
        if not np.isfinite(load) or load < 0:
            raise JaxocpInputError(f"load_kg must be a finite number >= 0 kg, got {self.load_kg!r}")
        if load != 0 and not dyn.has_payload:
            raise JaxocpInputError(
                f"load_kg must be 0: model {dyn.name} has no payload body (name one with payload_body=...)"
            )
        set_(self, "load_kg", load)

        lo, hi = (float(v) for v in self.tf_bounds)
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo <= hi):
            raise JaxocpInputError(f"tf_bounds must satisfy 0 < min <= max (s), got {self.tf_bounds}")
        set_(self, "tf_bounds", (lo, hi))
        weight = float(self.effort_weight) if np.ndim(self.effort_weight) == 0 else np.nan
        if not (np.isfinite(weight) and 0.0 <= weight <= 1.0):
            raise JaxocpInputError(f"effort_weight must be in [0, 1] s, got {self.effort_weight!r}")
        set_(self, "effort_weight", weight)
        if lo == hi and weight == 0.0:
            raise JaxocpInputError(
                f"a fixed duration (tf_bounds min = max = {lo:g} s) needs the effort objective: effort_weight > 0 "
                "(e.g. 1.0), else every feasible motion is optimal"
            )
        for key, size in (("jerk_max", nq), ("udot_max", nu)):
            value = getattr(self, key)
            if value is None:
                continue
            try:
                value = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError):
                raise JaxocpInputError(f"{key} must be numbers, got {value!r}") from None
            arr = _vector(key, value, size)
            if np.any(arr <= 0):
                raise JaxocpInputError(f"{key} must be > 0 everywhere, got {arr.tolist()}")
            set_(self, key, arr)
        if self.tf_guess is not None:
            guess = float(self.tf_guess)
            if not (np.isfinite(guess) and lo <= guess <= hi):
                raise JaxocpInputError(f"tf_guess must be in tf_bounds [{lo}, {hi}] s, got {self.tf_guess}")
            set_(self, "tf_guess", guess)
        self._check_via()
        self._check_collision()

    def _check_collision(self) -> None:
        from jaxocp.collision.options import resolve

        col = resolve(self.collision, self)
        object.__setattr__(self, "collision", col)

    def _check_via(self) -> None:
        """Validate the waypoints and give the task its legs' mesh (one segment of ``nodes`` points per leg)."""
        via = self.via
        if via is None or isinstance(via, str | bytes | Waypoint) or not hasattr(via, "__len__"):
            raise JaxocpInputError(f"via must be a list of waypoints, got {via!r}")
        dyn, names = self.dynamics, self.dynamics.joint_names
        points = tuple(_waypoint(j, w, dyn.nq, dyn) for j, w in enumerate(via))
        object.__setattr__(self, "via", points)
        if not points:
            return
        if self.has_path_limits:
            raise JaxocpInputError("jerk_max and udot_max work on one LGL segment: leave them out of a task with via")
        for j, w in enumerate(points):
            _check_within(f"via[{j}].q", w.q, self.q_bounds, "q_bounds", names)
            if w.qd is not None:
                _check_within(f"via[{j}].qd", w.qd, self.qd_bounds, "qd_bounds", names)
        legs = len(self.leg_kinds())
        if self.mesh is None:
            if not MIN_POINTS <= self.nodes <= MAX_SEGMENT_POINTS:
                raise JaxocpInputError(
                    f"nodes (per leg, with via) must be in [{MIN_POINTS}, {MAX_SEGMENT_POINTS}], got {self.nodes}"
                )
            if legs * self.nodes > MAX_NODES:
                raise JaxocpInputError(
                    f"{legs} legs x {self.nodes} nodes = {legs * self.nodes} nodes, more than {MAX_NODES}: "
                    "fewer nodes per leg"
                )
            bounds = np.asarray([max(b, 1e-3) for b in self.leg_speed_bounds()])
            points = tuple(MIN_POINTS if kind == "dwell" else self.nodes for kind in self.leg_kinds())
            object.__setattr__(self, "mesh", Mesh(points, tuple(bounds / bounds.sum())))
            object.__setattr__(self, "nodes", self.mesh.n)
        elif self.mesh.segments != legs:
            raise JaxocpInputError(
                f"the mesh has {self.mesh.segments} segments but the task has {legs} legs (one per via point + 1, "
                "and one per dwell)"
            )

    def knot_waypoints(self) -> list[int | None]:
        """For each of the task's fixed points in order (:meth:`knots`), the waypoint it is (None: q0 or qf); a
        waypoint with a dwell is two points, the dwell's start and end."""
        out: list[int | None] = [None]
        for j, w in enumerate(self.via):
            out += [j, j] if w.dwell_s > 0 else [j]
        return [*out, None]

    def knots(self) -> tuple[np.ndarray, np.ndarray]:
        """The task's fixed points in order: positions (K+2, nq) rad and velocities (K+2, nq) rad/s of q0, the
        waypoints (twice where the arm dwells) and qf (a waypoint's free velocity as NaN)."""
        nan = np.full(self.dynamics.nq, np.nan)
        q, qd = [self.q0], [self.qd0]
        for j in self.knot_waypoints()[1:-1]:
            w = self.via[j]
            q.append(w.q)
            qd.append(nan if w.fixed_qd() is None else w.fixed_qd())
        return np.stack([*q, self.qf]), np.stack([*qd, self.qdf])

    def leg_kinds(self) -> list[str]:
        """Per leg between consecutive :meth:`knots`: "move", or "dwell" (held at rest at a waypoint)."""
        idx = self.knot_waypoints()
        return ["dwell" if a is not None and a == b else "move" for a, b in zip(idx[:-1], idx[1:], strict=True)]

    def leg_speed_bounds(self) -> list[float]:
        """Per leg, the shortest duration (s) the joint speed limits allow for the distance it travels (a dwell:
        its duration)."""
        q, _ = self.knots()
        idx = self.knot_waypoints()
        return [
            self.via[idx[k]].dwell_s if kind == "dwell" else _speed_time(q[k + 1] - q[k], self.qd_bounds)
            for k, kind in enumerate(self.leg_kinds())
        ]

    # ---- bounds as vectors ---------------------------------------------------------------------------------
    @property
    def x_lower(self) -> np.ndarray:
        """State lower bounds (q, qd), (2 nq,)."""
        return np.concatenate([self.q_bounds[:, 0], self.qd_bounds[:, 0]])

    @property
    def x_upper(self) -> np.ndarray:
        """State upper bounds (q, qd), (2 nq,)."""
        return np.concatenate([self.q_bounds[:, 1], self.qd_bounds[:, 1]])

    @property
    def u_lower(self) -> np.ndarray:
        return self.u_bounds[:, 0].copy()

    @property
    def u_upper(self) -> np.ndarray:
        return self.u_bounds[:, 1].copy()

    @property
    def bounds_key(self) -> tuple:
        """The state and control bounds as one hashable tuple: what compiled solves depend on besides model and
        nodes (they scale the variables). The t_f bounds and the effort weight are traced task data."""
        x, u = (tuple(self.x_lower), tuple(self.x_upper)), (tuple(self.u_lower), tuple(self.u_upper))
        path = tuple(None if v is None else tuple(v) for v in (self.jerk_max, self.udot_max))
        key = (x, u) if path == (None, None) else (x, u, path)
        return key if self.mesh is None else (*key, ("mesh", self.mesh.points))

    @property
    def tf_fixed(self) -> bool:
        """Whether the duration is given (tf_bounds min = max): the task then minimises the control effort."""
        return self.tf_bounds[0] == self.tf_bounds[1]

    @property
    def has_path_limits(self) -> bool:
        """Whether the plan has jerk or control-rate limits (inequality rows on the LGL polynomial)."""
        return self.jerk_max is not None or self.udot_max is not None

    @property
    def free_breakpoints(self) -> bool:
        """Whether the NLP moves segment junctions: a mesh of free durations, not the legs of a waypoint task. Its
        segments' polynomials then get bound rows and export clamped (:mod:`jaxocp.transcription.paths`)."""
        return self.mesh is not None and not self.via and self.mesh.free_durations

    @cached_property
    def node_mesh(self) -> Mesh:
        """The LGL mesh: ``mesh``, or one segment of ``nodes`` points (made once: the solvers' callbacks ask for
        it at every evaluation)."""
        return self.mesh if self.mesh is not None else Mesh.single(self.nodes)

    @property
    def node_batch(self) -> int:
        """Nodes per evaluation of the model's node functions (see :func:`jaxocp.mesh.node_batch`)."""
        return node_batch(self.nodes, self.node_mesh.segments)

    @property
    def tf_speed_bound(self) -> float:
        """Lower bound on t_f (s) from the speed limits alone: max_i (qf_i - q0_i) / qd_upper_i for a joint moving
        up (|.| / |qd_lower_i| moving down); with waypoints the sum of the legs' bounds."""
        if self.via:
            return float(sum(self.leg_speed_bounds()))
        return _speed_time(self.qf - self.q0, self.qd_bounds)

    @property
    def tf_initial(self) -> float:
        """Initial guess of t_f (s): ``tf_guess`` or 1.5 x :attr:`tf_speed_bound` (1 s for a rest-to-rest no-op)."""
        if self.tf_guess is not None:
            return self.tf_guess
        lo, hi = self.tf_bounds
        bound = self.tf_speed_bound
        return float(np.clip(1.5 * bound if bound > 0 else 1.0, lo, hi))

    @property
    def x0(self) -> np.ndarray:
        """Start state (q0, qd0), (2 nq,)."""
        return np.concatenate([self.q0, self.qd0])

    @property
    def xf(self) -> np.ndarray:
        """Goal state (qf, qdf), (2 nq,)."""
        return np.concatenate([self.qf, self.qdf])

    def replace(self, **changes) -> TimeOptimalProblem:
        """A copy with fields changed, validated again (``q_max``/``qd_max``/``u_max`` replace the bounds)."""
        for key, short in _SHORTHAND.items():
            if short in changes and key not in changes:
                changes[key] = None
            changes.setdefault(short, None)  # else dataclasses.replace reads the property of that name
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_mjcf(
        cls,
        path: str | Path,
        q0,
        qf,
        nodes: int = 20,
        payload_body: str | None = None,
        lock: tuple[str, ...] = (),
        **kwargs,
    ) -> TimeOptimalProblem:
        """A problem on any MJCF arm (see :func:`jaxocp.from_mjcf`): bounds default to its joint ranges, its
        actuators' input bounds and ``jaxocp_qd_max``; ``q0``/``qf`` may name keyframes (``"key:home"``)."""
        from jaxocp.dynamics.mjx import from_mjcf

        dyn = from_mjcf(path, payload_body=payload_body, lock=tuple(lock))
        kwargs.setdefault("name", dyn.name)
        kwargs.setdefault("effort_weight", DEFAULT_EFFORT_WEIGHT)
        return cls(dynamics=dyn, nodes=nodes, q0=q0, qf=qf, **kwargs)


def _speed_time(dq: np.ndarray, qd_bounds: np.ndarray) -> float:
    """The shortest time (s) to move each joint by dq (rad) at its speed limit, the slowest joint's."""
    speed = np.where(dq >= 0, qd_bounds[:, 1], -qd_bounds[:, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dq == 0, 0.0, np.abs(dq) / np.maximum(speed, 0.0))
    return float(np.max(t))


def _mesh_from(value) -> Mesh:
    if isinstance(value, dict) and {"points", "fractions"} <= set(value) <= {"points", "fractions", "free_durations"}:
        return Mesh(tuple(value["points"]), tuple(value["fractions"]), value.get("free_durations", True))
    raise JaxocpInputError(f"mesh must be a jaxocp.mesh.Mesh or {{'points': [...], 'fractions': [...]}}, got {value!r}")


def memory_estimate(nodes: int, nx: int, nu: int) -> str:
    """Size of the NLP at ``nodes`` LGL points, in words: variables and the ipm's dense KKT matrix (GiB)."""
    nz = 1 + (nodes - 2) * nx + nodes * nu
    m = nodes * nx
    gib = 8.0 * (nz + m) ** 2 / 2**30
    return f"{nz} variables, {m} defects; the interior point's dense KKT matrix alone would take {gib:.3g} GiB"


def _symmetric(key: str, short: str):
    def get(self: TimeOptimalProblem) -> np.ndarray:
        b = getattr(self, key)
        if not np.array_equal(b[:, 0], -b[:, 1]):
            raise AttributeError(f"{short} is only defined for symmetric bounds; {key} is {b.tolist()}")
        return b[:, 1].copy()

    get.__doc__ = f"The symmetric bound v of ``{key} = [-v, v]`` (AttributeError if the bounds are asymmetric)."
    return property(get)


for _key, _short in _SHORTHAND.items():  # after the dataclass: __init__ keeps the InitVar shorthand keywords
    setattr(TimeOptimalProblem, _short, _symmetric(_key, _short))


def _keyframe(dyn: Dynamics, field_name: str, text: str) -> np.ndarray:
    """q of ``"key:NAME"`` from the model's keyframes."""
    if not text.startswith("key:"):
        raise JaxocpInputError(f"{field_name} must be {dyn.nq} numbers or 'key:NAME' (an MJCF keyframe), got {text!r}")
    name = text[4:]
    if name not in dyn.keyframes:
        raise JaxocpInputError(
            f"{field_name}: model {dyn.name} has no keyframe {name!r}; keyframes: {sorted(dyn.keyframes)}"
        )
    return np.asarray(dyn.keyframes[name], dtype=np.float64)
