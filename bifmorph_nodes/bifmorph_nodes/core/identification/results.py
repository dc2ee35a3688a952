"""The damage estimate every panel estimator returns, and the rule for unconfirmed points."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..validation import ParameterError, require_int

#: Method names of :class:`DamageEstimateResult` (bifmorph_msgs/DamageEstimate METHOD_*).
METHOD_MODEL_BASED = "model-based"


METHOD_MODEL_LESS = "model-less"
#: Damage is detected when the best level exceeds this many standard deviations.
DETECTION_Z = 3.0
#: Fitted levels are kept in [LEVEL_MIN, LEVEL_MAX]: damage is a loss of
#: stiffness (level >= 0; a bounded least-squares fit), and 0.95 is the largest
#: loss the model takes.
LEVEL_MIN = 0.0
LEVEL_MAX = 0.95
#: Fewer points than this flag the estimate as low confidence.
MIN_CONFIDENT_POINTS = 3


@dataclass(frozen=True)
class DamageEstimateResult:
    """A damage estimate; mirrors bifmorph_msgs/DamageEstimate.

    Attributes
    ----------
    method : {'model-based', 'model-less'}
    locations : tuple of float
        Candidate locations (x = X/l); empty for the model-less method.
    levels, level_std : tuple of float
        Fitted loss ``1 - S_r`` at each location and its standard deviation.
    identifiable : tuple of bool
        Whether a :data:`REFERENCE_LEVEL` damage there would move some measured
        point by more than :data:`IDENTIFIABILITY_FACTOR` of its sigma.
    best_location, best_location_std : float
        Best-fitting location and its spread (NaN for model-less).
    best_level, best_level_std : float
        Level there (model-less: graded from the calibration, NaN without one).
    identifiable_set : tuple of float
        Locations whose fit is statistically indistinguishable from the best.
    damage_detected : bool
        Model-based: the best level is significantly > 0 at an identifiable
        location. Model-less: the boundary shift is significant.
    low_confidence : bool
        Few points, a poor fit, or a best location that is not identifiable.
    residual : float
        rms misfit in units of ``a`` (model-less: rms of ``a - a_baseline``).
    points_used : int
    boundary_shift : float
        Weighted mean relative shift ``(a - a_healthy) / a_healthy``.
    summary : str
        One human sentence.
    """

    method: str
    locations: tuple[float, ...]
    levels: tuple[float, ...]
    level_std: tuple[float, ...]
    identifiable: tuple[bool, ...]
    best_location: float
    best_location_std: float
    best_level: float
    best_level_std: float
    identifiable_set: tuple[float, ...]
    damage_detected: bool
    low_confidence: bool
    residual: float
    points_used: int
    boundary_shift: float
    summary: str


def flag_unconfirmed(result: "DamageEstimateResult", observations) -> "DamageEstimateResult":
    """``result`` flagged low confidence when some of its points were not confirmed.

    The one rule for unconfirmed points (the detector, ``bifmorph identify``
    and ``bifmorph bag analyze`` apply it): they stay in the fit with their
    interval's sigma (the bracket itself was measured), and the estimate says
    how many there were.
    """
    unconfirmed = sum(not p.confirmed for p in observations)
    if not unconfirmed:
        return result
    return dataclasses.replace(
        result, low_confidence=True,
        summary=f"{result.summary} (low confidence: {unconfirmed} unconfirmed boundary points)")


def default_candidate_locations(sections: int) -> tuple[float, ...]:
    """Every second interior node, ``x = 2/m, 4/m, ..., 1 - 2/m`` (39 at m = 80)."""
    sections = require_int("sections", sections, minimum=4)
    return tuple(k / sections for k in range(2, sections - 1, 2))


def candidate_nodes(locations: Sequence[float], sections: int) -> np.ndarray:
    """Interior-node indices (``k - 1`` for ``x = k/m``) of candidate ``locations``.

    Raises
    ------
    ParameterError
        If a location is not an interior node ``k/m`` (named).
    """
    nodes = []
    for x in locations:
        k = round(x * sections)
        if abs(x * sections - k) > 1e-9 or not 1 <= k <= sections - 1:
            raise ParameterError(
                f"candidate_locations must be interior nodes k/{sections}, got {x:g}")
        nodes.append(k - 1)
    return np.array(nodes, dtype=int)


def location_ranges(values: Sequence[float], spacing: float) -> str:
    """``"0.05-0.2, 0.3"``: consecutive candidates merged into ranges."""
    if not values:
        return "none"
    groups = [[values[0]]]
    for v in values[1:]:
        if v - groups[-1][-1] <= spacing * 1.5:
            groups[-1].append(v)
        else:
            groups.append([v])
    return ", ".join(f"{g[0]:.3g}" if len(g) == 1 else f"{g[0]:.3g}-{g[-1]:.3g}" for g in groups)
