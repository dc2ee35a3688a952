"""Fixed-step implicit integration of a :class:`.plant.SecondOrderPlant`.

The trapezoidal rule (A-stable, order 2) on ``w'' = L w + G w' + N(w) + B f``
in second-order form: with ``w1 = w0 + h/2 (v0 + v1)`` eliminated, each step
solves for the new velocity ``v1`` alone::

    M v1 = v0 + h/2 [ (2 L w0 + h/2 L v0) + G v0 + N(w0) + B f0 + N(w1) + B f1 ]
    M    = I - h/2 G - (h/2)^2 L

``M`` is banded like ``L`` and ``G`` (bandwidth 2 for the panel), so a step
costs one banded forward and back substitution per Newton iteration on a
matrix factorized once (LAPACK ``dgbtrf``). Why the trapezoid: it maps the imaginary axis
onto the unit circle, so the continuous closed loop keeps its Hopf point
exactly, and a trapezoidal step per sample reproduces the exact zero-order
hold sampled-loop boundary to 0.004 % at h = 0.0005 (-466.07 vs -466.09,
DESIGN.md), so the sampled-loop analysis predicts what the plant node runs.

Newton (simplified, as scipy's BDF): the iteration matrix is ``M`` minus
``(h/2)^2`` times the banded part of ``N'`` at a reference state, refreshed
(and refactorized) only when a step fails to converge. The first iteration
starts from ``N`` extrapolated linearly from the last two steps. The rank-one
part ``u v^T`` of the stretching Jacobian is left out of the iteration
matrix: its contraction factor is ``(h/2)^2 S pi^4 A^2``, ~3e-5 A^2 at
h = 0.0005. Measured with a Woodbury correction for it (one more banded solve
per iteration): no gain anywhere (iterations per step 3.92 -> 3.92 at
h = 0.0005, A = 5; 5.8 -> 5.7 at h = 0.01, A = 1), because what limits the
contraction is the change of the banded part ``S (int w'^2) T`` within a step,
not the rank-one term. Steps take 2 iterations on the a = -480 limit cycle at
h = 0.0005: the first removes the error of the extrapolated ``N``, the second
confirms (residual ~1e-10 |v|).

The closed-loop feedback term ``B (df/dy) C`` is rank one with constant ``B``
and ``C``: by Sherman-Morrison it reduces to a scalar Newton iteration on
``f1`` using ``z = M^-1 B`` computed at factorization time (exact in one
update for a linear law), with the saturated derivative 0 where the force is
clipped.

The steps run in one compiled kernel (numba, cached on disk after the first
compilation): a Python step calling BLAS/LAPACK level-1 and band routines
cost 18 us at m = 80, 11 us of it call overhead on 80 numbers; the kernel
takes 3.8 us (2.4, 9, 18 us at m = 40, 160, 320: linear in m), plus ~1 us
per ``advance`` call. ``bench/integrator.py`` measures it against scipy's
BDF and Radau. The kernel allocates nothing; a failed step leaves the state
at the step's start, so the Python side can refresh the iteration matrix and
retry it. Every call also leaves the sensor outputs and ``max |w_i|`` of the
state it ends on in a readout array, so that a plant node's sample is one
compiled call and no numpy call (numpy's dispatch on a cold core costs more
than the step).

Two thin classes share the machinery: :class:`HeldForceIntegrator` (the force
held over the step, what the ROS plant node runs: ``set_force`` then
``advance``) and :class:`ClosedLoopIntegrator` (``f = law(C w)`` evaluated
implicitly at both ends of every step, the paper's continuous loop). Both
follow scipy's ``OdeSolver`` contract (``t``, ``y``, ``status``, ``message``,
``step()``, ``nfev``, ``njev``, ``nlu``). :func:`discrete_linear_map` gives
the held-force step as dense matrices for the stability analysis.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from scipy.linalg import lapack

from ...models.plant import SecondOrderPlant
from ...validation import ParameterError, require_int, require_positive, require_real
from ..feedback import FeedbackLaw
from . import kernel

#: Newton iterations allowed per step before it counts as failed (then the
#: Jacobian is refreshed once and the step retried). Measured on the panel: 2
#: per step at h = 0.0005 (4-6 at first-mode amplitudes 5-10), ~6 at h = 0.01
#: and amplitude 1-2; amplitude 3 at h = 0.01 needs a smaller step.
NEWTON_MAXITER = 10
#: Newton stops when the residual of the step equation, in velocity units, is
#: below ``NEWTON_TOL * |v1|`` (2-norms); like scipy's BDF, a few % of the
#: trapezoid's own local error (~(omega h)^3 / 12 |v| = 3e-7 |v| for the flutter
#: mode at h = 0.0005). Measured on the a = -480 limit cycle: amplitude and
#: frequency agree to 1e-7 between 1e-8 and 1e-12; 1e-6 doubles the amplitude
#: error at h = 0.0005 (1.9e-5 -> 4.2e-5).
NEWTON_TOL = 1e-8
#: Absolute velocity scale added to ``|v1|`` in the test, so that a state at
#: rest converges instead of chasing round-off.
NEWTON_ATOL = 1e-14

def discrete_linear_map(plant: SecondOrderPlant, step: float,
                        substeps: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The integrator's linear map over ``substeps`` steps with the force held.

    For the linear part ``X' = A X + b f`` (``N`` has no linear part at the
    origin) a trapezoidal step is ``(I - h/2 A) X1 = (I + h/2 A) X0 + h b f``;
    this returns ``X_k = Phi X_0 + Gamma f`` after ``k = substeps`` steps, the
    sampled loop the plant node runs with control period ``step * substeps``.
    It is built, like the step itself, through the velocity system ``M`` (whose
    condition number is ~``(h/2)^2 |L|``, against ``h/2 |A|`` for ``I - h/2 A``).

    Parameters
    ----------
    plant : SecondOrderPlant
        The structure.
    step : float
        Integrator step size (> 0).
    substeps : int
        Steps per control period (>= 1).

    Returns
    -------
    Phi : ndarray, shape (2 dof, 2 dof)
    Gamma : ndarray, shape (2 dof,)

    Raises
    ------
    ParameterError
        For a bad plant, step or substeps.
    """
    _require_plant(plant)
    h = require_positive("step", step)
    substeps = require_int("substeps", substeps, minimum=1)
    n, half = plant.dof, 0.5 * h
    stiffness = sp.csr_matrix(plant.stiffness_operator).toarray()
    damping = sp.csr_matrix(plant.damping_operator).toarray()
    eye = np.eye(n)
    # v1 = M^-1 [h L w0 + (I + h/2 G + (h/2)^2 L) v0 + h B f],  w1 = w0 + h/2 (v0 + v1)
    velocity = np.linalg.solve(eye - half * damping - half * half * stiffness,
                               np.hstack([h * stiffness,
                                          eye + half * damping + half * half * stiffness,
                                          h * np.asarray(plant.input_vector, float)[:, None]]))
    step_map = np.vstack([half * velocity, velocity])
    step_map[:n, :2 * n] += np.hstack([eye, half * eye])
    phi_step, gamma_step = step_map[:, :2 * n], step_map[:, 2 * n]
    phi, gamma = phi_step, gamma_step
    for _ in range(substeps - 1):
        phi, gamma = phi_step @ phi, phi_step @ gamma + gamma_step
    return phi, gamma


