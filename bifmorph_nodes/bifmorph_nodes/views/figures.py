"""The paper's figures (matplotlib, Agg backend), drawn from the numerical core.

- Fig. 3: 2-DOF Hopf and pitchfork loci in (a, b), with the region where the
  origin is stable (eigenvalues of ``A + B G`` on a grid);
- Fig. 4: the loci for k1 = 1, 0.9, 0.8;
- Fig. 5: single (k1 or k2) and simultaneous (k1 and k2) stiffness loss;
- Fig. 8: the exact healthy and damaged (k1 = k2 = 0.9) Hopf boundaries with
  the mean and standard deviation of the noisy points;
- Figs. 13 and 14: panel Hopf boundaries (continuation) for damage levels at
  x = 1/2 and for damage locations;
- Figs. 15 and 16: the limit cycle past those boundaries under the nonlinear
  design: its amplitude along the boundary and its phase portrait at b = 0.

Conventions: ``a`` (the gain on the first output) on the horizontal axis and
``b`` on the vertical one, as the paper describes Fig. 3 ("the left region"
beyond the Hopf boundary, "the right region" beyond the pitchfork); Hopf
boundaries solid, pitchfork boundaries dashed, the healthy structure black.
All quantities are nondimensional (m1 = m2 = c1 = c2 = 1 for the 2-DOF; the
panel's Eq. (11)).
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402

from ..core.models.two_dof import (
    TwoDofModel,
    TwoDofParameters,
    hopf_boundary_a,
    pitchfork_boundary_a,
)

#: b range of the 2-DOF figures (covers the paper's design b in [-2, 4] and the
#: corner where the Hopf and pitchfork loci meet).
TWO_DOF_B_RANGE = (-4.0, 6.0)
#: Figure size (inches) and resolution of every PNG.
FIGSIZE = (6.4, 4.8)
DPI = 120
#: Colours of damaged cases, in order (the healthy case is black).
DAMAGE_COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:orange")

TWO_DOF_A_LABEL = r"$a$, gain on $x_1$ (nondimensional)"
TWO_DOF_B_LABEL = r"$b$, gain on $x_2$ (nondimensional)"
PANEL_A_LABEL = r"$a$, gain on $w(x_s)$ (nondimensional)"
PANEL_B_LABEL = r"$b$, gain on $w'(x_s)$ (nondimensional)"


def _b_grid(count: int = 400) -> np.ndarray:
    return np.linspace(*TWO_DOF_B_RANGE, count)


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _two_dof_loci(ax, params: TwoDofParameters, colour: str, label: str) -> None:
    b = _b_grid()
    ax.plot(hopf_boundary_a(b, params), b, "-", color=colour, label=f"Hopf, {label}")
    ax.plot(pitchfork_boundary_a(b, params), b, "--", color=colour, label=f"pitchfork, {label}")


def _two_dof_axes(ax, a_range=(-12.0, 6.0)) -> None:
    ax.set_xlim(*a_range)
    ax.set_ylim(*TWO_DOF_B_RANGE)
    ax.set_xlabel(TWO_DOF_A_LABEL)
    ax.set_ylabel(TWO_DOF_B_LABEL)
    ax.grid(True, alpha=0.3)


def stable_region(params: TwoDofParameters, a_values: np.ndarray,
                  b_values: np.ndarray) -> np.ndarray:
    """Boolean grid ``[b, a]``: every eigenvalue of ``A + B [a b] C`` in the open left half."""
    model = TwoDofModel(params)
    base, inp, out = model.state_matrix(), model.input_matrix(), model.output_matrix_state()
    aa, bb = np.meshgrid(a_values, b_values)
    rows = aa[..., None] * out[0] + bb[..., None] * out[1]
    closed = base + inp[:, None] * rows[..., None, :]
    return np.all(np.linalg.eigvals(closed).real < 0, axis=-1)


def figure_3(path: Path) -> Path:
    """Fig. 3: loci of the healthy 2-DOF system and the regions they separate."""
    params = TwoDofParameters()
    fig, ax = plt.subplots(figsize=FIGSIZE)
    a_values = np.linspace(-12.0, 6.0, 361)
    b_values = _b_grid(201)
    stable = stable_region(params, a_values, b_values)
    ax.contourf(a_values, b_values, stable.astype(float), levels=[0.5, 1.5],
                colors=["0.88"])
    _two_dof_loci(ax, params, "black", "$k_1 = k_2 = 1$")
    ax.plot([-3.0], [1.0], "o", color="tab:red", label="$(a, b) = (-3, 1)$ (Section 3)")
    ax.text(-2.2, -3.0, "origin stable", ha="center")
    ax.text(-10.5, 0.0, "limit cycle\n(beyond Hopf)", ha="center")
    ax.text(2.5, 2.5, "two new fixed points\n(beyond pitchfork)", ha="center")
    _two_dof_axes(ax)
    ax.set_title("Fig. 3: 2-DOF Hopf and pitchfork loci (healthy)")
    ax.legend(loc="lower right", fontsize="small")
    return _save(fig, path)


def _two_dof_cases(path: Path, cases, title: str) -> Path:
    fig, ax = plt.subplots(figsize=FIGSIZE)
    for (label, params), colour in zip(cases, ("black",) + DAMAGE_COLOURS, strict=False):
        _two_dof_loci(ax, params, colour, label)
    _two_dof_axes(ax)
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize="small", ncol=1)
    return _save(fig, path)


def figure_4(path: Path) -> Path:
    """Fig. 4: loci for k1 = 1 (healthy), 0.9 and 0.8."""
    cases = [(f"$k_1 = {k:g}$", TwoDofParameters(k1=k)) for k in (1.0, 0.9, 0.8)]
    return _two_dof_cases(path, cases, "Fig. 4: 2-DOF loci for damage in $k_1$")


def figure_5(path: Path) -> Path:
    """Fig. 5: healthy, k1 = 0.9, k2 = 0.9 and k1 = k2 = 0.9."""
    cases = [("healthy", TwoDofParameters()), ("$k_1 = 0.9$", TwoDofParameters(k1=0.9)),
             ("$k_2 = 0.9$", TwoDofParameters(k2=0.9)),
             ("$k_1 = k_2 = 0.9$", TwoDofParameters(k1=0.9, k2=0.9))]
    return _two_dof_cases(path, cases, "Fig. 5: single and simultaneous damage in $k_1$, $k_2$")


def figure_8(path: Path, b_points: np.ndarray, a_mean: np.ndarray, a_std: np.ndarray,
             damaged: TwoDofParameters) -> Path:
    """Fig. 8: exact Hopf boundaries and the noisy points' mean +- one standard deviation."""
    fig, ax = plt.subplots(figsize=FIGSIZE)
    b = np.linspace(-3.0, 5.0, 400)
    ax.plot(hopf_boundary_a(b, TwoDofParameters()), b, "-", color="black",
            label="exact Hopf, healthy ($k_1 = k_2 = 1$)")
    ax.plot(hopf_boundary_a(b, damaged), b, "-", color="tab:red",
            label=f"exact Hopf, damaged ($k_1 = {damaged.k1:g}$, $k_2 = {damaged.k2:g}$)")
    ax.errorbar(a_mean, b_points, xerr=a_std, fmt="o", markersize=4, markerfacecolor="none",
                color="tab:blue", capsize=5,
                label=r"noisy points: mean $\pm$ std ($\sigma_a = 0.05$)")
    ax.set_xlabel(TWO_DOF_A_LABEL)
    ax.set_ylabel(TWO_DOF_B_LABEL)
    ax.set_ylim(-3.0, 5.0)
    ax.grid(True, alpha=0.3)
    ax.set_title("Fig. 8: exact boundaries and noisy data points")
    ax.legend(loc="upper right", fontsize="small")
    return _save(fig, path)


