"""Solver choices as objects that carry their options and what they can do, in the manner of diffrax's solvers:
``jaxocp.solve(problem, solver=jaxocp.IPM(IPMOptions(max_iter=500)))``. The strings "ipopt", "ipm" and "al"
remain as aliases of the default objects (the CLI's ``--solver``). What a backend cannot do is refused here, in
one place, before anything is compiled."""

from __future__ import annotations

import abc
import dataclasses
from dataclasses import dataclass, field
from typing import ClassVar

from jaxocp.dynamics.base import JACOBIANS, check_hessian
from jaxocp.errors import JaxocpInputError
from jaxocp.problem import TimeOptimalProblem
from jaxocp.solvers import phases
from jaxocp.solvers.al import ALOptions, run_al
from jaxocp.solvers.ipm import MU_ORACLES, MU_STRATEGIES, IPMOptions, chosen_jacobian, run_ipm
from jaxocp.solvers.ipopt import IpoptOptions, choose_jacobian, compile_ahead, run_ipopt
from jaxocp.transcription import Transcription
from jaxocp.verify import Outcome

import jax
import numpy as np


@dataclass(frozen=True)
class Solver(abc.ABC):
    """A backend with its options. Class attributes state its capabilities:

    * ``inequality_rows``: jerk and control-rate limits (path rows) and multi-segment meshes (free durations);
    * ``clearance_rows``: collision avoidance (the clearance rows of :mod:`jaxocp.transcription.clearance`);
    * ``batched``: many tasks in one compiled call (:func:`jaxocp.solve_batch`);
    * ``effort_phase_auto``: whether ``effort_phase="auto"`` runs phase 2 for arms of six or more joints;
    * ``effort_tol``: the default relative t_f tolerance of phase 2.
    """

    name: ClassVar[str] = ""
    options_type: ClassVar[type] = object
    inequality_rows: ClassVar[bool] = False
    clearance_rows: ClassVar[bool] = False
    batched: ClassVar[bool] = False
    effort_phase_auto: ClassVar[bool] = True
    effort_tol: ClassVar[float] = phases.EFFORT_PHASE_TOL

    def __init_subclass__(cls, **capabilities) -> None:
        """A backend's class states its name, options type and capabilities as class keywords."""
        super().__init_subclass__()
        for key, value in capabilities.items():
            setattr(cls, key, value)

    def __post_init__(self) -> None:
        if not isinstance(self.options, self.options_type):
            raise JaxocpInputError(
                f"options for solver {self.name!r} must be {self.options_type.__name__}, "
                f"got {type(self.options).__name__}"
            )
        if hasattr(self.options, "hessian"):  # IPMOptions is a NamedTuple: it cannot check itself
            check_hessian(self.options.hessian, f"{self.options_type.__name__}.hessian")
        ipm = isinstance(self.options, IPMOptions)
        if ipm and self.options.jacobian not in JACOBIANS:
            raise JaxocpInputError(
                f"IPMOptions.jacobian must be one of {list(JACOBIANS)}, got {self.options.jacobian!r}"
            )
        if ipm and self.options.mu_strategy not in MU_STRATEGIES:
            raise JaxocpInputError(
                f"IPMOptions.mu_strategy must be one of {list(MU_STRATEGIES)}, got {self.options.mu_strategy!r}"
            )
        if ipm and self.options.mu_oracle not in MU_ORACLES:
            raise JaxocpInputError(
                f"IPMOptions.mu_oracle must be one of {list(MU_ORACLES)}, got {self.options.mu_oracle!r}"
            )
        if ipm and not (isinstance(self.options.refine_steps, int) and 0 <= self.options.refine_steps <= 20):
            raise JaxocpInputError(
                f"IPMOptions.refine_steps must be an integer in [0, 20], got {self.options.refine_steps!r}"
            )
        tol = self.options.refine_tol if ipm else None
        if ipm and not (isinstance(tol, (int, float)) and not isinstance(tol, bool) and 0 <= tol < 1):
            raise JaxocpInputError(
                f"IPMOptions.refine_tol must be a residual ratio in [0, 1) (0: always refine_steps steps), "
                f"got {self.options.refine_tol!r}"
            )
        if ipm and self.options.jacobian == "reverse" and self.options.hessian != "differences":
            raise JaxocpInputError("IPMOptions.jacobian 'reverse' needs hessian 'differences' (its lanes)")

    def check(self, problem: TimeOptimalProblem) -> None:
        """Refuse what this backend cannot solve (one clear line, before any compile)."""
        if problem.has_path_limits and not self.inequality_rows:
            raise JaxocpInputError(f"jerk_max and udot_max need solver 'ipopt' (inequality rows), got {self.name!r}")
        if problem.mesh is not None and not self.inequality_rows:
            raise JaxocpInputError(f"a multi-segment mesh needs solver 'ipopt' (its segment rows), got {self.name!r}")
        if problem.mesh is not None and problem.has_path_limits:
            raise JaxocpInputError("jerk_max and udot_max work on one LGL segment: leave out the mesh")
        if problem.collision is not None and problem.collision.active and not self.clearance_rows:
            raise JaxocpInputError(
                f"collision avoidance (clearance rows for {len(problem.collision.kept)} geom pairs) needs solver "
                f"'ipopt' or 'ipm', got {self.name!r}; pass collision=False (CLI --no-collision) to plan without it"
            )
        if problem.tf_fixed and not self.inequality_rows:
            raise JaxocpInputError(f"a fixed duration (tf_bounds min = max) needs solver 'ipopt', got {self.name!r}")

    def prepare(self, problem: TimeOptimalProblem) -> None:
        """Start what can be compiled before the problem's transcription is built (nothing by default)."""
        return None

    def for_problem(self, problem: TimeOptimalProblem) -> Solver:
        """This backend with the choices its options leave to the problem made (itself by default): what one
        solve call uses for every run it makes."""
        return self

    @property
    def probe_jacobian(self) -> str:
        """The node Jacobians the transcription's sparsity probe takes (those this backend compiles anyway)."""
        return "forward"

    @abc.abstractmethod
    def run(self, tr: Transcription, z0: np.ndarray | None, lam0: np.ndarray | None):
        """One backend run from z0 (and the defect multipliers lam0 where it takes them): a RawResult."""

    def rescue(self, result: Outcome) -> Outcome:
        """What follows a run that stopped just short (the warm IPOPT restart, where it applies)."""
        return result


