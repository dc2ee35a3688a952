"""White noise on the two sensor outputs, as a rig's sensor adds it.

The normals are drawn in blocks: the sequence is the one drawing two per
sample would give (numpy's ``Generator`` fills arrays in order), but a
sample costs a list lookup instead of a numpy call, which in the plant node
runs between two messages on a cold core.
"""
from __future__ import annotations

import numpy as np

from ..validation import ParameterError, require_positive

#: Samples drawn at a time.
BLOCK = 1024


class SensorNoise:
    """Independent Gaussian noise on ``(y1, y2)``.

    Parameters
    ----------
    std : float or (float, float)
        Standard deviations (>= 0, finite); zero on both draws nothing.
    seed : int, optional
        Seed of the generator (a seed makes the sequence reproducible).

    Raises
    ------
    ParameterError
        For a negative, non-finite or wrongly shaped ``std``.
    """

    def __init__(self, std=0.0, seed: int | None = None):
        try:
            values = np.broadcast_to(np.asarray(std, dtype=float), (2,))
        except (TypeError, ValueError):
            raise ParameterError(f"sensor_noise must be one or two numbers >= 0, "
                                 f"got {std!r}") from None
        self._std = tuple(require_positive(f"sensor_noise[{i}]", value, allow_zero=True)
                          for i, value in enumerate(values))
        self._active = any(self._std)
        self._rng = np.random.default_rng(seed)
        self._block: list[list[float]] = []
        self._next = 0

    @property
    def std(self) -> tuple[float, float]:
        """The standard deviations on ``(y1, y2)``."""
        return self._std

    def sample(self) -> tuple[float, float]:
        """The noise on the next sample's ``(y1, y2)``."""
        if not self._active:
            return 0.0, 0.0
        if self._next == len(self._block):
            self._block = self._rng.standard_normal((BLOCK, 2)).tolist()
            self._next = 0
        z1, z2 = self._block[self._next]
        self._next += 1
        return self._std[0] * z1, self._std[1] * z2
