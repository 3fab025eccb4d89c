"""The minimum-time point-to-point problem: data and validation, no JAX tracing.

    minimise t_f  subject to  xdot = f(x, u, load),  x(0) = (q0, qd0),  x(t_f) = (qf, qdf),
                              |q| <= q_max,  |qd| <= qd_max,  |u| <= u_max,  t_f in [tf_min, tf_max].

Units: q in rad, qd in rad/s, u in the model's control units (V or A), load in kg, times in s.
All checks run in :meth:`TimeOptimalProblem.__post_init__`, before anything is compiled.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from jaxocp.dynamics.base import Dynamics
from jaxocp.errors import JaxocpInputError
from jaxocp.lgl import MIN_POINTS

import numpy as np

MAX_NODES = 400


def _vector(name: str, value, size: int) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(size, float(arr))
    if arr.shape != (size,):
        raise JaxocpInputError(f"{name} must have {size} entries, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise JaxocpInputError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def _check_within(name: str, value: np.ndarray, limit: np.ndarray, limit_name: str, names) -> None:
    bad = np.nonzero(np.abs(value) > limit)[0]
    if bad.size:
        i = int(bad[0])
        raise JaxocpInputError(
            f"{name}[{i}] ({names[i]}) = {value[i]:.6g} is outside the bounds "
            f"[-{limit[i]:.6g}, {limit[i]:.6g}] given by {limit_name}"
        )


@dataclass(frozen=True, eq=False)
class TimeOptimalProblem:
    """A minimum-time point-to-point task for one robot.

    Attributes:
      dynamics: the right-hand side (MJX, closed form or FMU).
      nodes: number of LGL points (the paper's "nodes"), 3..400.
      q0, qf: start and goal joint positions (nq,) in rad.
      qd0, qdf: start and goal joint velocities (nq,) in rad/s (default 0).
      q_max: joint position bounds |q| <= q_max (nq,) in rad (default: the model's joint ranges).
      qd_max: joint speed bounds (nq,) in rad/s (default: the model's ``jaxocp_qd_max``).
      u_max: control bounds |u| <= u_max (nu,) in control units (default: the model's ctrlrange).
      load_kg: payload mass in kg (>= 0).
      tf_bounds: (min, max) final time in s.
      tf_guess: initial guess of t_f in s (default: 1.5 x the speed-limit lower bound max |qf - q0| / qd_max).
      name: label used in results.
    """

    dynamics: Dynamics
    nodes: int
    q0: np.ndarray
    qf: np.ndarray
    qd0: np.ndarray | None = None
    qdf: np.ndarray | None = None
    q_max: np.ndarray | None = None
    qd_max: np.ndarray | None = None
    u_max: np.ndarray | None = None
    load_kg: float = 0.0
    tf_bounds: tuple[float, float] = (1e-3, 100.0)
    tf_guess: float | None = None
    name: str = "problem"

    def __post_init__(self) -> None:
        dyn = self.dynamics
        if not isinstance(dyn, Dynamics):
            raise JaxocpInputError(f"dynamics must be a jaxocp Dynamics, got {type(dyn).__name__}")
        nq, nu = dyn.nq, dyn.nu
        if isinstance(self.nodes, bool) or not isinstance(self.nodes, int | np.integer):
            raise JaxocpInputError(f"nodes must be an integer in [{MIN_POINTS}, {MAX_NODES}], got {self.nodes!r}")
        if not MIN_POINTS <= self.nodes <= MAX_NODES:
            raise JaxocpInputError(f"nodes must be in [{MIN_POINTS}, {MAX_NODES}], got {self.nodes}")
        set_ = object.__setattr__
        set_(self, "nodes", int(self.nodes))

        defaults = {
            "q_max": None if dyn.q_range is None else np.max(np.abs(dyn.q_range), axis=1),
            "qd_max": dyn.qd_max,
            "u_max": None if dyn.ctrl_range is None else np.max(np.abs(dyn.ctrl_range), axis=1),
        }
        sizes = {"q0": nq, "qf": nq, "qd0": nq, "qdf": nq, "q_max": nq, "qd_max": nq, "u_max": nu}
        for key, size in sizes.items():
            value = getattr(self, key)
            if value is None:
                value = np.zeros(nq) if key in ("qd0", "qdf") else defaults[key]
            if value is None:
                raise JaxocpInputError(f"{key} is required: the model {dyn.name} does not define it")
            set_(self, key, _vector(key, value, size))
        for key in ("q_max", "qd_max", "u_max"):
            if np.any(getattr(self, key) <= 0):
                raise JaxocpInputError(f"{key} must be > 0 everywhere, got {getattr(self, key).tolist()}")
        names = dyn.joint_names
        _check_within("q0", self.q0, self.q_max, "q_max", names)
        _check_within("qf", self.qf, self.q_max, "q_max", names)
        _check_within("qd0", self.qd0, self.qd_max, "qd_max", names)
        _check_within("qdf", self.qdf, self.qd_max, "qd_max", names)

        load = float(self.load_kg) if np.ndim(self.load_kg) == 0 else np.nan
        if not np.isfinite(load) or load < 0:
            raise JaxocpInputError(f"load_kg must be a finite number >= 0 kg, got {self.load_kg!r}")
        if load != 0 and not dyn.has_payload:
            raise JaxocpInputError(f"load_kg must be 0: model {dyn.name} has no body named 'payload'")
        set_(self, "load_kg", load)

        lo, hi = (float(v) for v in self.tf_bounds)
        if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
            raise JaxocpInputError(f"tf_bounds must satisfy 0 < min < max (s), got {self.tf_bounds}")
        set_(self, "tf_bounds", (lo, hi))
        if self.tf_guess is not None:
            guess = float(self.tf_guess)
            if not (np.isfinite(guess) and lo <= guess <= hi):
                raise JaxocpInputError(f"tf_guess must be in tf_bounds [{lo}, {hi}] s, got {self.tf_guess}")
            set_(self, "tf_guess", guess)

    @property
    def tf_speed_bound(self) -> float:
        """Lower bound on t_f (s) from the speed limits alone: max_i |qf_i - q0_i| / qd_max_i."""
        return float(np.max(np.abs(self.qf - self.q0) / self.qd_max))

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

    @property
    def x_max(self) -> np.ndarray:
        """State bounds (q_max, qd_max), (2 nq,)."""
        return np.concatenate([self.q_max, self.qd_max])

    def replace(self, **changes) -> TimeOptimalProblem:
        """A copy with fields changed, validated again."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_mjcf(cls, path: str | Path, q0, qf, nodes: int = 20, **kwargs) -> TimeOptimalProblem:
        """A problem on any MJCF arm: bounds default to its joint ranges, ctrlrange and ``jaxocp_qd_max``."""
        from jaxocp.dynamics.mjx import from_mjcf

        return cls(dynamics=from_mjcf(path), nodes=nodes, q0=q0, qf=qf, **kwargs)