class _TrapezoidalIntegrator:
    """Shared machinery; use :class:`HeldForceIntegrator` or :class:`ClosedLoopIntegrator`.

    Attributes (scipy ``OdeSolver`` contract)
    ----------
    t, t_old : float
        Current and previous time.
    y : ndarray
        Current first-order state ``[w, w']`` (a fresh copy on each access).
    n : int
        Size of the state, ``2 dof``.
    step_size : float
        The fixed step ``h``.
    t_bound : float
        The solver finishes when ``t`` reaches it (``inf``: never).
    direction : int
        Always +1.
    status : {'running', 'finished', 'failed'}
    message : str or None
        Why the solver finished or failed.
    nfev : int
        Right-hand-side evaluations at a new state: one per Newton iteration
        (the explicit end of a step reuses the last one), plus one per
        (re)start for a nonlinear structure.
    njev : int
        Jacobian evaluations (the banded iteration matrix; 1 at start).
    nlu : int
        Banded LU factorizations (1 at start; one more per refresh).
    nsteps : int
        Accepted steps.
    newton_iterations : int
        Newton iterations (banded solves), over all steps and retries.
    """

    def __init__(self, plant: SecondOrderPlant, step: float, state0, *,
                 law: FeedbackLaw | None, t0: float, t_bound: float, newton_tol: float):
        _require_plant(plant)
        self.plant = plant
        state0 = plant.zero_state() if state0 is None else state0
        self.step_size = h = require_positive("step", step)
        self.t0 = require_real("t0", t0)
        t_bound = require_real("t_bound", t_bound, finite=False)
        if not t_bound > self.t0:
            raise ParameterError(f"t_bound must be > t0 = {self.t0:g}, got {t_bound}")
        self.t_bound = t_bound
        self.direction = 1
        self.n = 2 * plant.dof
        newton_tol = require_positive("newton_tol", newton_tol)
        n = plant.dof
        self._law = law
        self._half = 0.5 * h

        self._stiffness = sp.csr_matrix(plant.stiffness_operator, dtype=float)
        self._damping = sp.csr_matrix(plant.damping_operator, dtype=float)
        self._nonlinear = _StretchingTerm.of(plant)
        pattern = abs(self._stiffness) + abs(self._damping) + sp.eye(n)
        if self._nonlinear is not None:
            pattern = pattern + abs(self._nonlinear.tension)
        kl, ku = kernel.bandwidths(pattern)
        self._input = np.array(plant.input_vector, dtype=float)
        outputs = np.asarray(plant.output_matrix_state(), dtype=float)
        self._output = np.ascontiguousarray(outputs[:, :n])  # y = C_w w + C_v w'
        self._output_velocity = np.ascontiguousarray(outputs[:, n:])  # the SDOF reads x'
        reads_velocity = bool(np.any(self._output_velocity))
        input_half = self._half * self._input

        # the kernel's arguments: layout, coefficients, vectors (in place)
        self._layout = np.zeros(kernel.LAYOUT_SIZE, dtype=np.int64)
        self._layout[[kernel.N, kernel.KL, kernel.KU, kernel.MAXITER, kernel.READS_VELOCITY]] = \
            (n, kl, ku, NEWTON_MAXITER, reads_velocity)
        self._coefficients = np.zeros(kernel.COEFFICIENTS_SIZE)
        self._coefficients[[kernel.HALF, kernel.TOL2, kernel.ATOL2]] = \
            (self._half, newton_tol ** 2, NEWTON_ATOL ** 2)
        if law is not None:
            self._layout[[kernel.HAS_LAW, kernel.LINEAR_LAW, kernel.CUBIC_OUTPUT]] = \
                (1, law.is_linear, law.cubic_output)
            self._coefficients[[kernel.A, kernel.B, kernel.BETA, kernel.GAMMA,
                                kernel.FORCE_LIMIT]] = \
                (law.a, law.b, law.beta, law.gamma, law.force_limit)
            self._coefficients[kernel.FORCE_TOL_FACTOR] = \
                1.0 / max(float(input_half @ input_half), np.finfo(float).tiny)
        if self._nonlinear is not None:
            self._nonlinear.describe(self._layout, self._coefficients)
        self._quadratic_band, self._tension_band = \
            (self._nonlinear.quadratic_band, self._nonlinear.tension_band) \
            if self._nonlinear is not None else (kernel.NO_BAND, kernel.NO_BAND)
        self._vectors = np.zeros((kernel.VECTORS, n))  # rows: kernel.FORCE_INPUT ...
        self._vectors[kernel.FORCE_INPUT] = input_half if law is not None else h * self._input
        self._w, self._v = np.zeros(n), np.zeros(n)
        self._phi = np.zeros((2, n))  # N remainder: now, previous step
        self._work = np.zeros((kernel.WORK_ROWS, n))
        self._forces = np.zeros(2)  # the law's force: now, previous step
        self._counts = np.zeros(2, dtype=np.int64)  # Newton iterations, accepted steps
        self._readout = np.zeros(kernel.READOUT_SIZE)  # y1, y2, max |w_i| at the current state
        self._restart_evaluations = 0
        self.njev = self.nlu = 0
        self._load(state0, self.t0)
        self._refresh_jacobian()

    # -- OdeSolver contract --------------------------------------------------------

    @property
    def t(self) -> float:
        return self.t0 + self._steps_since_reset * self.step_size

    @property
    def t_old(self) -> float | None:
        return None if self._steps_since_reset == 0 else self.t - self.step_size

    @property
    def y(self) -> np.ndarray:
        return np.concatenate([self._w, self._v])

    @property
    def newton_iterations(self) -> int:
        return int(self._counts[0])

    @property
    def nsteps(self) -> int:
        return int(self._counts[1])

    @property
    def nfev(self) -> int:
        return self.newton_iterations + self._restart_evaluations

    def step(self) -> str | None:
        """Take one step; returns None on success or the failure message."""
        return self.advance(1)

    def advance(self, steps: int) -> str | None:
        """Take ``steps`` steps (fewer if the solver finishes or fails).

        Returns
        -------
        None on success, else the message of the failure.

        Raises
        ------
        RuntimeError
            When called on a failed or finished solver (like ``OdeSolver.step``).
        """
        steps = require_int("steps", steps, minimum=0)
        if self.status != "running":
            raise RuntimeError("Attempt to step on a failed or finished solver.")
        bounded = not math.isinf(self.t_bound)
        if bounded:
            steps = min(steps, math.ceil((self.t_bound - self.t) / self.step_size - 1e-9))
        while steps > 0:
            code, done, detail = self._kernel(steps)
            steps -= done
            if code != kernel.CONVERGED:  # stale iteration matrix? refresh once at w0 and retry
                self._refresh_jacobian()
                code, done, detail = self._kernel(1)
                steps -= done
                if code != kernel.CONVERGED:
                    self.status, self.message = "failed", self._failure(code, detail)
                    return self.message
        if bounded and self.t >= self.t_bound - 1e-9 * self.step_size:
            self.status, self.message = "finished", "The solver successfully reached t_bound."
        return None

    # -- state ---------------------------------------------------------------------

    def reset(self, state, *, t0: float = 0.0) -> None:
        """Restart from ``state`` at time ``t0`` (status 'running'; counters and LU kept).

        Raises
        ------
        ParameterError
            If ``state`` is not a finite vector of size ``2 dof``.
        """
        self._load(state, t0)
        self._restart()

    def _load(self, state, t0) -> None:
        state = _require_state(self.plant, state)
        self.t0 = require_real("t0", t0)
        self._steps_since_reset = 0
        n = self.plant.dof
        self._w[:] = state[:n]
        self._v[:] = state[n:]
        kernel.read_out(self._layout, self._output, self._output_velocity, self._w, self._v,
                  self._readout)
        self.status, self.message = "running", None

    def peak_displacement(self) -> float:
        """``max |w_i|`` at the current state (the kernel keeps it with the outputs).

        A non-finite state is not seen here: a step that makes one fails instead.
        """
        return float(self._readout[kernel.PEAK])

    def outputs(self) -> tuple[float, float]:
        """The sensor outputs ``(y1, y2) = C_w w + C_v w'`` at the current state."""
        readout = self._readout
        return float(readout[kernel.Y1]), float(readout[kernel.Y2])

    @property
    def force(self) -> float:
        """The force acting now (held, or the feedback law at the current state)."""
        return float(self._forces[0])

    # -- machinery -----------------------------------------------------------------

    def _kernel(self, steps: int) -> tuple[int, int, float]:
        """Up to ``steps`` steps in the compiled kernel: ``(outcome, steps taken, detail)``."""
        code, done, detail = kernel.trapezoid_steps(
            steps, self._layout, self._coefficients, self._lu_rows, self._piv,
            self._stiffness_band, self._velocity_band, self._quadratic_band, self._tension_band,
            self._output, self._output_velocity, self._vectors, self._w, self._v, self._phi,
            self._forces, self._work, self._counts, self._readout)
        self._steps_since_reset += done
        return code, done, detail

    def _failure(self, code: int, detail: float) -> str:
        t = self.t
        if code == kernel.FORCE_NOT_CONVERGED:
            return f"the feedback force did not converge at t = {t:g}"
        if code == kernel.NEWTON_DIVERGED:
            return f"Newton diverged at t = {t:g} (residual {detail:.3g})"
        if code == kernel.NEWTON_NOT_CONVERGED:
            return f"Newton did not converge in {NEWTON_MAXITER} iterations at t = {t:g}"
        return f"the state is not finite at t = {t + self.step_size:g} (diverged)"

    def _refresh_jacobian(self) -> None:
        """New iteration matrix at the current ``w``: banded storage, LU, ``M^-1 B``."""
        n, h, half = self.plant.dof, self.step_size, self._half
        kl, ku = int(self._layout[kernel.KL]), int(self._layout[kernel.KU])
        stiffness = self._stiffness
        if self._nonlinear is not None:
            stiffness = stiffness + self._nonlinear.set_reference(self._w, self._layout,
                                                                  self._coefficients)
        eye = sp.eye(n, format="csr")
        iteration = eye - half * self._damping - half * half * stiffness
        self._stiffness_band = kernel.band_storage(h * stiffness, kl, ku).T
        self._velocity_band = kernel.band_storage(
            eye + half * self._damping + half * half * stiffness, kl, ku).T
        self._lu, self._piv, info = lapack.dgbtrf(kernel.band_storage(iteration, kl, ku, extra=kl),
                                                  kl, ku)
        if info != 0:
            raise ParameterError(f"the iteration matrix is singular (dgbtrf info {info}) "
                                 f"at step {h:g}")
        self._lu_rows = self._lu.T
        self._vectors[kernel.INVERSE_DIAGONAL] = 1.0 / self._lu[kl + ku]
        self.njev += 1
        self.nlu += 1
        z, _ = lapack.dgbtrs(self._lu, kl, ku, self._input.copy(), self._piv)
        self._vectors[kernel.Z_VELOCITY] = half * z  # dv1/df1
        self._vectors[kernel.Z_POSITION] = half * half * z  # dw1/df1
        q = np.array(kernel.sensor_outputs(self._layout, self._output, self._output_velocity,
                                           self._vectors[kernel.Z_POSITION],
                                           self._vectors[kernel.Z_VELOCITY]))
        self._coefficients[[kernel.Q1, kernel.Q2]] = q  # dy/df1
        if self._law is not None:
            self._coefficients[kernel.LINEAR_SLOPE] = 1.0 - float(self._law.gain_row @ q)
        self._restart()

    def _restart(self) -> None:
        """Explicit-end terms at the current state (no history: extrapolate as constant)."""
        if self._law is not None:
            self._forces[:] = self._law.force(*self.outputs())[0]
        if self._nonlinear is not None:
            kernel.stretching_remainder(self._layout, self._coefficients, self._quadratic_band,
                                  self._tension_band, self._w, self._phi[0])
            self._phi[1] = self._phi[0]
            self._restart_evaluations += 1


