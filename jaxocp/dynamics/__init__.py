"""Right-hand sides xdot = f(x, u, params): MJX from MJCF, closed-form references, FMUs."""

from jaxocp.dynamics.base import Dynamics, Params
from jaxocp.dynamics.mjcf_model import load_mjmodel
from jaxocp.dynamics.mjx import from_mjcf
from jaxocp.dynamics.reference import r3m2_reference

__all__ = ["Dynamics", "Params", "from_mjcf", "load_mjmodel", "r3m2_reference"]
