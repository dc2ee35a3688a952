"""Fixed-step implicit (trapezoidal) integration of a second-order plant.

:mod:`.solver` holds the method and the scipy ``OdeSolver``-like API;
:mod:`.kernel` the compiled step loop it calls.
"""
from .solver import (
    NEWTON_ATOL,
    NEWTON_MAXITER,
    NEWTON_TOL,
    ClosedLoopIntegrator,
    HeldForceIntegrator,
    discrete_linear_map,
)

__all__ = ["NEWTON_ATOL", "NEWTON_MAXITER", "NEWTON_TOL", "ClosedLoopIntegrator",
           "HeldForceIntegrator", "discrete_linear_map"]
