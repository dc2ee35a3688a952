"""Growth rates of a kicked loop whose sensor noise is fed back (issue 14, item 9).

A one-mode loop stands in for the panel's: an oscillator sampled with a
zero-order hold, its displacement and velocity measured with white noise and
fed back with gains ``(a, b)`` that put it just short of the onset, so the
noise drives it as a white force ``a n1 + b n2``. The exact growth rate is
``ln|z| / h`` of the closed-loop map's eigenvalue, independent of the fit.
"""
import math

import numpy as np
import pytest
import scipy.linalg as sl
import scipy.signal as ss

from bifmorph_nodes.core.analysis.fed_back_noise import (
    fed_back_noise_growth_error,
    white_noise_level,
)
from bifmorph_nodes.core.analysis.onset import estimate_modes
from bifmorph_nodes.core.interrogation.config import GROWTH_RATE_ERROR_FLOOR
from bifmorph_nodes.core.validation import ParameterError

H = 0.0005
#: The panel's numbers near its b = 0 onset: a = -465.6 on w, noise 6.4e-5 (0.1 %
#: of the cycle amplitude), a kick of 3 for 20 samples, a 9-time-unit window.
GAINS = (-465.6, 0.85)
NOISE = 6.4e-5
KICK_FORCE, KICK_SAMPLES = 3.0, 20
SETTLE_SAMPLES, WINDOW = 100, 9.0
#: Open loop: stiffness 1457 (closed-loop frequency ~31 rad per time unit, as the
#: panel's flutter pair), damping 1.0: velocity feedback 0.85 leaves -0.017 (the hold adds ~0.06).
STIFFNESS, DAMPING = 1457.0, 1.0
DRAWS = 50


def zoh_loop():
    plant = np.array([[0.0, 1.0], [-STIFFNESS, -DAMPING]])
    augmented = np.zeros((3, 3))
    augmented[:2, :2] = plant
    augmented[1, 2] = 1.0
    step = sl.expm(augmented * H)
    return step[:2, :2], step[:2, 2]


def exact_growth_rate() -> float:
    transition, force = zoh_loop()
    closed = transition + np.outer(force, GAINS)
    return float(np.log(np.abs(np.linalg.eigvals(closed))).max() / H)


def kicked_record(seed: int):
    transition, force = zoh_loop()
    rng = np.random.default_rng(seed)
    samples = SETTLE_SAMPLES + int(round(WINDOW / H)) + 1
    noise = NOISE * rng.standard_normal((samples, 2))
    # the force the loop applies beyond its own feedback of the true state: the kick
    # and the fed-back noise; the state follows the closed-loop map, one sample late
    extra = noise @ np.asarray(GAINS)
    extra[:KICK_SAMPLES] += KICK_FORCE
    closed = transition + np.outer(force, GAINS)
    numerators, denominator = ss.ss2tf(closed, force[:, None], np.eye(2), np.zeros((2, 1)))
    state = np.column_stack([ss.lfilter(num, denominator, extra) for num in numerators])
    measured = state + noise
    t = np.arange(samples) * H
    return t[SETTLE_SAMPLES:], measured[SETTLE_SAMPLES:]


@pytest.fixture(scope="module")
def fits():
    """(growth rate, pencil error, fed-back-noise error) of each draw."""
    out = []
    impulse = KICK_FORCE * KICK_SAMPLES * H
    for seed in range(DRAWS):
        t, y = kicked_record(seed)
        (mode,) = estimate_modes(t, y, count=1)
        fed_back = fed_back_noise_growth_error(GAINS, white_noise_level(y), H, t[-1] - t[0],
                                               impulse)
        out.append((mode.growth_rate, mode.growth_rate_error, fed_back))
    return np.array(out)


def test_the_loop_sits_just_short_of_its_onset():
    assert -0.05 < exact_growth_rate() < 0.0


def test_the_stated_error_covers_the_exact_growth_rate(fits):
    truth = exact_growth_rate()
    rate, pencil, fed_back = fits.T
    error = np.hypot(np.hypot(pencil, GROWTH_RATE_ERROR_FLOOR), fed_back)
    covered = np.abs(rate - truth) <= 1.96 * error
    assert covered.mean() >= 0.90, covered.mean()
    # honest, not merely wide: the stated error is of the size of the actual scatter
    rms = math.sqrt(np.mean((rate - truth) ** 2))
    assert np.mean(error) <= 3.0 * rms, (np.mean(error), rms)


def test_the_bootstrap_alone_does_not_see_the_fed_back_noise(fits):
    # what the pencil's residual bootstrap claims falls well short of the scatter
    truth = exact_growth_rate()
    rate, pencil, _ = fits.T
    rms = math.sqrt(np.mean((rate - truth) ** 2))
    assert np.mean(np.hypot(pencil, GROWTH_RATE_ERROR_FLOOR)) < 0.7 * rms


def test_white_noise_level_reads_the_sensor_noise_not_the_mode():
    t, y = kicked_record(0)
    assert white_noise_level(y) == pytest.approx([NOISE, NOISE], rel=0.05)
    quiet = np.column_stack([np.sin(31.0 * t), 31.0 * np.cos(31.0 * t)])
    assert (white_noise_level(quiet) < 1e-3 * np.array([1.0, 31.0])).all()


def test_the_error_scales_with_the_fed_back_force_and_the_kick():
    base = fed_back_noise_growth_error((-400.0, 0.0), (1e-4, 1e-4), H, 9.0, 0.03)
    assert fed_back_noise_growth_error((-800.0, 0.0), (1e-4, 1e-4), H, 9.0, 0.03) == \
        pytest.approx(2 * base)
    assert fed_back_noise_growth_error((-400.0, 0.0), (1e-4, 1e-4), H, 9.0, 0.06) == \
        pytest.approx(base / 2)
    assert fed_back_noise_growth_error((-400.0, 0.0), (1e-4, 1e-4), H, 36.0, 0.03) == \
        pytest.approx(base / 2)
    assert fed_back_noise_growth_error((0.0, 0.0), (1e-4, 1e-4), H, 9.0, 0.03) == 0.0


@pytest.mark.parametrize("kwargs", [{"noise_std": (-1e-4, 0.0)}, {"period": 0.0},
                                    {"duration": -1.0}, {"kick_impulse": 0.0}])
def test_bad_inputs_are_named(kwargs):
    args = {"gains": (-400.0, 0.0), "noise_std": (1e-4, 1e-4), "period": H, "duration": 9.0,
            "kick_impulse": 0.03, **kwargs}
    with pytest.raises(ParameterError, match=next(iter(kwargs))):
        fed_back_noise_growth_error(**args)
