"""The trapezoid's step kernel, compiled by numba (``cache=True``), and its argument layout.

Everything a step does between two LU refreshes of the iteration matrix runs
here without a Python call (see :mod:`.solver` for the method and why): the
solver fills the integer ``layout`` and float ``coefficients`` arrays at the
indices named below, hands over band matrices in row storage, and reads the
outputs and the peak ``|w|`` back from ``readout``. Names without a leading
underscore are this module's interface to :mod:`.solver`.
"""
from __future__ import annotations

import math

import numba
import numpy as np
import scipy.sparse as sp

# The kernel takes band matrices in row storage, the transpose of LAPACK's
# (``rows[j, ku + i - j] = a_ij``): C-contiguous whatever the size, so that
# every plant (a panel, the 1-dof SDOF) calls the one compiled specialization
# (numba types a (k, 1) LAPACK band, both C- and F-contiguous, as C).

# indices into the kernel's integer layout and float coefficients
N, KL, KU, MAXITER, READS_VELOCITY, HAS_LAW, LINEAR_LAW, CUBIC_OUTPUT, \
    STRETCHING, QKL, QKU, TKL, TKU = range(13)
LAYOUT_SIZE = 13
HALF, TOL2, ATOL2, A, B, BETA, GAMMA, FORCE_LIMIT, LINEAR_SLOPE, \
    FORCE_TOL_FACTOR, Q1, Q2, STRETCHING_K, REFERENCE = range(14)
COEFFICIENTS_SIZE = 14
# rows of the kernel's vectors: h B (held force) or h/2 B (the law's), each times
# forces[0]; dv1/df1, dw1/df1; 1 / U_jj of the iteration matrix's LU
FORCE_INPUT, Z_VELOCITY, Z_POSITION, INVERSE_DIAGONAL = range(4)
VECTORS = 4
# what the kernel leaves in its readout after every call: the state's outputs and peak,
# so that a sample costs one compiled call and no numpy call
Y1, Y2, PEAK = range(3)
READOUT_SIZE = 3
WORK_ROWS = 5  # w1, v1, known part of the step equation, N guess, N new
NO_BAND = np.zeros((1, 1))
# the kernel's outcome of a step
CONVERGED, FORCE_NOT_CONVERGED, NEWTON_DIVERGED, NEWTON_NOT_CONVERGED, NOT_FINITE = range(5)


@numba.njit(cache=True)
def _band_product(band, kl, ku, x, y, scale):
    """``y += scale A x`` for ``A`` in row band storage ``band[j, ku + i - j] = a_ij``."""
    n = x.size
    for j in range(n):
        xj = scale * x[j]
        for i in range(max(0, j - ku), min(n, j + kl + 1)):
            y[i] += band[j, ku + i - j] * xj


@numba.njit(cache=True)
def _band_solve(lu, piv, inverse_diagonal, kl, ku, b):
    """``b = M^-1 b`` from ``dgbtrf``'s factors (``lu``: their row storage, 0-based pivots).

    ``inverse_diagonal`` holds ``1 / U_jj``: a division per row would be the
    longest link of the back substitution's dependency chain.
    """
    n = b.size
    diagonal = kl + ku
    for j in range(n - 1):
        swap = piv[j]
        if swap != j:
            b[j], b[swap] = b[swap], b[j]
        bj = b[j]
        for i in range(1, min(kl, n - 1 - j) + 1):
            b[j + i] -= lu[j, diagonal + i] * bj
    for j in range(n - 1, -1, -1):
        b[j] *= inverse_diagonal[j]
        bj = b[j]
        for i in range(max(0, j - diagonal), j):
            b[i] -= lu[j, diagonal + i - j] * bj


@numba.njit(cache=True)
def stretching_scalar(layout, coefficients, quadratic, w):
    """``k w^T Q w`` for ``Q`` in band storage, in one pass."""
    n, kl, ku = w.size, layout[QKL], layout[QKU]
    total = 0.0
    for j in range(n):
        column = 0.0
        for i in range(max(0, j - ku), min(n, j + kl + 1)):
            column += quadratic[j, ku + i - j] * w[i]
        total += column * w[j]
    return coefficients[STRETCHING_K] * total


