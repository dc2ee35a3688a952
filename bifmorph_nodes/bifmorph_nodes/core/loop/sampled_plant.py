"""A plant sampled every control period with the force held in between.

What a rig looks like from the controller's side, and what the plant node
runs: read the sensor at ``t_k`` (plus optional white noise), hold the
commanded force over ``[t_k, t_{k+1}]``, advance with the fixed-step
integrator. The closed-loop simulation and the ROS plant node both build on
this class, so they simulate exactly the same thing.
"""
from __future__ import annotations

import numpy as np

from ..models.plant import SecondOrderPlant
from ..validation import ParameterError, require_int, require_positive
from .integrator import HeldForceIntegrator
from .sensor_noise import SensorNoise


class SampledPlant:
    """A :class:`SecondOrderPlant` advanced one control period at a time.

    Parameters
    ----------
    plant : SecondOrderPlant
        The structure, e.g. :class:`.panel.PanelModel`.
    period : float
        Control period ``h`` (> 0).
    substeps : int
        Integrator steps per period (>= 1).
    sensor_noise : float or (float, float)
        Standard deviation of white noise on ``(y1, y2)`` (>= 0).
    seed : int, optional
        Seed of the noise generator.
    """

    def __init__(self, plant: SecondOrderPlant, period: float, *, substeps: int = 1,
                 sensor_noise=0.0, seed: int | None = None):
        if not isinstance(plant, SecondOrderPlant):
            raise ParameterError(f"plant must be a SecondOrderPlant, got {type(plant).__name__}")
        self.plant = plant
        self.period = require_positive("control_period", period)
        self.substeps = require_int("substeps", substeps, minimum=1)
        self._noise = SensorNoise(sensor_noise, seed)
        self._integrator = HeldForceIntegrator(plant, self.period / self.substeps)
        self.reset()

    def reset(self, state: np.ndarray | None = None) -> None:
        """Back to sample 0 at the given first-order state (default: at rest)."""
        state = self.plant.zero_state() if state is None else state
        self._integrator.reset(state)  # validates shape and finiteness
        self.step = 0
        self.max_abs_displacement = self._integrator.peak_displacement()

    @property
    def state(self) -> np.ndarray:
        """Current first-order state ``[w, w']`` (a copy)."""
        return self._integrator.y

    @state.setter
    def state(self, state: np.ndarray) -> None:
        self._integrator.reset(state, t0=self.time)

    @property
    def time(self) -> float:
        """Time of the current sample, ``t_k = k h``."""
        return self.step * self.period

    @property
    def displacement(self) -> np.ndarray:
        """Current displacement vector ``w`` (a copy)."""
        return self.state[: self.plant.dof]

    @property
    def sensor_noise(self) -> tuple[float, float]:
        """Standard deviations of the noise on ``(y1, y2)``."""
        return self._noise.std

    def read(self) -> tuple[float, float]:
        """Sensor outputs at the current sample, with noise."""
        y1, y2 = self._integrator.outputs()
        noise1, noise2 = self._noise.sample()
        return y1 + noise1, y2 + noise2

    def advance(self, force: float) -> None:
        """Hold ``force`` over one period and move to the next sample.

        Raises
        ------
        FloatingPointError
            If the state stopped being finite (the structure diverged).
        """
        integrator = self._integrator
        integrator.set_force(force)  # rejects a non-finite force
        failure = integrator.advance(self.substeps)
        self.step += 1
        if failure is not None:  # a state that stopped being finite fails the step
            raise FloatingPointError(
                f"the simulated state diverged at t = {self.time:g}: {failure}")
        peak = integrator.peak_displacement()
        if peak > self.max_abs_displacement:
            self.max_abs_displacement = peak
