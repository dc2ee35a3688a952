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

import numba
import numpy as np
import scipy.sparse as sp
from scipy.linalg import lapack

from .feedback import FeedbackLaw
from .plant import SecondOrderPlant
from .validation import ParameterError, require_int, require_positive, require_real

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
        kl, ku = _bandwidths(pattern)
        self._input = np.array(plant.input_vector, dtype=float)
        outputs = np.asarray(plant.output_matrix_state(), dtype=float)
        self._output = np.ascontiguousarray(outputs[:, :n])  # y = C_w w + C_v w'
        self._output_velocity = np.ascontiguousarray(outputs[:, n:])  # the SDOF reads x'
        reads_velocity = bool(np.any(self._output_velocity))
        input_half = self._half * self._input

        # the kernel's arguments: layout, coefficients, vectors (in place)
        self._layout = np.zeros(_LAYOUT_SIZE, dtype=np.int64)
        self._layout[[_N, _KL, _KU, _MAXITER, _READS_VELOCITY]] = \
            (n, kl, ku, NEWTON_MAXITER, reads_velocity)
        self._coefficients = np.zeros(_COEFFICIENTS_SIZE)
        self._coefficients[[_HALF, _TOL2, _ATOL2]] = (self._half, newton_tol ** 2,
                                                      NEWTON_ATOL ** 2)
        if law is not None:
            self._layout[[_HAS_LAW, _LINEAR_LAW, _CUBIC_OUTPUT]] = \
                (1, law.is_linear, law.cubic_output)
            self._coefficients[[_A, _B, _BETA, _GAMMA, _FORCE_LIMIT]] = \
                (law.a, law.b, law.beta, law.gamma, law.force_limit)
            self._coefficients[_FORCE_TOL_FACTOR] = \
                1.0 / max(float(input_half @ input_half), np.finfo(float).tiny)
        if self._nonlinear is not None:
            self._nonlinear.describe(self._layout, self._coefficients)
        self._quadratic_band, self._tension_band = \
            (self._nonlinear.quadratic_band, self._nonlinear.tension_band) \
            if self._nonlinear is not None else (_NO_BAND, _NO_BAND)
        self._vectors = np.zeros((_VECTORS, n))  # rows: see _FORCE_INPUT .. _INVERSE_DIAGONAL
        self._vectors[_FORCE_INPUT] = input_half if law is not None else h * self._input
        self._w, self._v = np.zeros(n), np.zeros(n)
        self._phi = np.zeros((2, n))  # N remainder: now, previous step
        self._work = np.zeros((_WORK_ROWS, n))
        self._forces = np.zeros(2)  # the law's force: now, previous step
        self._counts = np.zeros(2, dtype=np.int64)  # Newton iterations, accepted steps
        self._readout = np.zeros(_READOUT_SIZE)  # y1, y2, max |w_i| at the current state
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
            if code != _CONVERGED:  # stale iteration matrix? refresh once at w0 and retry
                self._refresh_jacobian()
                code, done, detail = self._kernel(1)
                steps -= done
                if code != _CONVERGED:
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
        _read_out(self._layout, self._output, self._output_velocity, self._w, self._v,
                  self._readout)
        self.status, self.message = "running", None

    def peak_displacement(self) -> float:
        """``max |w_i|`` at the current state (the kernel keeps it with the outputs).

        A non-finite state is not seen here: a step that makes one fails instead.
        """
        return float(self._readout[_PEAK])

    def outputs(self) -> tuple[float, float]:
        """The sensor outputs ``(y1, y2) = C_w w + C_v w'`` at the current state."""
        readout = self._readout
        return float(readout[_Y1]), float(readout[_Y2])

    @property
    def force(self) -> float:
        """The force acting now (held, or the feedback law at the current state)."""
        return float(self._forces[0])

    # -- machinery -----------------------------------------------------------------

    def _kernel(self, steps: int) -> tuple[int, int, float]:
        """Up to ``steps`` steps in the compiled kernel: ``(outcome, steps taken, detail)``."""
        code, done, detail = _trapezoid_steps(
            steps, self._layout, self._coefficients, self._lu_rows, self._piv,
            self._stiffness_band, self._velocity_band, self._quadratic_band, self._tension_band,
            self._output, self._output_velocity, self._vectors, self._w, self._v, self._phi,
            self._forces, self._work, self._counts, self._readout)
        self._steps_since_reset += done
        return code, done, detail

    def _failure(self, code: int, detail: float) -> str:
        t = self.t
        if code == _FORCE_NOT_CONVERGED:
            return f"the feedback force did not converge at t = {t:g}"
        if code == _NEWTON_DIVERGED:
            return f"Newton diverged at t = {t:g} (residual {detail:.3g})"
        if code == _NEWTON_NOT_CONVERGED:
            return f"Newton did not converge in {NEWTON_MAXITER} iterations at t = {t:g}"
        return f"the state is not finite at t = {t + self.step_size:g} (diverged)"

    def _refresh_jacobian(self) -> None:
        """New iteration matrix at the current ``w``: banded storage, LU, ``M^-1 B``."""
        n, h, half = self.plant.dof, self.step_size, self._half
        kl, ku = int(self._layout[_KL]), int(self._layout[_KU])
        stiffness = self._stiffness
        if self._nonlinear is not None:
            stiffness = stiffness + self._nonlinear.set_reference(self._w, self._layout,
                                                                  self._coefficients)
        eye = sp.eye(n, format="csr")
        iteration = eye - half * self._damping - half * half * stiffness
        self._stiffness_band = _band_storage(h * stiffness, kl, ku).T
        self._velocity_band = _band_storage(eye + half * self._damping + half * half * stiffness,
                                            kl, ku).T
        self._lu, self._piv, info = lapack.dgbtrf(_band_storage(iteration, kl, ku, extra=kl),
                                                  kl, ku)
        if info != 0:
            raise ParameterError(f"the iteration matrix is singular (dgbtrf info {info}) "
                                 f"at step {h:g}")
        self._lu_rows = self._lu.T
        self._vectors[_INVERSE_DIAGONAL] = 1.0 / self._lu[kl + ku]
        self.njev += 1
        self.nlu += 1
        z, _ = lapack.dgbtrs(self._lu, kl, ku, self._input.copy(), self._piv)
        self._vectors[_Z_VELOCITY] = half * z  # dv1/df1
        self._vectors[_Z_POSITION] = half * half * z  # dw1/df1
        q = np.array(_sensor_outputs(self._layout, self._output, self._output_velocity,
                                     self._vectors[_Z_POSITION], self._vectors[_Z_VELOCITY]))
        self._coefficients[[_Q1, _Q2]] = q  # dy/df1
        if self._law is not None:
            self._coefficients[_LINEAR_SLOPE] = 1.0 - float(self._law.gain_row @ q)
        self._restart()

    def _restart(self) -> None:
        """Explicit-end terms at the current state (no history: extrapolate as constant)."""
        if self._law is not None:
            self._forces[:] = self._law.force(*self.outputs())[0]
        if self._nonlinear is not None:
            _stretching_remainder(self._layout, self._coefficients, self._quadratic_band,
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
        self._qkl, self._qku = _bandwidths(quadratic)
        self._tkl, self._tku = _bandwidths(self.tension)
        self.quadratic_band = _band_storage(quadratic, self._qkl, self._qku).T
        self.tension_band = _band_storage(self.tension, self._tkl, self._tku).T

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
        layout[[_STRETCHING, _QKL, _QKU, _TKL, _TKU]] = \
            (1, self._qkl, self._qku, self._tkl, self._tku)
        coefficients[_STRETCHING_K] = self._k

    def set_reference(self, w: np.ndarray, layout: np.ndarray, coefficients: np.ndarray):
        """Banded Jacobian part ``k (w^T Q w) T`` at ``w``; later remainders subtract it."""
        reference = _stretching_scalar(layout, coefficients, self.quadratic_band, w)
        coefficients[_REFERENCE] = reference
        return reference * self.tension


# -- the step kernel (compiled): everything a step does between two LU refreshes --------

# The kernel takes band matrices in row storage, the transpose of LAPACK's
# (``rows[j, ku + i - j] = a_ij``): C-contiguous whatever the size, so that
# every plant (a panel, the 1-dof SDOF) calls the one compiled specialization
# (numba types a (k, 1) LAPACK band, both C- and F-contiguous, as C).

# indices into the kernel's integer layout and float coefficients
_N, _KL, _KU, _MAXITER, _READS_VELOCITY, _HAS_LAW, _LINEAR_LAW, _CUBIC_OUTPUT, \
    _STRETCHING, _QKL, _QKU, _TKL, _TKU = range(13)
_LAYOUT_SIZE = 13
_HALF, _TOL2, _ATOL2, _A, _B, _BETA, _GAMMA, _FORCE_LIMIT, _LINEAR_SLOPE, \
    _FORCE_TOL_FACTOR, _Q1, _Q2, _STRETCHING_K, _REFERENCE = range(14)
_COEFFICIENTS_SIZE = 14
# rows of the kernel's vectors: h B (held force) or h/2 B (the law's), each times
# forces[0]; dv1/df1, dw1/df1; 1 / U_jj of the iteration matrix's LU
_FORCE_INPUT, _Z_VELOCITY, _Z_POSITION, _INVERSE_DIAGONAL = range(4)
_VECTORS = 4
# what the kernel leaves in its readout after every call: the state's outputs and peak,
# so that a sample costs one compiled call and no numpy call
_Y1, _Y2, _PEAK = range(3)
_READOUT_SIZE = 3
_WORK_ROWS = 5  # w1, v1, known part of the step equation, N guess, N new
_NO_BAND = np.zeros((1, 1))
# the kernel's outcome of a step
_CONVERGED, _FORCE_NOT_CONVERGED, _NEWTON_DIVERGED, _NEWTON_NOT_CONVERGED, _NOT_FINITE = range(5)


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
def _stretching_scalar(layout, coefficients, quadratic, w):
    """``k w^T Q w`` for ``Q`` in band storage, in one pass."""
    n, kl, ku = w.size, layout[_QKL], layout[_QKU]
    total = 0.0
    for j in range(n):
        column = 0.0
        for i in range(max(0, j - ku), min(n, j + kl + 1)):
            column += quadratic[j, ku + i - j] * w[i]
        total += column * w[j]
    return coefficients[_STRETCHING_K] * total


@numba.njit(cache=True)
def _stretching_remainder(layout, coefficients, quadratic, tension, w, out):
    """``out = h/2 (N(w) - J_ref w)`` with ``N(w) = k (w^T Q w) T w``, ``J_ref = k s_ref T``."""
    factor = coefficients[_HALF] * (_stretching_scalar(layout, coefficients, quadratic, w)
                                    - coefficients[_REFERENCE])
    out[:] = 0.0
    _band_product(tension, layout[_TKL], layout[_TKU], w, out, factor)


@numba.njit(cache=True)
def _law_force(layout, coefficients, y1, y2):
    """``(f, saturated, df/dy1, df/dy2)`` of :class:`.feedback.FeedbackLaw`."""
    z = y1 if layout[_CUBIC_OUTPUT] == 0 else y2
    z2 = z * z
    beta, gamma = coefficients[_BETA], coefficients[_GAMMA]
    requested = coefficients[_A] * y1 + coefficients[_B] * y2 + z * z2 * (beta - gamma * z2)
    cubic_slope = 3.0 * beta * z2 - 5.0 * gamma * z2 * z2
    dy1 = coefficients[_A] + (cubic_slope if layout[_CUBIC_OUTPUT] == 0 else 0.0)
    dy2 = coefficients[_B] + (cubic_slope if layout[_CUBIC_OUTPUT] == 1 else 0.0)
    limit = coefficients[_FORCE_LIMIT]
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
    y1x, y2x = _sensor_outputs(layout, output, output_velocity, w1, v1)
    q1, q2 = coefficients[_Q1], coefficients[_Q2]
    linear = layout[_LINEAR_LAW] == 1
    if linear:  # f = g.y: solved exactly unless it saturates
        requested = coefficients[_A] * y1x + coefficients[_B] * y2x
        force = requested / coefficients[_LINEAR_SLOPE]
        if abs(force) <= coefficients[_FORCE_LIMIT]:
            return force, True
    tol2 *= coefficients[_FORCE_TOL_FACTOR]
    for _ in range(layout[_MAXITER]):
        value, saturated, dy1, dy2 = _law_force(layout, coefficients,
                                                y1x + q1 * force, y2x + q2 * force)
        mismatch = force - value
        if saturated:
            slope = 1.0
        elif linear:
            slope = coefficients[_LINEAR_SLOPE]
        else:
            slope = 1.0 - (dy1 * q1 + dy2 * q2)
        force -= mismatch / slope
        if mismatch * mismatch <= tol2:
            return force, True
    return force, False


@numba.njit(cache=True)
def _sensor_outputs(layout, output, output_velocity, w, v):
    """``(y1, y2) = C_w w + C_v v`` (``C_v`` only for a plant that reads velocities).

    Loops, not ``np.dot``: a BLAS call per 80-number product costs more than it.
    """
    y1 = y2 = 0.0
    for i in range(w.size):
        y1 += output[0, i] * w[i]
        y2 += output[1, i] * w[i]
    if layout[_READS_VELOCITY]:
        for i in range(v.size):
            y1 += output_velocity[0, i] * v[i]
            y2 += output_velocity[1, i] * v[i]
    return y1, y2


@numba.njit(cache=True)
def _read_out(layout, output, output_velocity, w, v, readout):
    """``readout = (y1, y2, max |w_i|)`` at the state ``(w, v)`` (NaN entries: no peak)."""
    peak = 0.0
    for i in range(w.size):
        magnitude = abs(w[i])
        if magnitude > peak:
            peak = magnitude
    readout[_Y1], readout[_Y2] = _sensor_outputs(layout, output, output_velocity, w, v)
    readout[_PEAK] = peak


@numba.njit(cache=True)
def _trapezoid_steps(steps, layout, coefficients, lu, piv, stiffness, velocity, quadratic,
                     tension, output, output_velocity, vectors, w, v, phi, forces, work, counts,
                     readout):
    """Take up to ``steps`` trapezoidal steps in place; ``(outcome, steps taken, detail)``.

    A failed step leaves the state at its start (``detail``: the last residual).
    ``readout`` holds the outputs and peak of the state it leaves.
    """
    outcome = _take_steps(steps, layout, coefficients, lu, piv, stiffness, velocity, quadratic,
                          tension, output, output_velocity, vectors, w, v, phi, forces, work,
                          counts)
    _read_out(layout, output, output_velocity, w, v, readout)
    return outcome


@numba.njit(cache=True)
def _take_steps(steps, layout, coefficients, lu, piv, stiffness, velocity, quadratic,
                tension, output, output_velocity, vectors, w, v, phi, forces, work, counts):
    """The steps of :func:`_trapezoid_steps`."""
    n, kl, ku = layout[_N], layout[_KL], layout[_KU]
    half = coefficients[_HALF]
    has_law, stretching = layout[_HAS_LAW] == 1, layout[_STRETCHING] == 1
    w1, x, known, guess, new = work[0], work[1], work[2], work[3], work[4]
    for taken in range(steps):
        # explicit end and the known part of the implicit end: v0 + h/2 (...)
        for i in range(n):  # the law's h/2 B f0, or the held h B f
            known[i] = vectors[_FORCE_INPUT, i] * forces[0]
        if stretching:
            for i in range(n):
                known[i] += phi[0, i]
                guess[i] = 2.0 * phi[0, i] - phi[1, i]  # linear extrapolation of N to t1
        _band_product(stiffness, kl, ku, w, known, 1.0)
        _band_product(velocity, kl, ku, v, known, 1.0)

        force = 2.0 * forces[0] - forces[1]
        residual_old = math.inf
        converged = False
        for _ in range(layout[_MAXITER]):
            counts[0] += 1
            for i in range(n):
                x[i] = known[i] + (guess[i] if stretching else 0.0)
            _band_solve(lu, piv, vectors[_INVERSE_DIAGONAL], kl, ku, x)
            for i in range(n):  # w1 = w0 + h/2 (v0 + v1)
                w1[i] = w[i] + half * (v[i] + x[i])
            tol2 = coefficients[_TOL2] * (np.dot(x, x) + coefficients[_ATOL2])
            if has_law:
                force, found = _implicit_force(layout, coefficients, output, output_velocity,
                                               w1, x, force, tol2)
                if not found:
                    return _FORCE_NOT_CONVERGED, taken, math.nan
                for i in range(n):
                    x[i] += vectors[_Z_VELOCITY, i] * force
                    w1[i] += vectors[_Z_POSITION, i] * force
            if not stretching:
                converged = True
                break
            _stretching_remainder(layout, coefficients, quadratic, tension, w1, new)
            residual = 0.0
            for i in range(n):
                residual += (new[i] - guess[i]) ** 2
            if residual <= tol2:
                converged = True
                break
            if residual >= residual_old or not math.isfinite(residual):
                return _NEWTON_DIVERGED, taken, math.sqrt(residual)
            residual_old = residual
            guess[:] = new
        if not converged:
            return _NEWTON_NOT_CONVERGED, taken, math.sqrt(residual_old)
        if not math.isfinite(tol2):
            return _NOT_FINITE, taken, math.nan
        w[:] = w1
        v[:] = x
        if stretching:
            phi[1] = phi[0]
            phi[0] = new
        if has_law:
            forces[1] = forces[0]
            forces[0] = force
        counts[1] += 1
    return _CONVERGED, steps, 0.0


# -- helpers -------------------------------------------------------------------------

def _bandwidths(matrix) -> tuple[int, int]:
    """``(kl, ku)``: sub- and super-diagonals holding the nonzeros of ``matrix``."""
    coo = sp.coo_matrix(matrix)
    offsets = (coo.col - coo.row)[coo.data != 0]
    if offsets.size == 0:
        return 0, 0
    return int(max(0, -offsets.min())), int(max(0, offsets.max()))


def _band_storage(matrix, kl: int, ku: int, *, extra: int = 0) -> np.ndarray:
    """LAPACK band storage ``ab[extra + ku + i - j, j] = a_ij`` (``extra = kl`` for dgbtrf)."""
    coo = sp.coo_matrix(matrix)
    band = np.zeros((extra + kl + ku + 1, coo.shape[1]), order="F")
    np.add.at(band, (extra + ku + coo.row - coo.col, coo.col), coo.data)
    return band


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