@dataclass(frozen=True)
class IPOPT(Solver, name="ipopt", options_type=IpoptOptions, inequality_rows=True, clearance_rows=True):
    """IPOPT with sparse JAX derivatives (exact gradients, the Hessian by their differences or exactly): the
    reference; the only backend with every kind of inequality row."""

    options: IpoptOptions = field(default_factory=IpoptOptions)

    def prepare(self, problem):
        compile_ahead(problem, self.options)

    def for_problem(self, problem):
        return dataclasses.replace(self, options=choose_jacobian(problem, self.options))

    @property
    def probe_jacobian(self) -> str:
        return "reverse" if self.options.jacobian == "reverse" else "forward"

    def run(self, tr, z0, lam0):
        return run_ipopt(tr, z0=z0, options=self.options, lam0=lam0)

    def rescue(self, result: Outcome) -> Outcome:
        return phases.ipopt_restart(result, self.options, same_rows=True)


@dataclass(frozen=True)
class IPM(
    Solver,
    name="ipm",
    options_type=IPMOptions,
    clearance_rows=True,
    batched=True,
    effort_tol=phases.EFFORT_PHASE_TOL_IPM,
):
    """The JAX primal-dual interior point: one compiled function per structure, batched by ``solve_batch``;
    clearance rows as slack equalities (:mod:`jaxocp.transcription.slacks`)."""

    options: IPMOptions = field(default_factory=IPMOptions)

    def for_problem(self, problem):
        return dataclasses.replace(self, options=chosen_jacobian(self.options, jax.default_backend()))

    @property
    def probe_jacobian(self) -> str:
        """The ipm's step holds its own derivatives: the probe reads f alone (no other executable compiled)."""
        return "values"

    def run(self, tr, z0, lam0):
        return run_ipm(tr, z0=z0, lam0=lam0, options=self.options)

    def rescue(self, result: Outcome) -> Outcome:
        return phases.ipopt_rescue(result)


@dataclass(frozen=True)
class AL(Solver, name="al", options_type=ALOptions, effort_phase_auto=False):
    """Augmented Lagrangian with jaxopt's L-BFGS-B: fast and approximate (stalls within 0.2-2 % of the optimum,
    and says so); no multipliers, no effort phase."""

    options: ALOptions = field(default_factory=ALOptions)

    def run(self, tr, z0, lam0):
        return run_al(tr, z0=z0, options=self.options)


SOLVERS = {cls.name: cls for cls in (IPOPT, IPM, AL)}
"""The string aliases of the solver objects."""


def as_solver(solver: str | Solver, options=None) -> Solver:
    """The solver object for ``solver`` (an alias or an object) and, with an alias, ``options``."""
    if isinstance(solver, Solver):
        if options is not None:
            raise JaxocpInputError("pass options inside the solver object (e.g. jaxocp.IPM(IPMOptions(...)))")
        return solver
    if solver not in SOLVERS:
        raise JaxocpInputError(f"unknown solver {solver!r}; available: {list(SOLVERS)}")
    cls = SOLVERS[solver]
    return cls() if options is None else cls(options)
