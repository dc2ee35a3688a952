"""Fixed-step implicit integration of a :class:`.plant.SecondOrderPlant`.

The trapezoidal rule (A-stable, order 2) on ``w'' = L w + G w' + N(w) + B f``
in second-order form: with ``w1 = w0 + h/2 (v0 + v1)`` eliminated, each step
solves for the new velocity ``v1`` alone::

    M v1 = v0 + h/2 [ (2 L w0 + h/2 L v0) + G v0 + N(w0) + B f0 + N(w1) + B f1 ]
    M    = I - h/2 G - (h/2)^2 L

``M`` is banded like ``L`` and ``G`` (bandwidth 2 for the panel), so a step
costs one banded LAPACK solve (``dgbtrs``) per Newton iteration on a matrix
factorized once (``dgbtrf``). Why the trapezoid: it maps the imaginary axis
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

Speed (m = 80, CPU time on the shared, noisy 2-core machine): 18-30 us per
step in either mode (~19 us when quiet), 12-20 us of it fixed Python and
LAPACK call overhead; the panel's hot loop allocates nothing and calls
BLAS/LAPACK with positional arguments (keyword parsing costs more than a
level-1 operation on 80 numbers).
``bench/integrator.py`` measures it against scipy's BDF and Radau.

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
from scipy.linalg import blas, lapack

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

_dgbmv = blas.dgbmv
_dgbtrs = lapack.dgbtrs
_daxpy = blas.daxpy
_dcopy = blas.dcopy
_dscal = blas.dscal
_ddot = blas.ddot
_idamax = blas.idamax  # 0-based index of the largest |x_i| (NaN skipped)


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
        self._newton_tol2 = require_positive("newton_tol", newton_tol) ** 2
        self._newton_maxiter = NEWTON_MAXITER
        n = plant.dof
        self._law = law
        self._linear_law = law is not None and law.is_linear
        self._half = 0.5 * h

        self._stiffness = sp.csr_matrix(plant.stiffness_operator, dtype=float)
        damping = sp.csr_matrix(plant.damping_operator, dtype=float)
        self._nonlinear = _nonlinear_term(plant)
        pattern = abs(self._stiffness) + abs(damping) + sp.eye(n)
        if self._nonlinear is not None:
            pattern = pattern + abs(self._nonlinear.pattern)
        self._kl, self._ku = _bandwidths(pattern)
        self._gbmv = _banded_product(n, self._kl, self._ku)
        self._damping = damping
        self._input = np.array(plant.input_vector, dtype=float)
        outputs = np.asarray(plant.output_matrix_state(), dtype=float)
        self._output = np.ascontiguousarray(outputs[:, :n])  # y = C_w w + C_v w'
        self._output_velocity = np.ascontiguousarray(outputs[:, n:]) \
            if np.any(outputs[:, n:]) else None  # the SDOF reads x' directly
        self._input_half = self._half * self._input
        self._force_tolerance_factor = 1.0 / max(float(self._input_half @ self._input_half),
                                                 np.finfo(float).tiny)

        # work buffers, reused every step (no allocation in the hot loop)
        self._w, self._v = np.zeros(n), np.zeros(n)
        self._w1, self._x = np.zeros(n), np.zeros(n)
        self._acc, self._residual = np.zeros(n), np.zeros(n)
        self._phi = [np.zeros(n) for _ in range(4)]  # N remainder: now, previous, guess, new
        self._y_buffer = np.zeros(2)
        self._held = np.zeros(n)  # h B f for a held force f
        self._force = 0.0
        self._force_prev = 0.0

        self.nfev = self.njev = self.nlu = 0
        self.nsteps = self.newton_iterations = 0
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
        remaining = math.inf if math.isinf(self.t_bound) else \
            math.ceil((self.t_bound - self.t) / self.step_size - 1e-9)
        for _ in range(min(steps, remaining)):
            message = self._step()
            if message is not None:
                self.status, self.message = "failed", message
                return message
        if self.t >= self.t_bound - 1e-9 * self.step_size:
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
        self.status, self.message = "running", None

    def peak_displacement(self) -> float:
        """``max |w_i|`` at the current state, without copying it.

        A non-finite state is not seen here: a step that makes one fails instead.
        """
        w = self._w
        return abs(float(w[_idamax(w)]))

    def outputs(self) -> np.ndarray:
        """The sensor outputs ``y = C_w w + C_v w'`` at the current state."""
        y = self._output @ self._w
        if self._output_velocity is not None:
            y += self._output_velocity @ self._v
        return y

    @property
    def force(self) -> float:
        """The force acting now (held, or the feedback law at the current state)."""
        return self._force

    # -- machinery -----------------------------------------------------------------

    def _refresh_jacobian(self) -> None:
        """New iteration matrix at the current ``w``: banded storage, LU, ``M^-1 B``."""
        n, h, half = self.plant.dof, self.step_size, self._half
        kl, ku = self._kl, self._ku
        stiffness = self._stiffness
        if self._nonlinear is not None:
            stiffness = stiffness + self._nonlinear.set_reference(self._w)
        eye = sp.eye(n, format="csr")
        iteration = eye - half * self._damping - half * half * stiffness
        self._stiffness_band = _band_storage(h * stiffness, kl, ku)
        self._velocity_band = _band_storage(eye + half * self._damping + half * half * stiffness,
                                            kl, ku)
        self._lu, self._piv, info = lapack.dgbtrf(_band_storage(iteration, kl, ku, extra=kl),
                                                  kl, ku)
        if info != 0:
            raise ParameterError(f"the iteration matrix is singular (dgbtrf info {info}) "
                                 f"at step {h:g}")
        self.njev += 1
        self.nlu += 1
        z, _ = _dgbtrs(self._lu, kl, ku, self._input.copy(), self._piv)
        self._z_velocity = half * z  # dv1/df1
        self._z_position = half * half * z  # dw1/df1
        self._q = self._output @ self._z_position  # dy/df1
        if self._output_velocity is not None:
            self._q += self._output_velocity @ self._z_velocity
        self._q_values = tuple(self._q.tolist())
        if self._law is not None:
            self._linear_slope = 1.0 - float(self._law.gain_row @ self._q)
        self._restart()

    def _restart(self) -> None:
        """Explicit-end terms at the current state (no history: extrapolate as constant)."""
        if self._law is not None:
            y1, y2 = self.outputs().tolist()
            self._force = self._force_prev = self._law.force(y1, y2)[0]
        if self._nonlinear is not None:
            phi_now = self._phi[0]
            self._nonlinear.remainder(self._w, self._half, phi_now)
            self._phi[1][:] = phi_now
            self.nfev += 1

    def _step(self) -> str | None:
        message = self._try_step()
        if message is not None:  # stale iteration matrix? refresh once at w0 and retry
            self._refresh_jacobian()
            message = self._try_step()
        return message

    def _try_step(self) -> str | None:
        n, kl, ku, half = self.plant.dof, self._kl, self._ku, self._half
        w0, v0, w1, x, acc = self._w, self._v, self._w1, self._x, self._acc
        nonlinear, law = self._nonlinear, self._law
        phi_now, phi_prev, guess, phi_new = self._phi

        # explicit end and the known part of the implicit end: acc = v0 + h/2 (...)
        if law is not None:
            _dcopy(self._input_half, acc)
            _dscal(self._force, acc)
        else:
            _dcopy(self._held, acc)
        if nonlinear is not None:
            _daxpy(phi_now, acc, n, 1.0)
            _dcopy(phi_now, guess)  # linear extrapolation of N to t1
            _dscal(2.0, guess)
            _daxpy(phi_prev, guess, n, -1.0)
        gbmv = self._gbmv
        gbmv(n, n, kl, ku, 1.0, self._stiffness_band, w0, 1, 0, 1.0, acc, 1, 0, 0, 1)
        gbmv(n, n, kl, ku, 1.0, self._velocity_band, v0, 1, 0, 1.0, acc, 1, 0, 0, 1)

        force = 2.0 * self._force - self._force_prev
        residual_old = math.inf
        for iteration in range(1, self._newton_maxiter + 1):
            self.newton_iterations += 1
            self.nfev += 1
            _dcopy(acc, x)
            if nonlinear is not None:
                _daxpy(guess, x, n, 1.0)
            _dgbtrs(self._lu, kl, ku, x, self._piv, 0, n, self._lu.shape[0], n, 1)
            _dcopy(w0, w1)  # w1 = w0 + h/2 (v0 + v1)
            _daxpy(v0, w1, n, half)
            _daxpy(x, w1, n, half)
            tol2 = self._newton_tol2 * (_ddot(x, x) + NEWTON_ATOL * NEWTON_ATOL)
            if law is not None:
                force = self._implicit_force(w1, x, force, tol2)
                if force is None:
                    return f"the feedback force did not converge at t = {self.t:g}"
                _daxpy(self._z_velocity, x, n, force)
                _daxpy(self._z_position, w1, n, force)
            if nonlinear is None:
                break
            nonlinear.remainder(w1, half, phi_new)
            residual_vector = self._residual
            _dcopy(phi_new, residual_vector)
            _daxpy(guess, residual_vector, n, -1.0)
            residual = _ddot(residual_vector, residual_vector)
            if residual <= tol2:
                break
            if residual >= residual_old or not math.isfinite(residual):
                return (f"Newton diverged at t = {self.t:g} (residual "
                        f"{math.sqrt(residual):.3g} after {iteration} iterations)")
            residual_old = residual
            guess, phi_new = phi_new, guess
        else:
            return (f"Newton did not converge in {self._newton_maxiter} iterations "
                    f"at t = {self.t:g}")

        if not math.isfinite(tol2):
            return f"the state is not finite at t = {self.t + self.step_size:g} (diverged)"
        self._w, self._w1 = w1, w0
        self._v, self._x = x, v0
        if nonlinear is not None:
            self._phi = [phi_new, phi_now, phi_prev, guess]
        if law is not None:
            self._force_prev, self._force = self._force, force
        self.nsteps += 1
        self._steps_since_reset += 1
        return None

    def _implicit_force(self, w1: np.ndarray, v1: np.ndarray, force: float,
                        tol2: float) -> float | None:
        """Solve ``f1 = law(C w1(f1))``, ``w1(f) = w1 + (h/2)^2 z f``, by scalar Newton.

        ``w1``, ``v1`` are the new state without the implicit force. ``tol2`` bounds
        the squared velocity residual, ``(h/2)^2 |B|^2`` times the squared force
        mismatch. Saturation has zero slope where clipped.
        """
        law, q = self._law, self._q
        np.dot(self._output, w1, out=self._y_buffer)
        if self._output_velocity is not None:
            self._y_buffer += self._output_velocity @ v1
        y1x, y2x = self._y_buffer.tolist()
        q1, q2 = self._q_values
        if self._linear_law:  # f = g.y: solved exactly unless it saturates
            force = law.requested_force(y1x, y2x) / self._linear_slope
            if abs(force) <= law.force_limit:
                return force
        tol2 = tol2 * self._force_tolerance_factor
        for _ in range(self._newton_maxiter):
            y1, y2 = y1x + q1 * force, y2x + q2 * force
            value, saturated = law.force(y1, y2)
            mismatch = force - value
            if saturated:
                slope = 1.0
            elif self._linear_law:
                slope = self._linear_slope
            else:
                slope = 1.0 - float(law.derivative(y1, y2) @ q)
            force -= mismatch / slope
            if mismatch * mismatch <= tol2:
                return force
        return None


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
        self._force = require_real("force", force)
        np.multiply(self._input, self.step_size * self._force, out=self._held)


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