class HeldForceIntegrator(_TrapezoidalIntegrator):
    """Trapezoidal integration with the actuator force held over each step.

    What the ROS plant node runs: once per control period ``h_c`` it calls
    :meth:`set_force` with the controller's answer, then
    ``advance(substeps)`` with ``step = h_c / substeps``. The linear part of
    that period is :func:`discrete_linear_map`.

    Parameters
    ----------
    plant : SecondOrderPlant
        The structure.
    step : float
        Step size (> 0).
    state0 : array_like, optional
        Initial state ``[w, w']`` (2 dof, finite); default rest.
    force : float
        Initial held force.
    t0, t_bound : float
        Start time and the time at which the solver finishes (default never).

    Raises
    ------
    ParameterError
        For a bad plant, step, state, force or times.
    """

    def __init__(self, plant: SecondOrderPlant, step: float, state0=None, *,
                 force: float = 0.0, t0: float = 0.0, t_bound: float = math.inf,
                 newton_tol: float = NEWTON_TOL):
        super().__init__(plant, step, state0, law=None, t0=t0, t_bound=t_bound,
                         newton_tol=newton_tol)
        self.set_force(force)

    def set_force(self, force: float) -> None:
        """Hold ``force`` from now on (until the next call)."""
        self._forces[0] = require_real("force", force)


