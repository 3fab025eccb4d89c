"""What a backend returns: the point it stopped at and its own word on it, before any verification."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

from jaxocp.problem import TimeOptimalProblem
from jaxocp.transcription import Transcription

import numpy as np


class Status(enum.Enum):
    """A backend's own verdict on the point it returns (jaxocp's verification decides the final status)."""

    SOLVED = "converged"
    """Its tolerances were met (IPOPT status 0, the ipm's KKT test, the AL's defect tolerance)."""
    ACCEPTABLE = "acceptable"
    """IPOPT's "solved to acceptable level", or the ipm's best iterate within ``acceptable_tol``."""
    MAX_ITERATIONS = "max_iterations"
    INFEASIBLE = "infeasible"
    MAX_CPU_TIME = "max_cpu_time"
    FAILED = "failed"
    """Anything else; :attr:`RawResult.message` says what."""


@dataclass(frozen=True, eq=False)
class RawResult:
    """One backend run on one transcription.

    Attributes:
      transcription: the NLP that was solved (its problem may be a phase's, e.g. t_f pinned for the effort
        phase).
      problem: the problem the result answers (the user's; usually ``transcription.problem``).
      solver: "ipopt", "ipm", "al", or a combination such as "ipm+ipopt" after a restart.
      z: the NLP point (nz,); multipliers: the defect rows' multipliers (n nx,) or None.
      status: the backend's verdict; message: its detail for :attr:`Status.FAILED`.
      iterations, wall_s (s, after compile), compile_s (s): how it was obtained.
      counters: the backend's own figures (IPOPT's status code, the ipm's KKT error, ...) and timings (s).
      row_multipliers: see below.
    """

    transcription: Transcription = field(repr=False)
    problem: TimeOptimalProblem = field(repr=False)
    solver: str
    z: np.ndarray = field(repr=False)
    multipliers: np.ndarray | None = field(repr=False)
    status: Status
    iterations: int
    wall_s: float
    compile_s: float
    counters: dict = field(default_factory=dict)
    message: str = ""
    row_multipliers: np.ndarray | None = field(default=None, repr=False)
    """Multipliers of every constraint row the backend saw (defects, then path or mesh rows), where it has more
    rows than the defects: what a warm restart on the same rows starts from."""

    @property
    def solved(self) -> bool:
        return self.status is Status.SOLVED

    @property
    def status_word(self) -> str:
        """The status a :class:`~jaxocp.solution.Solution` shows when verification does not overrule it."""
        return f"failed: {self.message}" if self.status is Status.FAILED else self.status.value
