"""Right-hand sides xdot = f(x, u, params): MJX from MJCF, closed-form references, FMUs."""

from jaxocp.dynamics.base import Dynamics, Params, as_params
from jaxocp.dynamics.mjx import from_mjcf, load_mjmodel
from jaxocp.dynamics.reference import r3m2_reference

__all__ = ["Dynamics", "Params", "as_params", "from_mjcf", "load_mjmodel", "r3m2_reference"]