class ClosedLoopIntegrator(_TrapezoidalIntegrator):
    """Trapezoidal integration of the continuous loop ``f = law(C w)``.

    The force is implicit at the new end of each step (the paper's loop, no
    sampling); its Hopf point is exactly that of ``A + B [a b] C``.

    Parameters
    ----------
    plant : SecondOrderPlant
        The structure.
    law : FeedbackLaw
        The feedback law, saturation included.
    step : float
        Step size (> 0).
    state0 : array_like, optional
        Initial state ``[w, w']`` (2 dof, finite); default rest.
    t0, t_bound : float
        Start time and the time at which the solver finishes (default never).

    Raises
    ------
    ParameterError
        For a bad plant, law, step, state or times.
    """

    def __init__(self, plant: SecondOrderPlant, law: FeedbackLaw, step: float, state0=None, *,
                 t0: float = 0.0, t_bound: float = math.inf, newton_tol: float = NEWTON_TOL):
        if not isinstance(law, FeedbackLaw):
            raise ParameterError(f"law must be a FeedbackLaw, got {law!r}")
        super().__init__(plant, step, state0, law=law, t0=t0, t_bound=t_bound,
                         newton_tol=newton_tol)

    @property
    def law(self) -> FeedbackLaw:
        return self._law


# -- the nonlinear term: N(w) = k (w^T Q w) T w, minus its banded Jacobian at a reference -----

