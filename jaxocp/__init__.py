"""jaxocp: time-optimal trajectories for robot arms by LGL pseudospectral collocation over MuJoCo MJX dynamics."""

import jaxocp._setup  # noqa: F401  (float64, XLA flags, compile cache, quiet imports: before anything else)
from jaxocp._version import __version__
from jaxocp.collision.options import Collision
from jaxocp.collision.scene import StandIn
from jaxocp.dynamics import Dynamics, Params, from_mjcf, r3m2_reference
from jaxocp.errors import JaxocpInputError
from jaxocp.lgl import LGL
from jaxocp.mesh import Mesh
from jaxocp.pipeline import replan, solve, solve_batch
from jaxocp.problem import TimeOptimalProblem, Waypoint
from jaxocp.refine import refine
from jaxocp.robots import preset
from jaxocp.sensitivity import Sensitivity, optimal_tf, sensitivities, sensitivity
from jaxocp.solution import Solution, load_solution
from jaxocp.solvers.al import ALOptions
from jaxocp.solvers.choices import AL, IPM, IPOPT, Solver
from jaxocp.solvers.ipm import IPMOptions
from jaxocp.solvers.ipopt import IpoptOptions
from jaxocp.sweep import sweep
from jaxocp.verify import Verification

__all__ = [
    "Collision",
    "StandIn",
    "__version__",
    "AL",
    "IPM",
    "IPOPT",
    "Solver",
    "LGL",
    "ALOptions",
    "IPMOptions",
    "IpoptOptions",
    "Dynamics",
    "Mesh",
    "JaxocpInputError",
    "Params",
    "Sensitivity",
    "Solution",
    "TimeOptimalProblem",
    "Verification",
    "Waypoint",
    "from_mjcf",
    "load_solution",
    "optimal_tf",
    "preset",
    "r3m2_reference",
    "refine",
    "replan",
    "sensitivities",
    "sensitivity",
    "solve",
    "solve_batch",
    "sweep",
]
