"""The sampled closed loop the plant and controller nodes run over ROS, without ROS.

One control period, exactly as the nodes do it ("latency 0", DESIGN.md):
the sensor is read at sample ``k`` (plus optional white noise), the
controller answers with the force of :class:`.controller.FeedbackController`
(feedback law, kick, cut, saturation), and the plant advances over
``[t_k, t_{k+1}]`` with that force held (:class:`.sampled_plant.SampledPlant`,
the plant node's own stepper). Used by the scheduler tests, by the
time-to-boundary bench, and to cross-check the ROS nodes sample by sample.

Stations (issue 15), as the plant node: the controller is told at which
station each sample was read; an answer naming another station (gains
closed at a station the loop is not at: zero force, ``MOVING``) moves the
sensor and the actuator there before its force is applied
(:meth:`SampledLoopSimulation.move_to_station`); the panel's state and the
step count stay, and the stepper is rebuilt as the plant node rebuilds its
plant (the sensor noise restarts from its seed).
"""
from __future__ import annotations

import math

import numpy as np

from ..analysis.stability import HOLDS, SampledLoop, loop_matrices, require_plant
from ..models.plant import SecondOrderPlant
from ..models.stations import station_of, station_plant
from ..validation import ParameterError, require_choice, require_int
from .controller import PAPER_STATION, SAMPLE_STATION, FeedbackController, same_station
from .feedback import FeedbackLaw
from .sensor_noise import SensorNoise


class SampledLoopSimulation:
    """Plant + controller in lockstep: read, answer, hold, advance.

    Parameters
    ----------
    plant : SecondOrderPlant
        The structure (e.g. :class:`.panel.PanelModel`).
    law : FeedbackLaw
        Initial gains; change them with :meth:`set_gains`.
    period : float
        Control period ``h`` (> 0).
    substeps : int
        Integrator steps per period (>= 1), ``hold='integrator'`` only.
    sensor_noise : float or (float, float)
        Standard deviation of white noise added to ``(y1, y2)`` (>= 0).
    seed : int, optional
        Seed of the noise generator (a seed makes a run reproducible).
    hold : {'integrator', 'zoh'}
        ``'integrator'`` (default): the plant node's fixed-step trapezoidal
        integrator, structural stretching ``N(w)`` included. ``'zoh'``: the
        exact zero-order-hold map of the *linear* part
        (:func:`.stability.loop_matrices`), ~5x cheaper, exact for a linear
        plant or amplitudes where ``N(w)`` is negligible.
    enabled : bool
        Whether the feedback starts closed.

    Attributes
    ----------
    controller : FeedbackController
        The controller node's per-sample logic (kick, cut, saturation).
    plant_stepper
        The sampled plant: ``read()``, ``advance(force)``, ``state``, ``step``.
    """

    def __init__(self, plant: SecondOrderPlant, law: FeedbackLaw, period: float,
                 substeps: int = 1, sensor_noise: float | tuple[float, float] = 0.0,
                 seed: int | None = None, *, hold: str = "integrator", enabled: bool = True):
        require_plant(plant)
        if not isinstance(law, FeedbackLaw):
            raise ParameterError(f"law must be a FeedbackLaw, got {type(law).__name__}")
        require_choice("hold", hold, HOLDS)
        self.hold = hold
        self._stepper_options = (period, substeps, sensor_noise, seed)
        self.plant_stepper = self._stepper(plant)
        self.plant = plant
        self.period = self.plant_stepper.period
        self.controller = FeedbackController(law, enabled=enabled)
        self._gains_sequence = 0

    def _stepper(self, plant: SecondOrderPlant):
        period, substeps, sensor_noise, seed = self._stepper_options
        if self.hold == "zoh":
            return _ZeroOrderHoldPlant(plant, period, sensor_noise, seed)
        from .sampled_plant import SampledPlant
        return SampledPlant(plant, period, substeps=substeps, sensor_noise=sensor_noise,
                            seed=seed)

    @property
    def station(self) -> float:
        """Position of the active collocated station (a plant without one: the paper's)."""
        station = station_of(self.plant)
        return PAPER_STATION if station is None else station

    def move_to_station(self, position: float) -> None:
        """Sensor and actuator to the station at ``position``; the state and the step stay.

        Raises
        ------
        ParameterError
            If the plant is not a panel with a collocated pair, or ``position`` is
            not in (0, 1).
        """
        if station_of(self.plant) is None:
            raise ParameterError(f"moving to station x={position:g} needs a panel with a "
                                 f"collocated sensor/actuator, got {type(self.plant).__name__}")
        state, step = self.state, self.step_count
        self.plant = station_plant(self.plant.params, position)
        self.plant_stepper = self._stepper(self.plant)
        self.plant_stepper.reset(state)
        self.plant_stepper.step = step

    @property
    def step_count(self) -> int:
        """Index ``k`` of the next sample."""
        return self.plant_stepper.step

    @property
    def time(self) -> float:
        """Time of the next sample, ``k h``."""
        return self.plant_stepper.time

    @property
    def state(self) -> np.ndarray:
        """First-order plant state ``[w, w']`` at the next sample."""
        return np.asarray(self.plant_stepper.state, dtype=float)

    def reset(self, state: np.ndarray | None = None) -> None:
        """Back to sample 0 at ``state`` (default rest); the gains are kept."""
        self.plant_stepper.reset(state)

    def set_gains(self, law: FeedbackLaw, *, enabled: bool = True, kick_force: float = 0.0,
                  kick_samples: int = 0, station: float = SAMPLE_STATION) -> None:
        """New gains from the next answered sample on, with an optional kick, closed at
        ``station`` (:data:`.controller.SAMPLE_STATION`: wherever the loop is)."""
        self._gains_sequence += 1
        self.controller.set_gains(law, enabled=enabled, sequence=self._gains_sequence,
                                  kick_force=kick_force, kick_samples=kick_samples,
                                  station=station)

    def read(self) -> tuple[float, float]:
        """The sensor outputs ``(y1, y2)`` at the current sample, noise included."""
        return self.plant_stepper.read()

    def advance(self, y1: float, y2: float) -> float:
        """Answer the sample ``(y1, y2)`` just read, hold the force one period; returns it.

        A caller that must see each sample before the plant moves on (a
        scheduler) calls :meth:`read`, looks, then ``advance``; :meth:`run`
        does both.
        """
        command = self.controller.answer(self.plant_stepper.step, y1, y2, station=self.station)
        if not same_station(command.station, self.station):
            self.move_to_station(command.station)
        self.plant_stepper.advance(command.force)
        return command.force

    def run(self, samples: int) -> np.ndarray:
        """Advance ``samples`` periods; returns the (samples, 3) record ``[y1, y2, f]``."""
        samples = require_int("samples", samples, minimum=0)
        record = np.empty((samples, 3))
        for i in range(samples):
            y1, y2 = self.read()
            record[i] = y1, y2, self.advance(y1, y2)
        return record


