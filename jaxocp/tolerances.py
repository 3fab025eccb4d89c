"""What "converged" means: the largest raw defect and bound violation a verified result may have. Every solver
and the verification (:mod:`jaxocp.verify`) use these numbers."""

DEFECT_TOL = 1e-8
"""Largest raw defect |D X - (t_f/2) f| (rad, rad/s per unit of tau) of a converged result."""
BOUND_TOL = 1e-9
"""Largest bound violation (rad, rad/s, control units, s) of a converged result."""
