"""Sensor noise inside a feedback loop: its level and what it does to a growth rate.

A sensor's white noise ``n`` does not only sit on the record: the controller
answers the noisy sample, so the loop is also driven by the force
``a n1 + b n2``, a white process noise at the actuator. Its response is
coloured at the modes' own frequencies, so a matrix pencil cannot tell it
from the kicked free response, and a residual bootstrap (white residuals)
does not see it. Measured on the panel loop (m = 80, h = 0.0005, b = 0,
a = -465.6, noise 6.4e-5 = 0.1 % of the cycle amplitude, default kick, 20
seeds): the least-damped mode's growth rate scatters by 0.13 per time unit
(0.014 with the same noise added to a noise-free record afterwards), while
the bootstrap claims 0.046.

The force noise perturbs each mode's complex amplitude by a random walk
relative to the kick: per sample ``(a n1 + b n2) h / J`` for a kick of
impulse ``J`` at the same node (kick and feedback share the actuator, so
the mode shapes cancel). The log-amplitude then wanders with diffusion
``D = (a^2 s1^2 + b^2 s2^2) h / (2 J^2)`` per time unit, and a slope fitted
over a window ``T`` to a random walk has variance ``6 D / (5 T)``: the error
``sqrt(0.6) sqrt(a^2 s1^2 + b^2 s2^2) sqrt(h / T) / J``, valid near the onset
(``|sigma| T`` of order 1 or less, where the kicked response does not decay
into the noise).
"""
from __future__ import annotations

import math

import numpy as np

from ..validation import ParameterError, require_positive

#: Variance of a least-squares slope over a window T fitted to a Brownian path
#: of unit diffusion is 6 / (5 T); the real part of the complex amplitude's
#: walk carries half the per-sample variance: sqrt(6/5 * 1/2).
RANDOM_WALK_SLOPE_FACTOR = math.sqrt(0.6)
#: How much more the pencil's growth rate scatters than the random-walk slope
#: alone (it also fits the pair's second mode and the amplitudes). Measured
#: against the exact sampled-loop eigenvalues (m = 80, h = 0.0005, b = 0, noise
#: 6.4e-5, kick 2.5, 9 time units, 12 seeds): RMS errors of 0.0145 at 0.1 % short
#: of the onset and 0.0082 at 0.1 % past, against a random-walk slope error of
#: 0.0069 (2.1 and 1.2 times); the one-mode loop of tests/core/test_fed_back_noise.py
#: scatters by 1.2 times. With the bootstrap term added the stated error covers.
PENCIL_EXCESS = 1.6


def white_noise_level(samples) -> np.ndarray:
    """Standard deviation of the white noise on each column of a sampled record.

    From the second differences, where a mode at ``omega h << 1`` is
    attenuated by ``(omega h)^2`` and white noise of variance ``s^2`` has
    variance ``6 s^2``.

    Parameters
    ----------
    samples : array_like (n,) or (n, c)
        Uniformly sampled record(s), n >= 3.

    Returns
    -------
    ndarray (c,)
    """
    y = np.asarray(samples, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    if y.ndim != 2 or y.shape[0] < 3:
        raise ParameterError(f"samples must hold >= 3 rows, got shape {y.shape}")
    return np.std(np.diff(y, 2, axis=0), axis=0) / math.sqrt(6.0)


def fed_back_noise_growth_error(gains, noise_std, period: float, duration: float,
                                kick_impulse: float) -> float:
    """Standard error of a kicked growth rate caused by the sensor noise the loop feeds back.

    Parameters
    ----------
    gains : (float, float)
        The feedback gains ``(a, b)`` on ``(w, w')`` during the window.
    noise_std : (float, float)
        White-noise standard deviations on ``(w, w')`` (>= 0).
    period : float
        Control period ``h`` (> 0).
    duration : float
        Length of the fitted window (> 0, time units).
    kick_impulse : float
        Impulse of the kick that started the free response, force x time (!= 0).

    Returns
    -------
    float
        Per time unit: :data:`PENCIL_EXCESS` x the random-walk slope error of
        the module notes.
    """
    a, b = (float(g) for g in gains)
    s1, s2 = (require_positive(f"noise_std[{i}]", s, allow_zero=True)
              for i, s in enumerate(noise_std))
    require_positive("period", period)
    require_positive("duration", duration)
    if not (math.isfinite(kick_impulse) and kick_impulse != 0):
        raise ParameterError(f"kick_impulse must be finite and != 0, got {kick_impulse!r}")
    force_noise = math.hypot(a * s1, b * s2)
    return (PENCIL_EXCESS * RANDOM_WALK_SLOPE_FACTOR * force_noise
            * math.sqrt(period / duration) / abs(kick_impulse))
