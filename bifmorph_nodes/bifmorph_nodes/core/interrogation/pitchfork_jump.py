"""The subcritical pitchfork design and the confirmation of its jump.

Designs (:func:`subcritical_design`; ``f = a w + beta w^3 - gamma w^5``, Section
2.1's ``beta x^3 - gamma x^5``): ``beta = gamma = 0`` is the supercritical
(linear) design. A cubic of the sign of ``a_step`` destabilizes like the
linear feedback (at the divergence, swept to larger ``a``: ``beta > 0``), so the
pitchfork is subcritical (past :func:`..analysis.pitchfork_criticality.subcritical_pitchfork_law`'s
neutral gain) and the state jumps at the onset to the bifurcated static
equilibrium ``|w| ~ sqrt(beta / gamma)``, which ``gamma > 0`` bounds.

:class:`JumpConfirmation` watches ``|w|`` in two stages once the pitchfork
sweep's bracket is narrow (:mod:`.pitchfork`): *jump*, kicked past the bracket,
until ``|w|`` settles well away from 0 (:data:`SETTLE_BLOCKS` blocks above
``jump_amplitude`` and within :data:`JUMP_SETTLE_FRACTION`); then *hysteresis*,
back at the bracket's stable end, short of the onset: on the subcritical branch
the panel stays jumped, and its settled ``|w|`` there is the point's amplitude
(the post-bifurcation equilibrium at the onset).
"""
from __future__ import annotations

from dataclasses import dataclass

from ..validation import ParameterError
from .config import SweepConfig

#: The jumped state is settled when ``|w|`` over the last SETTLE_BLOCKS blocks (together
#: one rest window, so the ringing around the equilibrium is not taken for it) stays
#: above ``jump_amplitude`` and within this fraction of its largest value (the flutter
#: confirmation's rule for its cycle's peaks).
JUMP_SETTLE_FRACTION = 0.02
SETTLE_BLOCKS = 4
#: The two stages, in order.
STAGE_JUMP, STAGE_HYSTERESIS = "jump", "hysteresis"


def subcritical_design(config: SweepConfig, names: tuple[str, str] = ("beta", "gamma")) -> bool:
    """True for the subcritical pitchfork design of ``config``, False for the linear one.

    Parameters
    ----------
    config : SweepConfig
    names : (str, str)
        What the errors call ``beta`` and ``gamma`` (e.g. a node's parameter names).

    Raises
    ------
    ParameterError
        Naming ``beta`` or ``gamma`` when ``config`` is neither design (module notes).
    """
    beta, gamma = config.beta, config.gamma
    beta_name, gamma_name = names
    if beta == 0.0 and gamma == 0.0:
        return False
    if beta * config.direction <= 0.0:
        raise ParameterError(
            f"{beta_name} must be 0 (the linear, supercritical pitchfork design, with "
            f"{gamma_name} 0) or of the sign of a_step ({config.a_step:g}: a cubic that "
            f"destabilizes like the linear feedback, the subcritical design beta w^3 - "
            f"gamma w^5), got {beta_name} = {beta:g}")
    if not gamma > 0.0:
        raise ParameterError(
            f"{gamma_name} must be > 0 with the subcritical pitchfork design ({beta_name} = "
            f"{beta:g}): the quintic bounds the jump at |w| ~ sqrt(beta / gamma), got "
            f"{gamma_name} = {gamma:g}")
    return True


@dataclass(frozen=True)
class StageVerdict:
    """The end of a confirmation stage: ``settled`` is the settled ``|w|`` (None: nothing
    settled), ``largest`` the largest ``|w|`` of the stage, ``fell_back`` whether the last
    block lay below ``jump_amplitude``."""

    stage: str
    settled: float | None
    largest: float
    fell_back: bool


class JumpConfirmation:
    """Judge one confirmation stage from ``|w|`` samples (see the module notes).

    Parameters
    ----------
    config : SweepConfig
        ``settle`` (samples ignored after a stage begins), ``confirm_duration`` (the
        stage's time limit) and ``jump_amplitude``.
    window : float
        Time over which the jumped ``|w|`` must stay settled, split into
        :data:`SETTLE_BLOCKS` blocks.
    """

    def __init__(self, config: SweepConfig, window: float):
        self.config = config
        self.window = window
        self.stage = ""
        self._start = 0.0
        self._blocks: list[tuple[float, float]] = []  # closed blocks' (min, max) of |w|
        self._block: list[float] | None = None        # the open one: [start, min, max]

    def begin(self, stage: str, time: float) -> None:
        """Start ``stage`` (:data:`STAGE_JUMP` or :data:`STAGE_HYSTERESIS`) at ``time``."""
        self.stage, self._start = stage, time
        self._blocks, self._block = [], None

    def feed(self, time: float, w: float) -> StageVerdict | None:
        """One sample; the stage's verdict once it settled, fell back or timed out."""
        c = self.config
        elapsed = time - self._start
        if elapsed < c.settle:
            return None
        size = abs(w)
        block = self._block
        if block is None:
            self._block = [time, size, size]
            return None
        block[1], block[2] = min(block[1], size), max(block[2], size)
        if time - block[0] >= self.window / SETTLE_BLOCKS:
            self._blocks.append((block[1], block[2]))
            self._block = None
        elif elapsed < c.confirm_duration:
            return None
        return self._judge(elapsed >= c.confirm_duration)

    def _settled(self) -> float | None:
        """The settled ``|w|`` of the last blocks (the middle of their range), or None."""
        blocks = self._blocks[-SETTLE_BLOCKS:]
        if len(blocks) < SETTLE_BLOCKS:
            return None
        low, high = min(b[0] for b in blocks), max(b[1] for b in blocks)
        if low >= self.config.jump_amplitude and high - low <= JUMP_SETTLE_FRACTION * high:
            return 0.5 * (low + high)
        return None

    def _judge(self, timed_out: bool) -> StageVerdict | None:
        settled = self._settled()
        fell_back = bool(self._blocks) and self._blocks[-1][1] < self.config.jump_amplitude
        # the jump may take its time; on the hysteresis stage a fall is final
        if settled is None and not timed_out and not \
                (fell_back and self.stage == STAGE_HYSTERESIS):
            return None
        largest = max((b[1] for b in self._blocks), default=0.0)
        return StageVerdict(self.stage, settled, largest, fell_back)
