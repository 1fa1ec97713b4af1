"""Plant models of the pesticide-spraying robot.

Submodules: :mod:`models.parameters` (values, units, provenance; standard
library only), :mod:`models.plant` (eq. 9 and the nonlinear oracle),
:mod:`models.trajectories` (eqs. 15-17), :mod:`models.error_model` (eq. 21)
and :mod:`models.verify` (python-control checks).

This package imports none of the project's other packages.
"""

from sprayer_cosim.models.parameters import ParameterError, Parameters

__all__ = ["ParameterError", "Parameters"]