# -- nonlinear terms: N(w) minus its banded Jacobian at a reference state --------------

class _StretchingTerm:
    """``N(w) = k (w^T Q w) T w`` with banded BLAS kernels (the panel's stretching)."""

    def __init__(self, coefficient: float, quadratic, tension):
        self._k = float(coefficient)
        quadratic = sp.csr_matrix(quadratic, dtype=float)
        tension = sp.csr_matrix(tension, dtype=float)
        self.pattern = tension
        self._n = tension.shape[0]
        self._qkl, self._qku = _bandwidths(quadratic)
        self._tkl, self._tku = _bandwidths(tension)
        self._quadratic_product = _banded_product(self._n, self._qkl, self._qku)
        self._tension_product = _banded_product(self._n, self._tkl, self._tku)
        self._quadratic = _band_storage(quadratic, self._qkl, self._qku)
        self._tension_band = _band_storage(tension, self._tkl, self._tku)
        self._tension = tension
        self._qw = np.zeros(self._n)
        self._reference = 0.0

    def _scalar(self, w: np.ndarray) -> float:
        qw = self._quadratic_product(self._n, self._n, self._qkl, self._qku, 1.0,
                                     self._quadratic, w, 1, 0, 0.0, self._qw, 1, 0, 0, 1)
        return self._k * _ddot(w, qw)

    def set_reference(self, w: np.ndarray):
        """Banded Jacobian part ``k (w^T Q w) T`` at ``w``; later remainders subtract it."""
        self._reference = self._scalar(w)
        return self._reference * self._tension

    def remainder(self, w: np.ndarray, scale: float, out: np.ndarray) -> None:
        """``out = scale (N(w) - J_ref w)``."""
        factor = scale * (self._scalar(w) - self._reference)
        self._tension_product(self._n, self._n, self._tkl, self._tku, factor,
                              self._tension_band, w, 1, 0, 0.0, out, 1, 0, 0, 1)


