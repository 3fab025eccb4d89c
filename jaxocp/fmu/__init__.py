"""FMUs of the robots: a builder from tabulated data, and a cross-check of any FMU against the MJX dynamics."""

from jaxocp.fmu.builder import build_fmu
from jaxocp.fmu.crosscheck import FMUMapping, FMUModel, VariableMap, crosscheck, resolve_mapping

__all__ = ["FMUMapping", "FMUModel", "VariableMap", "build_fmu", "crosscheck", "resolve_mapping"]