#: Markers drawn along a panel curve (about).
MARKERS_PER_CURVE = 10
#: Line style per panel scenario (the same in Figs. 13 and 14): colour, line, marker.
PANEL_STYLES = {
    "healthy": ("black", "-", None),
    "mid10": ("tab:red", "--", "o"),
    "mid20": ("tab:blue", "-.", "s"),
    "quarter10": ("tab:green", ":", "^"),
    "both10": ("tab:orange", (0, (6, 2, 1, 2, 1, 2)), "v"),
}


def _panel_figure(path: Path, curves, title: str) -> Path:
    """``curves``: ``(scenario, label, a, b)`` with scenario a key of :data:`PANEL_STYLES`."""
    fig, ax = plt.subplots(figsize=FIGSIZE)
    for scenario, label, a, b in curves:
        colour, style, marker = PANEL_STYLES[scenario]
        ax.plot(a, b, linestyle=style, color=colour, marker=marker,
                markevery=max(1, len(a) // MARKERS_PER_CURVE),
                markerfacecolor="none", label=label)
    ax.set_xlabel(PANEL_A_LABEL)
    ax.set_ylabel(PANEL_B_LABEL)
    ax.grid(True, alpha=0.3)
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize="small")
    return _save(fig, path)


def figure_13(path: Path, curves) -> Path:
    """Fig. 13: panel Hopf boundaries, healthy and damage levels at x = 1/2."""
    return _panel_figure(path, curves, "Fig. 13: panel Hopf boundaries, damage levels "
                                       "at $x = 1/2$")