class _StretchingTerm:
    """The von Karman stretching ``N(w) = k (w^T Q w) T w`` in band storage for the kernel."""

    def __init__(self, coefficient: float, quadratic, tension):
        self._k = float(coefficient)
        quadratic = sp.csr_matrix(quadratic, dtype=float)
        self.tension = sp.csr_matrix(tension, dtype=float)
        self._qkl, self._qku = kernel.bandwidths(quadratic)
        self._tkl, self._tku = kernel.bandwidths(self.tension)
        self.quadratic_band = kernel.band_storage(quadratic, self._qkl, self._qku).T
        self.tension_band = kernel.band_storage(self.tension, self._tkl, self._tku).T

    @classmethod
    def of(cls, plant: SecondOrderPlant) -> "_StretchingTerm | None":
        """The plant's nonlinear term (None for a linear plant)."""
        if plant.is_linear:
            return None
        form = plant.stretching_form()
        if form is None:
            raise ParameterError(
                f"plant {type(plant).__name__} is nonlinear without a stretching form: the "
                "integrator needs N(w) = k (w^T Q w) T w (SecondOrderPlant.stretching_form)")
        return cls(*form)

    def describe(self, layout: np.ndarray, coefficients: np.ndarray) -> None:
        """Write the term's bandwidths and ``k`` into the kernel's arguments."""
        layout[[kernel.STRETCHING, kernel.QKL, kernel.QKU, kernel.TKL, kernel.TKU]] = \
            (1, self._qkl, self._qku, self._tkl, self._tku)
        coefficients[kernel.STRETCHING_K] = self._k

    def set_reference(self, w: np.ndarray, layout: np.ndarray, coefficients: np.ndarray):
        """Banded Jacobian part ``k (w^T Q w) T`` at ``w``; later remainders subtract it."""
        reference = kernel.stretching_scalar(layout, coefficients, self.quadratic_band, w)
        coefficients[kernel.REFERENCE] = reference
        return reference * self.tension


# -- validation ----------------------------------------------------------------------

def _require_plant(plant) -> None:
    if not isinstance(plant, SecondOrderPlant):
        raise ParameterError(f"plant must be a SecondOrderPlant, got {type(plant).__name__}")


def _require_state(plant: SecondOrderPlant, state) -> np.ndarray:
    size = 2 * plant.dof
    try:
        array = np.array(state, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"state0 must be a vector of {size} numbers [w, w'], "
                             f"got {state!r}") from None
    if array.shape != (size,):
        raise ParameterError(f"state0 must have shape ({size},) = (2 dof,) [w, w'], "
                             f"got shape {array.shape}")
    state = array
    bad = np.flatnonzero(~np.isfinite(state))
    if bad.size:
        raise ParameterError(
            f"state0 must be finite, got {state[bad[0]]} at index {int(bad[0])}")
    return state
