"""The model-less comparison (Section 5): a measured boundary against a measured baseline."""
from __future__ import annotations

import math

import numpy as np
from scipy import interpolate, stats

from ..validation import ParameterError, require_positive, require_range, require_real
from .observations import as_observations
from .results import (
    DETECTION_Z,
    METHOD_MODEL_LESS,
    MIN_CONFIDENT_POINTS,
    DamageEstimateResult,
    flag_unconfirmed,
)

#: Baselines with at least this many points are interpolated by a cubic spline:
#: the panel boundary is curved (da/db goes from -6.4 at b = -10 to -12.7 at
#: b = 10), so linear interpolation over a spacing of 3 errs by ~0.3 in a,
#: more than the measurement sigma (~0.2).
SPLINE_MIN_POINTS = 4




def compare_boundaries(measured_points, baseline_points, *,
                       shift_per_level: float | None = None,
                       detection_z: float = DETECTION_Z) -> DamageEstimateResult:
    """Model-less detection and grading (Section 5): measured vs healthy baseline boundary.

    The baseline ``a(b)`` is interpolated at every measured ``b`` inside the
    baseline's ``b`` range (a cubic spline from :data:`SPLINE_MIN_POINTS`
    points, else linearly; its sigma linearly); points outside it are not
    used. The relative shift ``(a - a_base) / a_base`` has the sigma of
    both points. Damage is detected when the weighted mean shift is more than
    ``detection_z`` sigmas from 0, or when the shifts as a whole reject 0 at
    the same tail probability (a shape change with zero mean).

    Parameters
    ----------
    measured_points, baseline_points : sequence
        Boundary points (see :func:`as_observations`); the baseline needs at
        least 2 distinct ``b`` unless the measured ``b`` coincide with it.
    shift_per_level : float, optional
        Calibration: relative shift per unit level (e.g. from a measured damaged
        run, :func:`calibrate_shift_per_level`, or a model: -0.995 for one
        section at x = 1/2). Without it, ``best_level`` is NaN.
    detection_z : float

    Returns
    -------
    DamageEstimateResult
        ``method = 'model-less'``; locations are not resolved; low confidence
        when some measured or baseline point was unconfirmed (:func:`flag_unconfirmed`).
    """
    measured = as_observations(measured_points, "measured_points")
    baseline = sorted(as_observations(baseline_points, "baseline_points"), key=lambda p: p.b)
    detection_z = require_positive("detection_z", detection_z)
    if shift_per_level is not None:
        shift_per_level = require_real("shift_per_level", shift_per_level)
        if shift_per_level == 0:
            raise ParameterError("shift_per_level must be nonzero, got 0")
    bb = np.array([p.b for p in baseline])
    if np.any(np.diff(bb) <= 0):
        raise ParameterError(f"baseline_points must have distinct b, got {bb.tolist()}")
    ab = np.array([p.a for p in baseline])
    sb = np.array([p.sigma for p in baseline])
    used = [p for p in measured if bb[0] - 1e-12 <= p.b <= bb[-1] + 1e-12]
    if not used:
        raise ParameterError(f"measured_points have no b inside the baseline range "
                             f"[{bb[0]:g}, {bb[-1]:g}]")
    b = np.array([p.b for p in used])
    a = np.array([p.a for p in used])
    if bb.size >= SPLINE_MIN_POINTS:
        a_base = interpolate.CubicSpline(bb, ab)(b)
    else:
        a_base = np.interp(b, bb, ab)
    sigma = np.sqrt(np.array([p.sigma for p in used]) ** 2 + np.interp(b, bb, sb) ** 2)
    rel = (a - a_base) / a_base
    rel_sigma = sigma / np.abs(a_base)
    w = 1.0 / rel_sigma ** 2
    shift = float(np.sum(w * rel) / np.sum(w))
    shift_std = float(1.0 / math.sqrt(np.sum(w)))
    z = shift / shift_std
    tail = 2 * stats.norm.sf(detection_z)
    shape_p = float(stats.chi2.sf(np.sum(w * rel * rel), rel.size))
    detected = bool(abs(z) > detection_z or shape_p < tail)
    if shift_per_level is None:
        level = level_std = math.nan
        grade = ""
    else:
        level = shift / shift_per_level
        level_std = shift_std / abs(shift_per_level)
        grade = f", graded level {level:.3f} +- {level_std:.3f}"
    n_used = len(used)
    verdict = "damage detected" if detected else "no significant change"
    summary = (f"{verdict}: boundary shift {100 * shift:+.2f} % +- {100 * shift_std:.2f} % vs "
               f"the baseline over {n_used} points (z = {z:.1f}){grade}; location not resolved "
               f"without a model")
    return flag_unconfirmed(DamageEstimateResult(
        method=METHOD_MODEL_LESS, locations=(), levels=(), level_std=(), identifiable=(),
        best_location=math.nan, best_location_std=math.nan, best_level=level,
        best_level_std=level_std, identifiable_set=(), damage_detected=detected,
        low_confidence=n_used < MIN_CONFIDENT_POINTS, residual=float(np.sqrt(np.mean(
            (a - a_base) ** 2))), points_used=n_used, boundary_shift=shift, summary=summary),
        [*used, *baseline])


def calibrate_shift_per_level(damaged_points, baseline_points, level: float) -> float:
    """Relative boundary shift per unit level from a run with known damage ``level``."""
    level = require_range("level", level, 0.0, 1.0, low_open=True, high_open=True)
    return compare_boundaries(damaged_points, baseline_points).boundary_shift / level
