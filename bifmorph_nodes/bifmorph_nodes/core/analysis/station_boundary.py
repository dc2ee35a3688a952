"""The first boundary of either kind, and how damage moves it.

Away from mid-panel the loop often loses stability through a real
eigenvalue instead of the flutter pair (issue 15, NOTES.md): at a station at
``x = 1/4`` there is no Hopf point for ``a`` in [-3000, 0] on the continuous
loop, and a divergence (pitchfork) at ``a = +57.45``. :func:`first_boundary`
returns whichever comes first in the chosen direction, with its ``kind`` and
``station``; :func:`level_sensitivities` gives ``d a* / d level`` of
one-section damage at every node for both kinds, on the point's own loop
(continuous or sampled), from the exact eigenvalue derivative of
:func:`.stability.stiffness_row_sensitivities`.

A pitchfork point is the same on the continuous loop and on every sampled
loop (the hold keeps the static gain: ``(Phi - I)^-1 Gamma = A^-1 B``), and so
is its sensitivity; a Hopf point is not.
"""
from __future__ import annotations

import cmath
from dataclasses import replace

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from ..models.panel import PanelModel
from ..models.stations import station_of, station_plant
from ..validation import (
    ConvergenceError,
    ParameterError,
    require_choice,
    require_positive,
    require_real,
)
from .boundary import BoundaryPoint, _scan, _solve_crossing, pitchfork_point, static_scale
from .stability import (
    CONTINUOUS,
    Loop,
    loop_matrices,
    stiffness_row_sensitivities,
    tracked_eigenvalue,
)

#: Kinds :func:`first_boundary` returns (a sampled loop's flip, z through -1, is refused:
#: no sweep design interrogates it).
BOUNDARY_KINDS = ("hopf", "pitchfork")


def first_boundary(plant, b: float, loop: Loop = CONTINUOUS, *, direction: int = -1,
                   a_limit: float | None = None, tol: float | None = None) -> BoundaryPoint:
    """The first Hopf or pitchfork point met when ``|a|`` grows from 0 in ``direction``.

    The outward scan of :func:`.boundary.first_instability` (true spectral
    abscissa or radius, so a Hopf point of any mode counts) brackets the first
    crossing. When the exact pitchfork (:func:`.boundary.pitchfork_point`)
    lies in that bracket with a stable origin just before it, it is the
    answer; otherwise the bracket is solved by the safeguarded Newton
    iteration of :func:`.boundary.first_instability`.

    Parameters
    ----------
    plant : SecondOrderPlant
    b : float
    loop : ContinuousLoop or SampledLoop
    direction : {-1, +1}
        Sign of ``a`` scanned (flutter lies at ``a < 0``, divergence at ``a > 0``).
    a_limit : float, optional
        Largest ``|a|`` scanned (default ``1e4`` static gain scales, as
        :func:`.boundary.first_instability`).
    tol : float, optional
        Absolute tolerance on ``a`` of a Hopf point.

    Returns
    -------
    BoundaryPoint
        ``kind`` 'hopf' or 'pitchfork', ``station`` from the plant
        (:func:`.stations.station_of`).

    Raises
    ------
    ParameterError
        For bad arguments.
    ConvergenceError
        If the origin is unstable at ``a = 0``, nothing crosses within the
        limit, or the first crossing is a flip (``z`` through -1).
    """
    mats = loop_matrices(plant, loop)
    b = require_real("b", b)
    direction = require_choice("direction", direction, (-1, 1))
    scale = static_scale(mats)
    limit = 1e4 * scale if a_limit is None else require_positive("a_limit", a_limit)
    try:
        pitchfork = pitchfork_point(plant, b, loop)
    except ConvergenceError:  # the static gain to y1 vanishes: no pitchfork at this b
        pitchfork = None
    near, far, start, end = _scan(mats, b, 0.0, direction, scale, limit)
    if (pitchfork is not None and pitchfork.status == "converged"
            and min(near, far) < pitchfork.a <= max(near, far)):
        point = pitchfork
    else:
        point = _solve_crossing(mats, b, near, far, start, end, tol)
        if point.kind != "hopf":  # a real crossing other than the exact pitchfork: z = -1
            raise ConvergenceError(
                f"the first instability at b = {b:g} ({loop.describe()}) is a {point.kind} "
                f"at a = {point.a:.6g}, neither a Hopf point nor a pitchfork")
    return replace(point, station=station_of(plant))