def figure_14(path: Path, curves) -> Path:
    """Fig. 14: panel Hopf boundaries, healthy and damage locations."""
    return _panel_figure(path, curves, "Fig. 14: panel Hopf boundaries, damage locations")


def _scenario_plot(ax, scenario: str, x, y, label: str, *, markers: bool) -> None:
    colour, style, marker = PANEL_STYLES[scenario]
    ax.plot(x, y, linestyle=style, color=colour, marker=marker if markers else None,
            markerfacecolor="none", label=label)


def figure_15(path: Path, series) -> Path:
    """Fig. 15: limit-cycle amplitude at the sensor along the boundary, per scenario.

    ``series``: ``(scenario, label, b, amplitude)`` with scenario a key of
    :data:`PANEL_STYLES` (NaN amplitudes, no settled cycle, leave gaps).
    """
    fig, ax = plt.subplots(figsize=FIGSIZE)
    for scenario, label, b, amplitude in series:
        _scenario_plot(ax, scenario, b, amplitude, label, markers=True)
    ax.set_xlabel(PANEL_B_LABEL)
    ax.set_ylabel(r"limit-cycle amplitude $\max |w(x_s)|$")
    ax.grid(True, alpha=0.3)
    ax.set_title("Fig. 15: limit-cycle amplitude 1 % past the Hopf boundary")
    ax.legend(loc="best", fontsize="small")
    return _save(fig, path)


def figure_16(path: Path, portraits) -> Path:
    """Fig. 16: limit cycles in the (w, dw/dtau) plane at the sensor at b = 0, per scenario.

    ``portraits``: ``(scenario, label, w, dw)`` over one period.
    """
    fig, ax = plt.subplots(figsize=FIGSIZE)
    for scenario, label, w, dw in portraits:
        _scenario_plot(ax, scenario, w, dw, label, markers=False)
    ax.set_xlabel(r"$w(x_s)$")
    ax.set_ylabel(r"$dw/d\tau\,(x_s)$")
    ax.grid(True, alpha=0.3)
    ax.set_title("Fig. 16: limit cycles at $b = 0$, 1 % past the Hopf point")
    ax.legend(loc="upper right", fontsize="small")
    return _save(fig, path)
