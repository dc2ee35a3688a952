"""The panel's physical parameters as ROS parameters, for every node that models it.

The plant simulates the panel, the detector fits it and the monitor predicts
its boundary: all three declare these rows (shared through the ``/**``
section of ``config/bifmorph.yaml``) and build the same validated
:class:`core.panel.PanelParameters` from them.
"""
from __future__ import annotations

from ..core.models.panel import PanelParameters
from .parameters import ParameterSpec

_DEFAULT = PanelParameters()
#: name: (description, low, high) of each physical parameter.
PANEL_ROWS = {
    "sections": ("finite-difference sections m (>= 4)", 4, 2000),
    "flow_velocity": ("dynamic pressure lambda (>= 0)", 0.0, None),
    "inplane_load": ("in-plane load R_x (negative: compression)", None, None),
    "poisson_ratio": ("Poisson ratio nu in [0, 0.5)", 0.0, 0.5),
    "mass_ratio": ("flow mass ratio mu/M (>= 0)", 0.0, None),
    "sensor_location": ("sensor position x_s in (0, 1)", 0.0, 1.0),
    "actuator_location": ("actuator position x_a in (0, 1)", 0.0, 1.0),
}


def panel_parameter_specs(*, read_only=()) -> tuple[ParameterSpec, ...]:
    """Parameter rows of the panel; names in ``read_only`` only make sense at start-up."""
    return tuple(ParameterSpec(name, getattr(_DEFAULT, name), description, low=low, high=high,
                               read_only=name in read_only)
                 for name, (description, low, high) in PANEL_ROWS.items())


def panel_parameters(values: dict, damage=()) -> PanelParameters:
    """The validated panel for parameter ``values`` (raises ParameterError naming the field)."""
    return PanelParameters(**{name: values[name] for name in PANEL_ROWS}, damage=tuple(damage))
