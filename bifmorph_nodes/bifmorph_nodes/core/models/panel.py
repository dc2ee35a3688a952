"""The nonlinear aeroelastic panel of Eq. (11), discretized as in Eq. (13).

Nondimensional pinned-pinned panel in supersonic flow (piston theory) with
von Karman stretching and a local bending-stiffness loss::

    S_r w'''' + w'' - S_r R_x w'' - S_r S [int_0^1 w'^2] w''
        + lambda w' + sqrt(mu lambda / M) w_dot = f delta(x - x_a)

taken literally as the paper writes it: ``S_r`` multiplies the nodal fourth
difference (``diag(S_r) D4``), not the moment form ``(S_r w'')''``. The
distinction matters: with the literal form, 10 % loss on the section at the
actuator node moves the b = 0 Hopf point by ~10 % (paper: 9.7 %), with the
moment form by only ~0.2 %, while the first modal frequency moves by ~0.14 %
either way (paper: 0.15 %). Central second-order finite differences on ``m``
sections; the pinned ends ``w = w'' = 0`` are imposed with one ghost node per
end (``w_{-1} = -w_1``), which makes ``D4 = D2 D2``. The unknowns are the
``m - 1`` interior deflections.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp

from ..validation import ParameterError, require_int, require_positive, require_range, require_real
from .plant import SecondOrderPlant

#: Number of sections used by the paper (Section 4.2: "converged for m = 80").
DEFAULT_SECTIONS = 80
#: Smallest number of sections for which the five-point stencil has an interior.
MIN_SECTIONS = 4
#: Paper's flow velocity lambda (Section 4.2).
DEFAULT_FLOW_VELOCITY = 100.0
#: Paper's in-plane load R_x = -pi^2 (Section 4.2).
DEFAULT_INPLANE_LOAD = -math.pi ** 2
#: Paper's Poisson ratio nu (Section 4.2).
DEFAULT_POISSON_RATIO = 0.252
#: Paper's flow mass ratio mu/M (Section 4.2).
DEFAULT_MASS_RATIO = 0.01


@dataclass(frozen=True)
class DamageRegion:
    """A region of reduced bending stiffness.

    Parameters
    ----------
    location : float
        Centre of the region, as a fraction of the panel length, in (0, 1).
    width : float
        Length of the region as a fraction of the panel length (> 0).
    level : float
        Stiffness loss ``1 - S_r`` in the region, in [0, 1).
    """

    location: float
    width: float
    level: float

    def __post_init__(self):
        require_range("damage location", self.location, 0.0, 1.0, low_open=True, high_open=True)
        require_positive("damage width", self.width)
        require_range("damage level", self.level, 0.0, 1.0, high_open=True)
        lo, hi = self.location - self.width / 2, self.location + self.width / 2
        if lo < -1e-12 or hi > 1 + 1e-12:
            raise ParameterError(
                f"damage region [{lo:g}, {hi:g}] (location {self.location:g}, width "
                f"{self.width:g}) must lie inside the panel [0, 1]")

    @property
    def stiffness_ratio(self) -> float:
        """``S_r = 1 - level`` inside the region."""
        return 1.0 - self.level


@dataclass(frozen=True)
class PanelParameters:
    """Parameters of the aeroelastic panel (all nondimensional, Eq. (11)).

    Parameters
    ----------
    sections : int
        Number of finite-difference sections ``m`` (>= 4).
    flow_velocity : float
        Dynamic-pressure parameter ``lambda`` (>= 0).
    inplane_load : float
        In-plane pre-load ``R_x`` (negative is compression).
    poisson_ratio : float
        ``nu`` in [0, 0.5); sets ``S = 6 (1 - nu^2)``.
    mass_ratio : float
        Flow mass ratio ``mu / M`` (>= 0); aerodynamic damping is
        ``sqrt(mass_ratio * flow_velocity)``.
    sensor_location, actuator_location : float
        ``x_s`` and ``x_a`` in (0, 1).
    damage : tuple of DamageRegion
        Any number of stiffness-loss regions; overlapping losses multiply.
    """

    sections: int = DEFAULT_SECTIONS
    flow_velocity: float = DEFAULT_FLOW_VELOCITY
    inplane_load: float = DEFAULT_INPLANE_LOAD
    poisson_ratio: float = DEFAULT_POISSON_RATIO
    mass_ratio: float = DEFAULT_MASS_RATIO
    sensor_location: float = 0.5
    actuator_location: float = 0.5
    damage: tuple[DamageRegion, ...] = field(default_factory=tuple)

    def __post_init__(self):
        object.__setattr__(self, "sections", require_int("m (sections)", self.sections,
                                                         minimum=MIN_SECTIONS))
        require_positive("lambda (flow_velocity)", self.flow_velocity, allow_zero=True)
        require_real("R_x (inplane_load)", self.inplane_load)
        require_range("nu (poisson_ratio)", self.poisson_ratio, 0.0, 0.5, high_open=True)
        require_positive("mu/M (mass_ratio)", self.mass_ratio, allow_zero=True)
        require_range("x_s (sensor_location)", self.sensor_location, 0.0, 1.0,
                      low_open=True, high_open=True)
        require_range("x_a (actuator_location)", self.actuator_location, 0.0, 1.0,
                      low_open=True, high_open=True)
        damage = tuple(self.damage)
        for region in damage:
            if not isinstance(region, DamageRegion):
                raise ParameterError(f"damage must be DamageRegion objects, got {region!r}")
        object.__setattr__(self, "damage", damage)

    @property
    def stretching(self) -> float:
        """Bending-stretching coefficient ``S = 6 (1 - nu^2)``."""
        return 6.0 * (1.0 - self.poisson_ratio ** 2)

    @property
    def aerodynamic_damping(self) -> float:
        """``sqrt(mu lambda / M)``, the coefficient of ``w_dot`` in Eq. (11)."""
        return math.sqrt(self.mass_ratio * self.flow_velocity)

    def with_damage(self, *regions: DamageRegion) -> "PanelParameters":
        """A copy with the given damage regions (replacing any present)."""
        return replace(self, damage=tuple(regions))


def section_damage(location: float, level: float, sections: int = DEFAULT_SECTIONS) -> DamageRegion:
    """Damage over exactly one section centred at ``location`` (the paper's 1.25% at m = 80)."""
    return DamageRegion(location=location, width=1.0 / sections, level=level)


def stiffness_ratio_profile(x: np.ndarray, damage: tuple[DamageRegion, ...]) -> np.ndarray:
    """``S_r`` at positions ``x``: 1 outside damage, product of ``1 - level`` inside.

    A node belongs to a region when it lies within the region's half-open
    extent ``[location - width/2, location + width/2)``, widened by a
    rounding tolerance so that a one-section region centred on a node
    contains exactly that node.
    """
    ratio = np.ones_like(x, dtype=float)
    tol = 1e-9
    for region in damage:
        lo = region.location - region.width / 2 - tol
        hi = region.location + region.width / 2 - tol
        ratio[(x >= lo) & (x < hi)] *= region.stiffness_ratio
    return ratio


def _interpolation_weights(position: float, dx: float, n_nodes: int) -> np.ndarray:
    """Linear interpolation weights on the m + 1 nodes (including both ends)."""
    s = position / dx
    j = min(int(math.floor(s)), n_nodes - 2)
    theta = s - j
    weights = np.zeros(n_nodes)
    weights[j] = 1.0 - theta
    weights[j + 1] = theta
    return weights


class PanelModel(SecondOrderPlant):
    """Finite-difference panel of Eq. (13) with a point actuator and sensor.

    Parameters
    ----------
    params : PanelParameters
        Validated physical and discretization parameters.

    Notes
    -----
    The concentrated force ``f delta(x - x_a)`` becomes ``f / dx`` on the
    node at ``x_a`` (split linearly between the two neighbouring nodes when
    ``x_a`` is not on a node), as ``q`` in Eq. (13). The sensor reads
    ``w(x_s)`` by linear interpolation and ``w'(x_s)`` by interpolating the
    nodal central differences.
    """

    output_names = ("w", "w'")

    def __init__(self, params: PanelParameters | None = None):
        self.params = params if params is not None else PanelParameters()
        p = self.params
        m = p.sections
        self.sections = m
        self.dx = dx = 1.0 / m
        self.dof = n = m - 1
        self.node_positions = np.linspace(0.0, 1.0, m + 1)
        self.interior_positions = self.node_positions[1:-1]
        self.stiffness_ratio = stiffness_ratio_profile(self.interior_positions, p.damage)

        ones = np.ones(n)
        self.second_difference = sp.diags([ones[1:], -2 * ones, ones[1:]], [-1, 0, 1],
                                          format="csr") / dx ** 2
        self.first_difference = sp.diags([-ones[1:], ones[1:]], [-1, 1], format="csr") / (2 * dx)
        sr = sp.diags(self.stiffness_ratio)
        d2 = self.second_difference
        self.bending_operator = (sr @ d2 @ d2).tocsr()
        self._tension_operator = (sr @ d2).tocsr()  # S_r w'' : in-plane terms act through it
        self._stiffness = (-self.bending_operator + p.inplane_load * self._tension_operator
                           - p.flow_velocity * self.first_difference).tocsr()
        self._damping = sp.diags(-p.aerodynamic_damping * ones, format="csr")
        # forward differences (w_{i+1} - w_i) / dx on the m sections, ends pinned
        self._section_slope = sp.diags([-np.ones(m), np.ones(m)], [0, 1], shape=(m, m + 1),
                                       format="csr")[:, 1:-1] / dx

        full_weights = _interpolation_weights(p.actuator_location, dx, m + 1)
        self._input = full_weights[1:-1] / dx
        self._output = self._sensor_matrix(p.sensor_location)

    def _sensor_matrix(self, position: float) -> np.ndarray:
        m, dx = self.sections, self.dx
        weights = _interpolation_weights(position, dx, m + 1)
        # nodal central slope on all m + 1 nodes; ghost nodes give w'_0 = w_1/dx, w'_m = -w_{m-1}/dx
        slope_nodes = np.zeros((m + 1, m - 1))
        for i in range(m + 1):
            for j, sign in ((i + 1, 1.0), (i - 1, -1.0)):
                if 1 <= j <= m - 1:
                    slope_nodes[i, j - 1] += sign / (2 * dx)
        slope_nodes[0, 0] = 1.0 / dx
        slope_nodes[m, m - 2] = -1.0 / dx
        return np.vstack([weights[1:-1], weights @ slope_nodes])

    # -- SecondOrderPlant --------------------------------------------------------------

    @property
    def is_linear(self) -> bool:
        return self.params.stretching == 0.0

    def stretching_integral(self, w: np.ndarray) -> float:
        """``int_0^1 w'^2 dx`` with the section slopes (exact for piecewise-linear w)."""
        slope = self._section_slope @ w
        return float(slope @ slope) * self.dx

    def nonlinear_acceleration(self, w):
        return (self.params.stretching * self.stretching_integral(w)) * (self._tension_operator @ w)

    def stretching_form(self):
        quadratic = self.dx * (self._section_slope.T @ self._section_slope)
        return self.params.stretching, quadratic.tocsr(), self._tension_operator

    def nonlinear_jacobian(self, w):
        s = self.params.stretching
        tension_w = self._tension_operator @ w
        grad = 2.0 * self.dx * (self._section_slope.T @ (self._section_slope @ w))
        banded = (s * self.stretching_integral(w)) * self._tension_operator
        return banded, (s * tension_w)[:, None], grad[:, None]

    # -- panel-specific ----------------------------------------------------------------

    def deflection(self, state: np.ndarray) -> np.ndarray:
        """Deflection at all m + 1 nodes (ends are zero) for a first-order state."""
        return np.concatenate([[0.0], state[: self.dof], [0.0]])

    def shape_state(self, shape: np.ndarray, amplitude: float) -> np.ndarray:
        """A state at rest whose deflection at ``x_s`` equals ``amplitude``."""
        shape = np.asarray(shape, dtype=float)
        at_sensor = self._output[0] @ shape
        scale = amplitude / at_sensor if at_sensor != 0 else amplitude
        return np.concatenate([scale * shape, np.zeros(self.dof)])

    def first_mode_state(self, amplitude: float) -> np.ndarray:
        """``w = amplitude * sin(pi x) / sin(pi x_s)``, at rest (a kick in the first mode)."""
        return self.shape_state(np.sin(math.pi * self.interior_positions), amplitude)

    def vacuum_modal_frequencies(self, count: int = 4) -> np.ndarray:
        """In-vacuo natural frequencies (no flow, no in-plane load), rad per tau.

        The linear feature the paper compares against (0.15 % shift for 10 %
        mid-panel damage).
        """
        # diag(S_r) D4 is similar to the symmetric S_r^1/2 D4 S_r^1/2: real spectrum
        root = np.sqrt(self.stiffness_ratio)
        d4 = (self.second_difference @ self.second_difference).toarray()
        eig = np.linalg.eigvalsh(root[:, None] * d4 * root[None, :])
        return np.sqrt(eig[:count])