class _GenericTerm:
    """Any plant's ``N`` through its own methods (sparse products: slower)."""

    def __init__(self, plant: SecondOrderPlant):
        self._plant = plant
        banded = plant.nonlinear_jacobian(np.zeros(plant.dof))[0]
        self.pattern = sp.csr_matrix((plant.dof, plant.dof)) if banded is None else \
            sp.csr_matrix(banded)
        self._reference = self.pattern

    def set_reference(self, w: np.ndarray):
        banded = self._plant.nonlinear_jacobian(w)[0]
        self._reference = sp.csr_matrix(self.pattern.shape) if banded is None else \
            sp.csr_matrix(banded, dtype=float)
        return self._reference

    def remainder(self, w: np.ndarray, scale: float, out: np.ndarray) -> None:
        out[:] = scale * (self._plant.nonlinear_acceleration(w) - self._reference @ w)


def _nonlinear_term(plant: SecondOrderPlant):
    if plant.is_linear:
        return None
    form = plant.stretching_form()
    return _GenericTerm(plant) if form is None else _StretchingTerm(*form)


# -- helpers -------------------------------------------------------------------------

def _bandwidths(matrix) -> tuple[int, int]:
    """``(kl, ku)``: sub- and super-diagonals holding the nonzeros of ``matrix``."""
    coo = sp.coo_matrix(matrix)
    offsets = (coo.col - coo.row)[coo.data != 0]
    if offsets.size == 0:
        return 0, 0
    return int(max(0, -offsets.min())), int(max(0, offsets.max()))


def _banded_product(n: int, kl: int, ku: int):
    """``dgbmv`` for an ``n x n`` band matrix, or a dense equivalent when ``n`` is too small.

    scipy's ``dgbmv`` wrapper requires ``m >= kl + ku + 1`` (BLAS itself does
    not), which a fully coupled system smaller than its band violates (the
    2-DOF model: ``n = 2``, ``kl = ku = 1``). Same positional arguments and
    in-place update of ``y`` (``overwrite_y = 1``) as the calls in this module.
    """
    if n >= kl + ku + 1:
        return _dgbmv
    rows, cols = np.indices((n, n)).reshape(2, -1)
    inside = (cols - rows <= ku) & (rows - cols <= kl)
    rows, cols = rows[inside], cols[inside]

    def small_gbmv(m, n_cols, kl_, ku_, alpha, band, x, incx, offx, beta, y, incy, offy,
                   trans, overwrite_y):
        dense = np.zeros((m, n_cols))
        dense[rows, cols] = band[ku + rows - cols, cols]
        y *= beta
        y += alpha * (dense @ x)
        return y

    return small_gbmv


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