@numba.njit(cache=True)
def stretching_remainder(layout, coefficients, quadratic, tension, w, out):
    """``out = h/2 (N(w) - J_ref w)`` with ``N(w) = k (w^T Q w) T w``, ``J_ref = k s_ref T``."""
    factor = coefficients[HALF] * (stretching_scalar(layout, coefficients, quadratic, w)
                                    - coefficients[REFERENCE])
    out[:] = 0.0
    _band_product(tension, layout[TKL], layout[TKU], w, out, factor)


@numba.njit(cache=True)
def _law_force(layout, coefficients, y1, y2):
    """``(f, saturated, df/dy1, df/dy2)`` of :class:`.feedback.FeedbackLaw`."""
    z = y1 if layout[CUBIC_OUTPUT] == 0 else y2
    z2 = z * z
    beta, gamma = coefficients[BETA], coefficients[GAMMA]
    requested = coefficients[A] * y1 + coefficients[B] * y2 + z * z2 * (beta - gamma * z2)
    cubic_slope = 3.0 * beta * z2 - 5.0 * gamma * z2 * z2
    dy1 = coefficients[A] + (cubic_slope if layout[CUBIC_OUTPUT] == 0 else 0.0)
    dy2 = coefficients[B] + (cubic_slope if layout[CUBIC_OUTPUT] == 1 else 0.0)
    limit = coefficients[FORCE_LIMIT]
    if abs(requested) > limit:
        return math.copysign(limit, requested), True, dy1, dy2
    return requested, False, dy1, dy2


@numba.njit(cache=True)
def _implicit_force(layout, coefficients, output, output_velocity, w1, v1, force, tol2):
    """Solve ``f1 = law(C w1(f1))``, ``w1(f) = w1 + (h/2)^2 z f``, by scalar Newton.

    ``w1``, ``v1`` are the new state without the implicit force. ``tol2`` bounds
    the squared velocity residual, ``(h/2)^2 |B|^2`` times the squared force
    mismatch. Saturation has zero slope where clipped. Returns ``(f, converged)``.
    """
    y1x, y2x = sensor_outputs(layout, output, output_velocity, w1, v1)
    q1, q2 = coefficients[Q1], coefficients[Q2]
    linear = layout[LINEAR_LAW] == 1
    if linear:  # f = g.y: solved exactly unless it saturates
        requested = coefficients[A] * y1x + coefficients[B] * y2x
        force = requested / coefficients[LINEAR_SLOPE]
        if abs(force) <= coefficients[FORCE_LIMIT]:
            return force, True
    tol2 *= coefficients[FORCE_TOL_FACTOR]
    for _ in range(layout[MAXITER]):
        value, saturated, dy1, dy2 = _law_force(layout, coefficients,
                                                y1x + q1 * force, y2x + q2 * force)
        mismatch = force - value
        if saturated:
            slope = 1.0
        elif linear:
            slope = coefficients[LINEAR_SLOPE]
        else:
            slope = 1.0 - (dy1 * q1 + dy2 * q2)
        force -= mismatch / slope
        if mismatch * mismatch <= tol2:
            return force, True
    return force, False


@numba.njit(cache=True)
def sensor_outputs(layout, output, output_velocity, w, v):
    """``(y1, y2) = C_w w + C_v v`` (``C_v`` only for a plant that reads velocities).

    Loops, not ``np.dot``: a BLAS call per 80-number product costs more than it.
    """
    y1 = y2 = 0.0
    for i in range(w.size):
        y1 += output[0, i] * w[i]
        y2 += output[1, i] * w[i]
    if layout[READS_VELOCITY]:
        for i in range(v.size):
            y1 += output_velocity[0, i] * v[i]
            y2 += output_velocity[1, i] * v[i]
    return y1, y2


@numba.njit(cache=True)
def read_out(layout, output, output_velocity, w, v, readout):
    """``readout = (y1, y2, max |w_i|)`` at the state ``(w, v)`` (NaN entries: no peak)."""
    peak = 0.0
    for i in range(w.size):
        magnitude = abs(w[i])
        if magnitude > peak:
            peak = magnitude
    readout[Y1], readout[Y2] = sensor_outputs(layout, output, output_velocity, w, v)
    readout[PEAK] = peak