class _ZeroOrderHoldPlant:
    """The linear part of a plant sampled with an exact zero-order hold.

    Same interface as :class:`.sampled_plant.SampledPlant`. The open-loop
    one-period map is diagonalized once: a period costs one complex multiply
    per mode (5x cheaper than the dense 2 dof x 2 dof product); the
    eigenbasis's condition number (~3e4 at m = 80) costs ~1e-12 relative
    accuracy in the outputs.
    """

    def __init__(self, plant: SecondOrderPlant, period: float, sensor_noise, seed):
        mats = loop_matrices(plant, SampledLoop(period))
        self.plant, self.period = plant, mats.loop.period
        self._noise = SensorNoise(sensor_noise, seed)
        self._modes, self._basis = np.linalg.eig(mats.base)
        self._input = np.linalg.solve(self._basis, mats.input.astype(complex))
        self._output = mats.output @ self._basis
        self.reset()

    def reset(self, state: np.ndarray | None = None) -> None:
        state = self.plant.zero_state() if state is None else np.array(state, dtype=float)
        if state.shape != (2 * self.plant.dof,) or not np.all(np.isfinite(state)):
            raise ParameterError(
                f"state must be {2 * self.plant.dof} finite numbers, got shape {state.shape}")
        self._q = np.linalg.solve(self._basis, state.astype(complex))
        self.step = 0

    @property
    def time(self) -> float:
        return self.step * self.period

    @property
    def state(self) -> np.ndarray:
        return (self._basis @ self._q).real

    def read(self) -> tuple[float, float]:
        y1, y2 = (self._output @ self._q).real.tolist()
        noise1, noise2 = self._noise.sample()
        return y1 + noise1, y2 + noise2

    def advance(self, force: float) -> None:
        self._q = self._modes * self._q + self._input * force
        self.step += 1
        if not math.isfinite(self._q[0].real):
            raise FloatingPointError(f"the simulated state diverged at t = {self.time:g}")
