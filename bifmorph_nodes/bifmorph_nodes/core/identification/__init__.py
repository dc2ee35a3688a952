"""Identification of parameter variations from measured bifurcation boundaries.

Three estimators, all returning typed records:

- 2-DOF (Section 2.2, :mod:`.two_dof_fit`): :func:`fit_two_dof_stiffness`
  reconstructs ``(k1, k2)`` by least squares on Eq. (7), beside the
  Cramer-Rao bound of the same design and the paper's Monte Carlo study.
- panel, model-based (Section 4.2, :mod:`.panel_fit`):
  :class:`PanelDamageIdentifier` fits a single one-section damage at each
  candidate node to the measured Hopf points, through the model's own Hopf
  points and sensitivities on the sampled loop (:mod:`.model_hopf`).
- model-less (Section 5, :mod:`.model_less`): :func:`compare_boundaries`
  compares a measured boundary with a measured healthy baseline.

Points come in as :class:`BoundaryObservation` (:mod:`.observations`); every
panel estimator returns a :class:`DamageEstimateResult` (:mod:`.results`).

Beyond the paper (issue 15): :mod:`.damage_map` fuses the Hopf and pitchfork
points of several stations (:mod:`.station_predictions`) into a map of one or
more damages; :mod:`.planner` chooses the stations, ``b`` values and
precisions of an interrogation.

The names below are imported on first use (PEP 562): a reader of one record
type (the monitor, a ``FoundDamage``) does not load scipy and the solvers,
0.7 s of the monitor's 1.4 s start on this machine.
"""
from __future__ import annotations

import importlib

#: Each public name and the module of this package that defines it.
_EXPORTS = {
    **dict.fromkeys(("FLUTTER_FIRST_MAX_PERIOD", "UnsupportedLoopError"), "model_hopf"),
    **dict.fromkeys(("calibrate_shift_per_level", "compare_boundaries"), "model_less"),
    **dict.fromkeys(("NOMINAL_CONFIDENCE", "BoundaryObservation", "as_observations"),
                    "observations"),
    **dict.fromkeys(("PanelDamageIdentifier", "identify_panel_damage"), "panel_fit"),
    **dict.fromkeys(("METHOD_MODEL_BASED", "METHOD_MODEL_LESS", "DamageEstimateResult",
                     "default_candidate_locations", "flag_unconfirmed"), "results"),
    **dict.fromkeys(("PAPER_B_VALUES", "PAPER_SIGMA_A", "PAPER_TRUE_K", "MonteCarloResult",
                     "StiffnessEstimate", "cramer_rao_bound", "fit_two_dof_stiffness",
                     "monte_carlo_two_dof"), "two_dof_fit"),
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # the next look-up is a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
