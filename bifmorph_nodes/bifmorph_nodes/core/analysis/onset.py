"""Onset analysis of sensor records: modes, growth rates, flutter margin, jumps.

Pure signal analysis of uniformly sampled sensor outputs (``w`` and ``w'`` at
``x_s``, period ``h``); nothing here knows about the plant. Four tools:

- :func:`estimate_modes`: the damped modes (frequency and growth rate) that
  dominate a window, by a multi-channel matrix pencil. Both channels share
  the poles, so ``w'``, which sees the modes antisymmetric about ``x = 1/2``
  that ``w`` at mid-panel barely sees, helps resolve the pair.
- :func:`growth_rate`: the growth rate of the envelope of one channel, a
  robust (Theil-Sen) fit that needs no model order.
- :func:`flutter_margin_prediction`: the ``a`` at which two approaching modes
  go unstable, extrapolated from a few subcritical dwell points. For the
  panel at ``b = 0`` the Hopf point is a coupled-mode flutter: the first
  mode, stiffened by the restoring feedback ``a < 0`` at mid-panel, climbs
  towards the second (closed-loop eigenvalues, m = 80, h = 0.0005:
  ``omega_1 = 25.2, 28.6, 30.5, 31.4`` and ``omega_2 = 33.4, 33.0, 32.4,
  31.9`` at ``a = -300, -400, -450, -466``) while the decay rate of the first
  stays near -0.4 until ~1 % before the onset. Measured on those exact
  eigenvalues, from three dwell points 10 %, 6.7 % and 3.3 % short of the
  sampled-loop crossing (-466.09): the Zimmerman-Weissenburger margin with a
  quadratic fit predicts it to 0.01 %, (omega_2^2 - omega_1^2)^2 to 0.4 %,
  the gap omega_2 - omega_1 to 2 %, a quadratic in the growth rate to 9 %.
  The sampled loop veers (the pair never coalesces exactly) and the margin,
  built from frequencies *and* dampings, is the one that sees it.
- :class:`JumpDetector`: the amplitude jump of a subcritical onset.

``estimate_modes(..., real=True)`` gives the non-oscillating modes instead,
for a divergence (pitchfork) onset, where a real eigenvalue crosses zero:
at a station at x = 1/4 (b = 0, h = 0.0005) the first mode's frequency falls
from 7.9 at a = 0 to 0.67 at 1 % short of the pitchfork (a* = 57.45) with its
decay rate on a plateau at -0.51, splits into two real modes ~0.2 % short of
it, and the upper one crosses zero with slope ~1.1 per unit a (exact
sampled-loop eigenvalues: -0.075 at 0.1 % short, +0.065 at 0.1 % past).
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sl
import scipy.signal as ss
import scipy.stats as st

from ..validation import ConvergenceError, ParameterError, require_choice, require_int
from .fed_back_noise import white_noise_level

#: Model order (number of complex exponentials) of the matrix pencil. A kick
#: at mid-panel excites the approaching pair, the next symmetric modes and
#: aliased high modes; 16 captures all that carry energy after decimation
#: (measured: 8 biases the pair's damping by 2 %, 12 and more agree to 1e-4).
DEFAULT_MODEL_ORDER = 16
#: Singular values of the Hankel matrix below this multiple of the noise
#: floor (the median of those past twice the model order) are left out of the
#: model, so that noise does not become spurious modes.
NOISE_FLOOR_FACTOR = 3.0
#: A channel whose noise estimate is below this fraction of its RMS counts as
#: noise-free and is scaled by its RMS instead.
NOISELESS_FRACTION = 1e-3
#: Extra model order of the second fit whose pole shift measures the model error.
ORDER_PROBE = 4
#: Residual-bootstrap refits behind each error estimate (and their fixed seed).
BOOTSTRAP_REPLICATES = 8
BOOTSTRAP_SEED = 20050101
#: Samples per window after decimation. Block averaging over ``q`` samples
#: is an LTI filter, so it keeps the poles exactly; ~200 points keep the
#: Hankel SVD at ~1 ms while resolving modes up to ~100 per window length.
DECIMATED_SAMPLES = 200
#: Flutter-margin methods of :func:`flutter_margin_prediction`.
MARGIN_METHODS = ("zimmerman", "frequency_gap", "gap_squared")
#: Blocks the envelope is averaged into before the Theil-Sen fit of
#: :func:`growth_rate` (Theil-Sen is quadratic in the number of points).
ENVELOPE_BLOCKS = 60
#: Fraction of the window dropped at each end of the Hilbert envelope
#: (the analytic signal of a finite record rings at its ends).
ENVELOPE_TRIM = 0.1
#: Default ratio of the jump amplitude to the kicked amplitude for
#: :class:`JumpDetector`. A subcritical jump goes from the kick (~1e-3 at
#: the sensor) to the large limit cycle (~0.03-0.12, NOTES.md: a factor
#: 30-100); linear growth just past the onset (sigma <= 0.05 per tau at
#: 0.1 % past, over a 10-tau dwell) gives at most e^0.5 = 1.6. Ten separates them.
JUMP_RATIO = 10.0
#: Consecutive blocks above the threshold before the jump is declared, so
#: one noisy sample or the kick's own transient does not fire it.
JUMP_HOLD_BLOCKS = 3


@dataclass(frozen=True)
class ModeEstimate:
    """One damped mode ``exp((growth_rate + i frequency) t)`` found in a record.

    Attributes
    ----------
    frequency : float
        Damped frequency (rad per time unit, >= 0).
    growth_rate : float
        Real part ``sigma`` of the eigenvalue (per time unit; < 0 decays).
    amplitudes : tuple of float
        Magnitude of the mode in each channel at the window's start (channel units).
    energy_fraction : float
        Share of the fitted signal energy (channels weighted as in the fit).
    growth_rate_error, frequency_error : float
        Standard-error estimates: the spread over residual-bootstrap refits
        (noise, and the coupling of close modes), combined with the change of
        the pole when the model order grows by :data:`ORDER_PROBE` (model error).
    residual : float
        RMS of the fit residual relative to the RMS of the record (whole fit).
    """

    frequency: float
    growth_rate: float
    amplitudes: tuple[float, ...]
    energy_fraction: float
    growth_rate_error: float = 0.0
    frequency_error: float = 0.0
    residual: float = 0.0

    @property
    def eigenvalue(self) -> complex:
        """``sigma + i omega``."""
        return complex(self.growth_rate, self.frequency)

    @property
    def damping_ratio(self) -> float:
        """``-sigma / |lambda|`` (negative when the mode grows)."""
        return -self.growth_rate / max(abs(self.eigenvalue), np.finfo(float).tiny)


@dataclass(frozen=True)
class GrowthEstimate:
    """Envelope growth rate of one channel, with a confidence interval.

    Attributes
    ----------
    rate : float
        Slope of ``ln(envelope)`` (per time unit).
    lower, upper : float
        Theil-Sen confidence interval of the slope.
    amplitude : float
        Fitted envelope at the start of the window.
    """

    rate: float
    lower: float
    upper: float
    amplitude: float


@dataclass(frozen=True)
class MarginPrediction:
    """Where a flutter margin fitted over dwell points reaches zero.

    Attributes
    ----------
    a : float
        Predicted gain of the crossing.
    method : str
        One of :data:`MARGIN_METHODS`.
    margins : tuple of float
        The margin at each dwell point (positive on the stable side).
    degree : int
        Degree of the polynomial fitted to the margins.
    """

    a: float
    method: str
    margins: tuple[float, ...]
    degree: int


def _as_window(t, channels) -> tuple[np.ndarray, np.ndarray, float]:
    t = np.asarray(t, dtype=float)
    y = np.asarray(channels, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    if t.ndim != 1 or y.ndim != 2 or y.shape[0] != t.size:
        raise ParameterError(
            f"channels must have shape (len(t),) or (len(t), n_channels), got {y.shape} "
            f"for {t.size} times")
    if t.size < 8:
        raise ParameterError(f"the window must hold at least 8 samples, got {t.size}")
    dt = (t[-1] - t[0]) / (t.size - 1)
    if not dt > 0 or not np.allclose(np.diff(t), dt, rtol=1e-6, atol=0.0):
        raise ParameterError("t must be uniformly sampled and increasing")
    if not np.isfinite(y).all():
        raise ParameterError("channels must be finite")
    return t, y, dt


def _pencil(y: np.ndarray, dt: float, order: int):
    """Poles ``s`` (continuous), complex amplitudes (modes x channels) and the
    residual of the fit relative to the record."""
    n, channels = y.shape
    rows = n // 2
    hankel = np.vstack([sl.hankel(y[: n - rows, c], y[n - rows - 1:, c])
                        for c in range(channels)])
    _, sing, vt = np.linalg.svd(hankel, full_matrices=False)
    # white noise spreads evenly over the singular values: the ones past twice the
    # order estimate its floor, and components within a few times it are noise
    floor = np.median(sing[2 * order:]) if sing.size > 2 * order else 0.0
    signal = sing > max(sing[0] * 1e-13, NOISE_FLOOR_FACTOR * floor)
    order = max(2, min(order, int(np.count_nonzero(signal)), rows))
    v = vt[:order].T
    z = np.linalg.eigvals(np.linalg.lstsq(v[:-1], v[1:], rcond=None)[0])
    vander = z[None, :] ** np.arange(n)[:, None]
    amps, *_ = np.linalg.lstsq(vander, y.astype(complex), rcond=None)
    fit = (vander @ amps).real
    error = y - fit
    residual = float(np.linalg.norm(error) / max(np.linalg.norm(y), np.finfo(float).tiny))
    with np.errstate(divide="ignore"):
        s = np.log(z.astype(complex)) / dt
    return s, amps, residual


def _bootstrap_spread(y: np.ndarray, dt: float, order: int, s: np.ndarray, amps: np.ndarray,
                      targets: np.ndarray, replicates: int) -> list[tuple[float, float]]:
    """Standard deviations of the target poles over residual-bootstrap refits.

    The fitted model plus the residuals resampled in blocks (which keeps
    their correlation from the block averaging) is refitted ``replicates``
    times with a fixed seed, so the same record always gets the same errors.
    """
    n = y.shape[0]
    vander = np.exp(np.outer(np.arange(n) * dt, s))
    fit = (vander @ amps).real
    residual = y - fit
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    block = max(1, n // 20)
    starts = np.arange(0, n - block + 1)
    found = np.empty((replicates, targets.size), dtype=complex)
    for r in range(replicates):
        picks = rng.choice(starts, size=-(-n // block))
        resampled = np.concatenate([residual[p:p + block] for p in picks])[:n]
        poles = _pencil(fit + resampled, dt, order)[0]
        found[r] = [poles[np.argmin(np.abs(poles - t))] for t in targets]
    return [(float(found[:, i].real.std()), float(found[:, i].imag.std()))
            for i in range(targets.size)]


def estimate_modes(t, channels, count: int = 2, *, order: int = DEFAULT_MODEL_ORDER,
                   band: tuple[float, float] = (0.0, math.inf),
                   bootstrap: int = BOOTSTRAP_REPLICATES,
                   real: bool = False) -> tuple[ModeEstimate, ...]:
    """The ``count`` most energetic damped modes of a window, by a matrix pencil.

    Parameters
    ----------
    t : array_like (n,)
        Uniform sample times.
    channels : array_like (n,) or (n, c)
        One or more records sharing the modes (e.g. columns ``w``, ``w'``).
        Each is weighted by the inverse of its white-noise level (so a clean
        ``w'`` is not drowned by a noisy ``w``), or of its RMS when noise-free.
    count : int
        Number of modes returned (>= 1).
    order : int
        Number of complex exponentials fitted (>= 2 count); see
        :data:`DEFAULT_MODEL_ORDER`.
    band : (float, float)
        Only modes with a frequency in ``[low, high]`` compete.
    bootstrap : int
        Residual-bootstrap refits for the errors (>= 0); 0 leaves only the
        model-order term (each refit costs one more pencil, ~5 ms).
    real : bool
        The non-oscillating modes instead (``band`` is then ignored): poles
        whose frequency is below half a cycle per window, which the window
        cannot tell from a real exponential (one of a conjugate pair counts).

    Returns
    -------
    tuple of ModeEstimate
        Sorted by frequency (``real``: by growth rate, largest first); fewer
        than ``count`` if the band holds fewer.

    Raises
    ------
    ParameterError
        For a non-uniform or too short window, non-finite data, bad ``count``.

    Notes
    -----
    The window is block-averaged to about :data:`DECIMATED_SAMPLES` points
    (exact for exponentials: only their amplitudes change), all channels'
    Hankel matrices are stacked, and the poles are the eigenvalues of the
    shift-invariance of the leading right singular vectors.
    """
    count = require_int("count", count, minimum=1)
    order = require_int("order", order, minimum=2 * count)
    bootstrap = require_int("bootstrap", bootstrap, minimum=0)
    t, y, dt = _as_window(t, channels)
    low, high = band
    q = max(1, t.size // DECIMATED_SAMPLES)
    n = (t.size // q) * q
    yd = y[:n].reshape(-1, q, y.shape[1]).mean(axis=1)
    # weight each channel by its white-noise level (pre-whitening), estimated from
    # the second differences of the raw samples, where a mode at omega h << 1 is
    # attenuated by (omega h)^2; noise-free channels fall back to their RMS
    noise = white_noise_level(y)
    rms = np.sqrt((yd ** 2).mean(axis=0))
    keep = rms > 0
    if not keep.any():
        return ()
    unit = np.maximum(noise, NOISELESS_FRACTION * rms)  # each channel's unit in the fit
    yd = yd[:, keep] / unit[keep]
    step = q * dt
    s, amps, residual = _pencil(yd, step, order)
    if real:  # a real pole is its own conjugate: its share of the signal counts once
        resolution = math.pi / (t[-1] - t[0])
        upper = (s.imag >= 0) & (s.imag <= resolution)
        pairing = np.where(s.imag > 0, 2.0, 1.0)
    else:
        upper = (s.imag > 0) & (s.imag >= low) & (s.imag <= high)
        pairing = np.full(s.shape, 2.0)
    if not upper.any():
        return ()
    # energy over the window of each mode in the weighted channels (conjugate pair: x 2)
    decay = np.abs(np.exp(s * step)) ** 2
    length = yd.shape[0]
    with np.errstate(over="ignore", invalid="ignore"):
        sums = np.where(np.isclose(decay, 1.0), length,
                        (decay ** length - 1.0) / (decay - 1.0))
    energy = pairing * (np.abs(amps) ** 2).sum(axis=1) * np.real(sums)
    total = energy[upper].sum()
    chosen = np.flatnonzero(upper)[np.argsort(-energy[upper])][:count]
    chosen = chosen[np.argsort(-s[chosen].real if real else s[chosen].imag)]
    richer = _pencil(yd, step, order + ORDER_PROBE)[0]
    spread = _bootstrap_spread(yd, step, order, s, amps, s[chosen], bootstrap) if bootstrap \
        else [(0.0, 0.0)] * chosen.size
    modes = []
    scale = np.zeros(y.shape[1])
    for index, (spread_sigma, spread_omega) in zip(chosen, spread, strict=True):
        lam = s[index]
        moved = richer[np.argmin(np.abs(richer - lam))] - lam
        # undo the block average's gain on this exponential, (1 - z^q) / (q (1 - z))
        z = np.exp(lam * dt)
        gain = 1.0 if q == 1 else (1 - z ** q) / (q * (1 - z))
        scale[keep] = pairing[index] * np.abs(amps[index] / gain) * unit[keep]
        modes.append(ModeEstimate(
            frequency=float(lam.imag), growth_rate=float(lam.real),
            amplitudes=tuple(float(v) for v in scale),
            energy_fraction=float(energy[index] / total),
            growth_rate_error=float(math.hypot(spread_sigma, moved.real)),
            frequency_error=float(math.hypot(spread_omega, moved.imag)),
            residual=residual))
    return tuple(modes)


def growth_rate(t, signal, *, confidence: float = 0.95) -> GrowthEstimate:
    """Growth rate of a record's envelope (the dominant, kicked response).

    The envelope is ``|analytic signal|`` (Hilbert transform), trimmed at
    both ends, averaged over :data:`ENVELOPE_BLOCKS` blocks; the slope of its
    logarithm is fitted by Theil-Sen, whose median of pairwise slopes
    ignores beating and noise bursts that a least-squares fit follows.

    Parameters
    ----------
    t : array_like (n,)
        Uniform sample times.
    signal : array_like (n,)
        One channel (zero-mean oscillation).
    confidence : float
        Level of the returned slope interval, in (0, 1).

    Returns
    -------
    GrowthEstimate

    Raises
    ------
    ParameterError
        For a bad window or confidence level.
    """
    if not 0.0 < confidence < 1.0:
        raise ParameterError(f"confidence must lie in (0, 1), got {confidence!r}")
    t, y, _ = _as_window(t, signal)
    if y.shape[1] != 1:
        raise ParameterError(f"signal must be one channel, got shape {y.shape}")
    envelope = np.abs(ss.hilbert(y[:, 0] - y[:, 0].mean()))
    cut = int(ENVELOPE_TRIM * t.size)
    envelope, times = envelope[cut: t.size - cut], t[cut: t.size - cut]
    blocks = min(ENVELOPE_BLOCKS, envelope.size)
    size = envelope.size // blocks
    env = envelope[: blocks * size].reshape(blocks, size).mean(axis=1)
    tb = times[: blocks * size].reshape(blocks, size).mean(axis=1)
    logs = np.log(np.maximum(env, np.finfo(float).tiny))
    slope, intercept, low, high = st.theilslopes(logs, tb, alpha=confidence)
    return GrowthEstimate(float(slope), float(low), float(high),
                          float(math.exp(intercept + slope * t[0])))


def _margin(pair: Sequence[ModeEstimate], method: str) -> float:
    low, high = sorted(pair, key=lambda m: m.frequency)
    w1, w2 = low.frequency, high.frequency
    if method == "frequency_gap":
        return w2 - w1
    if method == "gap_squared":
        return (w2 ** 2 - w1 ** 2) ** 2
    # Zimmerman & Weissenburger (1964): Routh's quartic criterion written with
    # the two modes' dampings b_i (here growth rates, < 0 when stable) and frequencies
    b1, b2 = low.growth_rate, high.growth_rate
    p = (w2 ** 2 - w1 ** 2) / 2 + (b2 ** 2 - b1 ** 2) / 2
    mean = (b2 + b1) / 2
    return (p ** 2 + 4 * b1 * b2 * ((w2 ** 2 + w1 ** 2) / 2 + 2 * mean ** 2)
            - ((b2 - b1) / (b2 + b1) * p + 2 * mean ** 2) ** 2)


def flutter_margin_prediction(a_values, mode_estimates, *, method: str = "zimmerman",
                              degree: int | None = None) -> MarginPrediction:
    """Predict the ``a`` where two approaching modes cross into instability.

    Parameters
    ----------
    a_values : sequence of float
        Gains of the subcritical dwell points, in the order visited
        (moving towards the boundary).
    mode_estimates : sequence of sequence of ModeEstimate
        For each dwell point the two modes of the pair (any order).
    method : {'zimmerman', 'frequency_gap', 'gap_squared'}
        ``'zimmerman'``: the Zimmerman-Weissenburger flutter margin, zero at
        the crossing (recommended, see the module notes);
        ``'frequency_gap'``: ``omega_2 - omega_1``; ``'gap_squared'``:
        ``(omega_2^2 - omega_1^2)^2``, both zero at coalescence.
    degree : int, optional
        Degree of the polynomial in ``a`` fitted to the margins; default
        ``min(2, points - 1)`` (the margin of a two-mode system is quadratic
        in a parameter that enters the stiffness linearly).

    Returns
    -------
    MarginPrediction

    Raises
    ------
    ParameterError
        Fewer than two points, mismatched lengths, a point without two
        modes, a bad method or degree.
    ConvergenceError
        If the fitted margin has no zero beyond the last dwell point.
    """
    require_choice("method", method, MARGIN_METHODS)
    a = np.array([float(v) for v in a_values])
    if a.size != len(mode_estimates):
        raise ParameterError(
            f"a_values and mode_estimates must have the same length, got {a.size} and "
            f"{len(mode_estimates)}")
    if a.size < 2:
        raise ParameterError(f"a flutter-margin prediction needs >= 2 dwell points, got {a.size}")
    for i, pair in enumerate(mode_estimates):
        if len(pair) != 2:
            raise ParameterError(
                f"mode_estimates[{i}] must hold two modes, got {len(pair)}")
    degree = min(2, a.size - 1) if degree is None else require_int(
        "degree", degree, minimum=1, maximum=a.size - 1)
    margins = np.array([_margin(pair, method) for pair in mode_estimates])
    # fit in a scaled variable: a ~ 1e2-1e3 and margins ~ 1e5 make polyfit ill-conditioned
    centre, spread = a.mean(), max(np.ptp(a), np.finfo(float).tiny)
    scale = max(np.abs(margins).max(), np.finfo(float).tiny)
    coef = np.polyfit((a - centre) / spread, margins / scale, degree)
    roots = np.roots(coef)
    roots = centre + spread * roots[np.abs(roots.imag) <= 1e-9 * np.maximum(1, abs(roots))].real
    direction = math.copysign(1.0, a[-1] - a[0])
    ahead = roots[(roots - a[-1]) * direction > 0]
    if ahead.size == 0:
        raise ConvergenceError(
            f"the {method} margin fitted over a = {a.tolist()} has no zero beyond "
            f"a = {a[-1]:g}")
    best = ahead[np.argmin(np.abs(ahead - a[-1]))]
    return MarginPrediction(float(best), method, tuple(float(m) for m in margins), degree)


class JumpDetector:
    """Streaming detector of the amplitude jump of a subcritical onset.

    Fed one displacement sample at a time after a kick. The peak ``|w|`` is
    taken per block of ``block_samples`` (about one oscillation period); the
    first block after :meth:`reset` is the reference (the kicked response).
    The jump fires when ``hold_blocks`` consecutive block peaks exceed both
    ``ratio`` times the reference and ``min_amplitude``: a kicked small
    response that grew to a large limit cycle. A decaying kick, or linear
    growth within a dwell, stays far below :data:`JUMP_RATIO`.

    Parameters
    ----------
    block_samples : int
        Samples per block (>= 1), e.g. one period of the flutter frequency.
    ratio : float
        Jump threshold relative to the reference amplitude (> 1).
    min_amplitude : float
        Absolute threshold on the block peak (>= 0), e.g. a fraction of the
        expected limit-cycle amplitude, so noise around a tiny kick cannot
        pass the ratio test.
    hold_blocks : int
        Consecutive blocks over the thresholds (>= 1).
    reference : float, optional
        The small-response amplitude the jump is measured against (> 0);
        default: the peak of the first block.
    """

    def __init__(self, block_samples: int, *, ratio: float = JUMP_RATIO,
                 min_amplitude: float = 0.0, hold_blocks: int = JUMP_HOLD_BLOCKS,
                 reference: float | None = None):
        self.block_samples = require_int("block_samples", block_samples, minimum=1)
        if not ratio > 1.0:
            raise ParameterError(f"ratio must be > 1, got {ratio!r}")
        if not min_amplitude >= 0.0:
            raise ParameterError(f"min_amplitude must be >= 0, got {min_amplitude!r}")
        self.ratio = float(ratio)
        self.min_amplitude = float(min_amplitude)
        self.hold_blocks = require_int("hold_blocks", hold_blocks, minimum=1)
        if reference is not None and not reference > 0:
            raise ParameterError(f"reference must be > 0, got {reference!r}")
        self._given_reference = reference
        self.reset()

    def reset(self) -> None:
        """Start over (the next block becomes the reference unless one was given)."""
        self.reference: float | None = self._given_reference
        self.fired = False
        self.block_peaks: list[float] = []
        self._peak = 0.0
        self._count = 0
        self._over = 0

    @property
    def amplitude(self) -> float:
        """Peak ``|w|`` of the last complete block (0 before the first)."""
        return self.block_peaks[-1] if self.block_peaks else 0.0

    def update(self, displacement: float) -> bool:
        """Feed one sample; True once the jump has been detected."""
        value = abs(displacement)
        if value > self._peak:
            self._peak = value
        self._count += 1
        if self._count < self.block_samples:
            return self.fired
        peak, self._peak, self._count = self._peak, 0.0, 0
        self.block_peaks.append(peak)
        if self.reference is None:
            self.reference = peak
            return self.fired
        threshold = max(self.ratio * self.reference, self.min_amplitude)
        self._over = self._over + 1 if peak > threshold else 0
        if self._over >= self.hold_blocks:
            self.fired = True
        return self.fired
