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
"""
from .model_hopf import FLUTTER_FIRST_MAX_PERIOD, UnsupportedLoopError
from .model_less import calibrate_shift_per_level, compare_boundaries
from .observations import NOMINAL_CONFIDENCE, BoundaryObservation, as_observations
from .panel_fit import PanelDamageIdentifier, identify_panel_damage
from .results import (
    METHOD_MODEL_BASED,
    METHOD_MODEL_LESS,
    DamageEstimateResult,
    default_candidate_locations,
    flag_unconfirmed,
)
from .two_dof_fit import (
    PAPER_B_VALUES,
    PAPER_SIGMA_A,
    PAPER_TRUE_K,
    MonteCarloResult,
    StiffnessEstimate,
    cramer_rao_bound,
    fit_two_dof_stiffness,
    monte_carlo_two_dof,
)

__all__ = ["FLUTTER_FIRST_MAX_PERIOD", "METHOD_MODEL_BASED", "METHOD_MODEL_LESS",
           "NOMINAL_CONFIDENCE", "PAPER_B_VALUES", "PAPER_SIGMA_A", "PAPER_TRUE_K",
           "BoundaryObservation", "DamageEstimateResult", "MonteCarloResult",
           "PanelDamageIdentifier", "StiffnessEstimate", "UnsupportedLoopError",
           "as_observations", "calibrate_shift_per_level", "compare_boundaries",
           "cramer_rao_bound", "default_candidate_locations", "fit_two_dof_stiffness",
           "flag_unconfirmed", "identify_panel_damage", "monte_carlo_two_dof"]
