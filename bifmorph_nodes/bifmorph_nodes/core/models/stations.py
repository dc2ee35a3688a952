"""Collocated sensor/actuator stations on the panel.

A *station* is one point ``x`` where the panel is both read (``w``, ``w'``)
and pushed (the feedback force): ``x_s = x_a = x`` in :class:`.panel.PanelParameters`.
The paper uses one station at ``x = 1/2``; a station elsewhere sees the damage
under it through its own bifurcation (issue 15: at ``x = 1/4`` a pitchfork).

Positions are any ``x`` in (0, 1). Between grid nodes the panel model
interpolates linearly (the force is split between the two neighbouring nodes,
the sensor interpolates), so an off-node station is a valid but smeared
actuator; :meth:`Station.node_index` says whether a position is on the grid.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

from ..validation import ParameterError, require_range
from .panel import PanelModel, PanelParameters

#: Relative distance to a node below which a position counts as on the grid
#: (positions typed as decimals, e.g. 0.3 = 24/80, carry ~1e-16 rounding).
ON_GRID_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Station:
    """A collocated sensor/actuator at ``position`` (a fraction of the panel length).

    Parameters
    ----------
    position : float
        ``x`` in (0, 1).
    """

    position: float

    def __post_init__(self):
        object.__setattr__(self, "position", require_range(
            "station position", self.position, 0.0, 1.0, low_open=True, high_open=True))

    def node_index(self, sections: int) -> int | None:
        """Index into the ``sections - 1`` interior nodes, or None off the grid.

        Interior node ``j`` sits at ``x = (j + 1) / sections``.
        """
        k = round(self.position * sections)
        if abs(self.position * sections - k) > ON_GRID_TOLERANCE * sections:
            return None
        return k - 1


#: The paper's single station at mid-panel.
DEFAULT_STATIONS = (Station(0.5),)


def as_station(station) -> Station:
    """A :class:`Station` from a Station or a position (ParameterError otherwise)."""
    return station if isinstance(station, Station) else Station(station)


def station_parameters(params: PanelParameters, station) -> PanelParameters:
    """``params`` with sensor and actuator both at the station."""
    if not isinstance(params, PanelParameters):
        raise ParameterError(f"params must be PanelParameters, got {params!r}")
    x = as_station(station).position
    return replace(params, sensor_location=x, actuator_location=x)


def station_plant(params: PanelParameters, station) -> PanelModel:
    """The panel model closed at one station (:func:`station_parameters`)."""
    return PanelModel(station_parameters(params, station))


def station_of(plant) -> float | None:
    """The collocated station position of a panel model, or None.

    None for other plants (2-DOF, SDOF) and for a panel whose sensor and
    actuator are not at the same place.
    """
    params = getattr(plant, "params", None)
    if not isinstance(params, PanelParameters):
        return None
    if params.sensor_location != params.actuator_location:
        return None
    return float(params.sensor_location)