def boundary_sensitivities(plant, point: BoundaryPoint, operator) -> np.ndarray:
    """``d a* / d s_j`` of a Hopf or pitchfork point for row-wise stiffness changes.

    Row ``j`` of the stiffness changes by ``s_j`` times row ``j`` of
    ``operator``; ``a*`` moves so that the critical eigenvalue stays neutral:
    ``d a* / d s_j = -(d sigma / d s_j) / (d sigma / d a)``, both from the
    left/right eigenvectors of the point's own closed-loop matrix.

    Parameters
    ----------
    plant : SecondOrderPlant
        The plant the point belongs to.
    point : BoundaryPoint
        Of kind 'hopf' or 'pitchfork', solved on ``point.loop``.
    operator : sparse or dense matrix (dof, dof)

    Returns
    -------
    ndarray (dof,)

    Raises
    ------
    ParameterError
        For another kind of point.
    ConvergenceError
        If the critical eigenvalue does not move with ``a`` at the point
        (``d sigma / d a = 0``: the boundary is not a function of the stiffness).
    """
    if not isinstance(point, BoundaryPoint) or point.kind not in BOUNDARY_KINDS:
        raise ParameterError(f"point must be a Hopf or pitchfork BoundaryPoint, got {point!r}")
    crit = tracked_eigenvalue(plant, point.a, point.b, _neutral_eigenvalue(point), point.loop)
    slope = crit.gradient[0]
    if not abs(slope) > 0:
        raise ConvergenceError(
            f"the critical eigenvalue at a = {point.a:.6g}, b = {point.b:g} does not move with "
            f"a (d sigma / d a = {slope})")
    dsigma = stiffness_row_sensitivities(plant, point.a, point.b, crit.eigenvalue, operator,
                                         point.loop)
    return -dsigma / slope


def _neutral_eigenvalue(point: BoundaryPoint) -> complex:
    """Where the critical eigenvalue sits at the point: ``i omega`` or ``e^{i omega h}``."""
    if point.loop.sampled:
        return cmath.exp(1j * point.frequency * point.loop.period)
    return 1j * point.frequency


def stiffness_ratio_operator(panel: PanelModel) -> sp.csr_matrix:
    """``d L / d S_r``: row ``j`` is the stiffness row's change per unit ``S_r`` at node ``j``.

    From :mod:`.panel`: ``L = -diag(S_r) D4 + R_x diag(S_r) D2 - lambda D1``.
    """
    if not isinstance(panel, PanelModel):
        raise ParameterError(f"panel must be a PanelModel, got {type(panel).__name__}")
    d2 = panel.second_difference
    return (-(d2 @ d2) + panel.params.inplane_load * d2).tocsr()


def level_sensitivities(panel: PanelModel, point: BoundaryPoint) -> np.ndarray:
    """``d a* / d level`` of one-section damage at every interior node.

    ``level`` is the stiffness loss on top of the panel's own ratio
    (``S_r = S_r0 (1 - level)``, as :func:`.panel.section_damage` over one
    section centred on a node), so ``d S_r = -S_r0 d level``.

    Returns
    -------
    ndarray (dof,)
        Entry ``j`` for the node at ``x = (j + 1) / m``; divide by ``point.a``
        for the relative shift per unit level.
    """
    per_ratio = boundary_sensitivities(panel, point, stiffness_ratio_operator(panel))
    return -panel.stiffness_ratio * per_ratio