@numba.njit(cache=True)
def trapezoid_steps(steps, layout, coefficients, lu, piv, stiffness, velocity, quadratic,
                     tension, output, output_velocity, vectors, w, v, phi, forces, work, counts,
                     readout):
    """Take up to ``steps`` trapezoidal steps in place; ``(outcome, steps taken, detail)``.

    A failed step leaves the state at its start (``detail``: the last residual).
    ``readout`` holds the outputs and peak of the state it leaves.
    """
    outcome = _take_steps(steps, layout, coefficients, lu, piv, stiffness, velocity, quadratic,
                          tension, output, output_velocity, vectors, w, v, phi, forces, work,
                          counts)
    read_out(layout, output, output_velocity, w, v, readout)
    return outcome


@numba.njit(cache=True)
def _take_steps(steps, layout, coefficients, lu, piv, stiffness, velocity, quadratic,
                tension, output, output_velocity, vectors, w, v, phi, forces, work, counts):
    """The steps of :func:`trapezoid_steps`."""
    n, kl, ku = layout[N], layout[KL], layout[KU]
    half = coefficients[HALF]
    has_law, stretching = layout[HAS_LAW] == 1, layout[STRETCHING] == 1
    w1, x, known, guess, new = work[0], work[1], work[2], work[3], work[4]
    for taken in range(steps):
        # explicit end and the known part of the implicit end: v0 + h/2 (...)
        for i in range(n):  # the law's h/2 B f0, or the held h B f
            known[i] = vectors[FORCE_INPUT, i] * forces[0]
        if stretching:
            for i in range(n):
                known[i] += phi[0, i]
                guess[i] = 2.0 * phi[0, i] - phi[1, i]  # linear extrapolation of N to t1
        _band_product(stiffness, kl, ku, w, known, 1.0)
        _band_product(velocity, kl, ku, v, known, 1.0)

        force = 2.0 * forces[0] - forces[1]
        residual_old = math.inf
        converged = False
        for _ in range(layout[MAXITER]):
            counts[0] += 1
            for i in range(n):
                x[i] = known[i] + (guess[i] if stretching else 0.0)
            _band_solve(lu, piv, vectors[INVERSE_DIAGONAL], kl, ku, x)
            for i in range(n):  # w1 = w0 + h/2 (v0 + v1)
                w1[i] = w[i] + half * (v[i] + x[i])
            tol2 = coefficients[TOL2] * (np.dot(x, x) + coefficients[ATOL2])
            if has_law:
                force, found = _implicit_force(layout, coefficients, output, output_velocity,
                                               w1, x, force, tol2)
                if not found:
                    return FORCE_NOT_CONVERGED, taken, math.nan
                for i in range(n):
                    x[i] += vectors[Z_VELOCITY, i] * force
                    w1[i] += vectors[Z_POSITION, i] * force
            if not stretching:
                converged = True
                break
            stretching_remainder(layout, coefficients, quadratic, tension, w1, new)
            residual = 0.0
            for i in range(n):
                residual += (new[i] - guess[i]) ** 2
            if residual <= tol2:
                converged = True
                break
            if residual >= residual_old or not math.isfinite(residual):
                return NEWTON_DIVERGED, taken, math.sqrt(residual)
            residual_old = residual
            guess[:] = new
        if not converged:
            return NEWTON_NOT_CONVERGED, taken, math.sqrt(residual_old)
        if not math.isfinite(tol2):
            return NOT_FINITE, taken, math.nan
        w[:] = w1
        v[:] = x
        if stretching:
            phi[1] = phi[0]
            phi[0] = new
        if has_law:
            forces[1] = forces[0]
            forces[0] = force
        counts[1] += 1
    return CONVERGED, steps, 0.0


# -- helpers -------------------------------------------------------------------------

def bandwidths(matrix) -> tuple[int, int]:
    """``(kl, ku)``: sub- and super-diagonals holding the nonzeros of ``matrix``."""
    coo = sp.coo_matrix(matrix)
    offsets = (coo.col - coo.row)[coo.data != 0]
    if offsets.size == 0:
        return 0, 0
    return int(max(0, -offsets.min())), int(max(0, offsets.max()))


def band_storage(matrix, kl: int, ku: int, *, extra: int = 0) -> np.ndarray:
    """LAPACK band storage ``ab[extra + ku + i - j, j] = a_ij`` (``extra = kl`` for dgbtrf)."""
    coo = sp.coo_matrix(matrix)
    band = np.zeros((extra + kl + ku + 1, coo.shape[1]), order="F")
    np.add.at(band, (extra + ku + coo.row - coo.col, coo.col), coo.data)
    return band