def static_pitchfork(panel: PanelModel, b: float) -> tuple[float, np.ndarray]:
    """The pitchfork ``a*`` at ``b`` and its ``d a* / d level`` at every node, from statics.

    At ``lambda = 0`` (Eq. (4)) ``L w + B (a y1 + b y2) = 0`` has a nonzero
    solution when ``1 + a g1 + b g2 = 0`` with the static gain ``g = C L^-1 B``;
    with ``dL/dS_j = E_j R`` (:func:`stiffness_ratio_operator`),
    ``dg / dS_j = -(C L^-1 e_j)(R L^-1 B)_j``. Two sparse solves and no
    eigenvalues: what the planner evaluates on its whole grid. The point is the
    same on every loop; whether it is the *first* crossing is not checked here
    (:func:`first_boundary` does).

    Returns
    -------
    (float, ndarray (dof,))
        ``a*`` and ``d a* / d level`` (as :func:`level_sensitivities`).

    Raises
    ------
    ConvergenceError
        If the static gain to ``y1`` vanishes (no pitchfork at this ``b``).
    """
    if not isinstance(panel, PanelModel):
        raise ParameterError(f"panel must be a PanelModel, got {type(panel).__name__}")
    b = require_real("b", b)
    lu = splu(panel.stiffness_operator.tocsc())
    response = lu.solve(panel.input_vector)                   # L^-1 B
    adjoint = lu.solve(panel.output_matrix.T.copy(), trans="T").T  # rows C L^-1
    gain = panel.output_matrix @ response
    if abs(gain[0]) < 1e-14 * max(1.0, abs(gain[1])):
        raise ConvergenceError(f"no pitchfork at b = {b:g}: the static gain to y1 vanishes")
    a = float(-(1.0 + b * gain[1]) / gain[0])
    dgain = -adjoint * (stiffness_ratio_operator(panel) @ response)[None, :]  # (2, dof)
    da_dratio = -(a * dgain[0] + b * dgain[1]) / gain[0]
    return a, -panel.stiffness_ratio * da_dratio


def predicted_boundary(params, station, b: float, kind: str, loop: Loop = CONTINUOUS,
                       ) -> tuple[BoundaryPoint, np.ndarray]:
    """The healthy point of one observation ``(station, b, kind)`` and its ``d a* / d level``.

    What a damage map needs per observation: ``'pitchfork'`` from
    :func:`.boundary.pitchfork_point` (exact; ``status`` says whether it is the
    first crossing) with :func:`static_pitchfork`'s sensitivities; ``'hopf'``
    from :func:`first_boundary` at ``a < 0`` with :func:`level_sensitivities`.

    Parameters
    ----------
    params : PanelParameters
        The healthy panel (its sensor/actuator locations are replaced by the station's).
    station : Station or float
    b : float
    kind : {'hopf', 'pitchfork'}
    loop : ContinuousLoop or SampledLoop

    Returns
    -------
    (BoundaryPoint, ndarray (dof,))
        The point (with ``station``) and ``d a* / d level`` at every interior node.

    Raises
    ------
    ConvergenceError
        If there is no such point, or (``'hopf'``) the first instability at ``a < 0``
        is not a Hopf point.
    """
    kind = require_choice("kind", kind, BOUNDARY_KINDS)
    plant = station_plant(params, station)
    if kind == "pitchfork":
        point = replace(pitchfork_point(plant, b, loop), station=station_of(plant))
        return point, static_pitchfork(plant, b)[1]
    point = first_boundary(plant, b, loop, direction=-1)
    if point.kind != "hopf":
        raise ConvergenceError(f"no Hopf point first at a < 0 for station {station_of(plant):g}, "
                               f"b = {b:g}: the first crossing is a {point.kind}")
    return point, level_sensitivities(plant, point)
