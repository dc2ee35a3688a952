"""Linear stability of the origin under the feedback ``f = a y1 + b y2``.

Two loops are analysed, because the boundary the ROS loop measures is not
the paper's continuous one:

- :class:`ContinuousLoop` -- the paper's model: the Jacobian ``A + B [a b] C``
  of Eq. (4); growth rate ``Re(lambda)``, frequency ``Im(lambda)``.
- :class:`SampledLoop` -- what the plant/controller nodes run: the sensor is
  read at sample ``k``, the force computed from sample ``k - latency`` is held
  over ``[t_k, t_{k+1}]`` (zero-order hold). One period is the exact map
  ``X_{k+1} = Phi X_k + Gamma f_k`` (matrix exponential, ``hold='zoh'``) or the
  plant node's integrator map (``hold='integrator'``). Latency adds the queued
  forces to the state. Growth rate ``ln|z| / h``, frequency ``arg(z) / h``.

Both closed loops have the form ``base + input [a b] output`` (a rank-1
change of the open loop), so the expensive part (the matrix exponential) is
computed once per plant and loop (:func:`loop_matrices`, cached) and every
new ``(a, b)`` costs one eigenvalue problem. Gradients of the growth rate
with respect to ``(a, b)`` come from the left and right eigenvectors (first-order
eigenvalue perturbation), which is what Newton and the continuation in
:mod:`.boundary` use; :func:`stiffness_row_sensitivities` gives the same for
changes of the plant's stiffness (damage), on the loop's own map.

The critical eigenvalue is the one with the largest growth rate over the
whole spectrum -- no filtering by frequency: the sampled loop at
``h = 0.01`` really goes unstable first through an aliased high mode.
"""
from __future__ import annotations

import cmath
import math
import weakref
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sl
import scipy.sparse as sp

from ..models.plant import SecondOrderPlant
from ..validation import ParameterError, require_choice, require_int, require_positive, require_real

#: A growth rate counts as unstable above this fraction of ``max(1, |lambda|)``
#: (eigenvalues of the m = 80 panel carry rounding errors ~1e-7 relative to the
#: stiff modes' |lambda| ~ 2.6e4; a neutral mode has |sigma| far below this).
NEUTRAL_TOLERANCE = 1e-9
#: Holds understood by :class:`SampledLoop`.
HOLDS = ("zoh", "integrator")
#: Inverse-iteration sweeps used to get the critical left/right eigenvectors.
EIGENVECTOR_SWEEPS = 2
#: Rayleigh-quotient iterations when tracking one eigenvalue (cubic convergence:
#: 2-3 suffice from a continuation predictor; more means the guess was poor).
RAYLEIGH_MAXITER = 6
#: Relative change of the Rayleigh quotient taken as converged; measured on the
#: m = 80 panel: the quotient settles to ~1e-12 relative after 2 iterations
#: (better than the full eigenvalue solver's ~1e-10 on this stiff matrix).
RAYLEIGH_TOLERANCE = 1e-10


@dataclass(frozen=True)
class ContinuousLoop:
    """The paper's continuous-time feedback (no sampling, no delay)."""

    @property
    def sampled(self) -> bool:
        return False

    def describe(self) -> str:
        return "continuous"


@dataclass(frozen=True)
class SampledLoop:
    """A sampled feedback loop as the ROS nodes run it.

    Parameters
    ----------
    period : float
        Control period ``h`` (> 0, nondimensional time).
    latency : int
        Samples between the sensor reading and the force it produces (>= 0):
        ``f_k`` uses the sample ``k - latency`` and is held over
        ``[t_k, t_{k+1}]``.
    substeps : int
        Integrator steps per period (>= 1); only used by ``hold='integrator'``.
    hold : {'zoh', 'integrator'}
        ``'zoh'``: exact zero-order hold (matrix exponential). ``'integrator'``:
        the one-period linear map of the plant node's fixed-step integrator
        (:func:`.integrator.discrete_linear_map`), i.e. what the simulated plant
        really does.
    """

    period: float
    latency: int = 0
    substeps: int = 1
    hold: str = "zoh"

    def __post_init__(self):
        object.__setattr__(self, "period", require_positive("period", self.period))
        object.__setattr__(self, "latency", require_int("latency", self.latency, minimum=0))
        object.__setattr__(self, "substeps", require_int("substeps", self.substeps, minimum=1))
        require_choice("hold", self.hold, HOLDS)

    @property
    def sampled(self) -> bool:
        return True

    def describe(self) -> str:
        text = f"sampled h={self.period:g} ({self.hold}"
        if self.hold == "integrator":
            text += f", {self.substeps} substeps"
        return text + f", latency {self.latency})"


Loop = ContinuousLoop | SampledLoop
#: The continuous loop (default of every function taking a loop).
CONTINUOUS = ContinuousLoop()


def require_loop(loop) -> Loop:
    """Return ``loop`` if it is a loop descriptor, else raise ParameterError."""
    if not isinstance(loop, (ContinuousLoop, SampledLoop)):
        raise ParameterError(f"loop must be a ContinuousLoop or SampledLoop, got {loop!r}")
    return loop


def require_plant(plant) -> SecondOrderPlant:
    """Return ``plant`` if it is a :class:`SecondOrderPlant`, else raise ParameterError."""
    if not isinstance(plant, SecondOrderPlant):
        raise ParameterError(f"plant must be a SecondOrderPlant, got {type(plant).__name__}")
    return plant


@dataclass(frozen=True, eq=False)
class LoopMatrices:
    """Open loop of one plant and loop: closed loop = ``base + input [a b] output``.

    Attributes
    ----------
    base : ndarray (N, N)
        Continuous: ``A``. Sampled: the one-period map with zero force (with
        the latency queue appended to the state).
    input : ndarray (N,)
        Where the new force enters (continuous: ``B``; sampled without
        latency: ``Gamma``; with latency: the last queue slot).
    output : ndarray (2, N)
        The two sensor outputs as functions of the (augmented) state.
    loop : ContinuousLoop or SampledLoop
    """

    base: np.ndarray
    input: np.ndarray
    output: np.ndarray
    loop: Loop

    def closed(self, a: float, b: float) -> np.ndarray:
        """The closed-loop matrix for gains ``(a, b)``."""
        row = a * self.output[0] + b * self.output[1]
        return self.base + np.outer(self.input, row)

    def growth_rate(self, eigenvalue: complex) -> float:
        """``Re(lambda)``, or ``ln|z| / h`` for a sampled loop."""
        if not self.loop.sampled:
            return float(eigenvalue.real)
        return math.log(max(abs(eigenvalue), np.finfo(float).tiny)) / self.loop.period

    def frequency(self, eigenvalue: complex) -> float:
        """``|Im(lambda)|``, or ``|arg z| / h`` for a sampled loop (rad per time unit)."""
        if not self.loop.sampled:
            return abs(float(eigenvalue.imag))
        return abs(cmath.phase(eigenvalue)) / self.loop.period

    def growth_rates(self, eigenvalues: np.ndarray) -> np.ndarray:
        if not self.loop.sampled:
            return eigenvalues.real.copy()
        return np.log(np.maximum(np.abs(eigenvalues), np.finfo(float).tiny)) / self.loop.period

    def neutral_scale(self, eigenvalues: np.ndarray) -> np.ndarray:
        """Per-eigenvalue threshold of :data:`NEUTRAL_TOLERANCE` on the growth rate."""
        if not self.loop.sampled:
            return NEUTRAL_TOLERANCE * np.maximum(1.0, np.abs(eigenvalues))
        return np.full(eigenvalues.shape, NEUTRAL_TOLERANCE / self.loop.period)


_CACHE: "weakref.WeakKeyDictionary[SecondOrderPlant, dict]" = weakref.WeakKeyDictionary()


def loop_matrices(plant: SecondOrderPlant, loop: Loop = CONTINUOUS) -> LoopMatrices:
    """The open-loop matrices of ``plant`` under ``loop`` (cached per plant and loop).

    Parameters
    ----------
    plant : SecondOrderPlant
    loop : ContinuousLoop or SampledLoop

    Returns
    -------
    LoopMatrices

    Raises
    ------
    ParameterError
        For a bad plant or loop, or ``hold='integrator'`` when the integrator
        module is not available.
    """
    require_plant(plant)
    require_loop(loop)
    per_plant = _CACHE.setdefault(plant, {})
    if loop not in per_plant:
        per_plant[loop] = _build_loop_matrices(plant, loop)
    return per_plant[loop]


def _build_loop_matrices(plant: SecondOrderPlant, loop: Loop) -> LoopMatrices:
    a_mat = plant.state_matrix()
    b_vec = plant.input_matrix()
    c_mat = plant.output_matrix_state()
    if not loop.sampled:
        return LoopMatrices(a_mat, b_vec, c_mat, loop)
    if loop.hold == "zoh":
        phi, gamma = zero_order_hold(a_mat, b_vec, loop.period)
    else:
        phi, gamma = _integrator_map(plant, loop)
    d = loop.latency
    if d == 0:
        return LoopMatrices(phi, gamma, c_mat, loop)
    # state [X_k, u_k, ..., u_{k+d-1}]: u_k is applied now, the new force joins the queue's end
    n = phi.shape[0]
    base = np.zeros((n + d, n + d))
    base[:n, :n] = phi
    base[:n, n] = gamma
    base[n:n + d - 1, n + 1:] = np.eye(d - 1)
    new_force = np.zeros(n + d)
    new_force[-1] = 1.0
    output = np.hstack([c_mat, np.zeros((2, d))])
    return LoopMatrices(base, new_force, output, loop)


def zero_order_hold(a_mat: np.ndarray, b_vec: np.ndarray, period: float):
    """Exact one-period map ``(Phi, Gamma)`` of ``X' = A X + B f`` with ``f`` held.

    The matrix exponential of ``[[A, B], [0, 0]] h`` is taken after a diagonal
    similarity that scales velocities by the largest natural frequency: the
    finite-difference ``A`` has entries ~``omega_max^2`` but eigenvalues
    ~``omega_max``, and scaling keeps ``expm``'s squaring well conditioned.
    """
    n = a_mat.shape[0]
    s, scaled = _scaled_hold_generator(a_mat, b_vec, period)
    e = sl.expm(scaled) * s[:, None] / s[None, :]
    return e[:n, :n], e[:n, n]


def _scaled_hold_generator(a_mat: np.ndarray, b_vec: np.ndarray, period: float):
    """``(s, D^-1 [[A, B], [0, 0]] D h)`` with ``D = diag(s)`` (velocities scaled)."""
    n = a_mat.shape[0]
    half = n // 2
    scale = math.sqrt(max(1.0, np.abs(a_mat[half:, :half]).max()))
    s = np.concatenate([np.ones(half), np.full(n - half, scale), [scale]])
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = a_mat
    aug[:n, n] = b_vec
    return s, aug * (period / s[:, None]) * s[None, :]


def _integrator_map(plant: SecondOrderPlant, loop: SampledLoop):
    try:
        from ..loop.integrator import discrete_linear_map
    except ImportError as exc:
        raise ParameterError(
            "hold='integrator' needs core.integrator.discrete_linear_map, which is not "
            "available; use hold='zoh'") from exc
    phi, gamma = discrete_linear_map(plant, loop.period / loop.substeps, loop.substeps)
    return np.asarray(phi, dtype=float), np.asarray(gamma, dtype=float).ravel()


@dataclass(frozen=True)
class CriticalEigenvalue:
    """The least stable eigenvalue of the closed loop at ``(a, b)``.

    Attributes
    ----------
    eigenvalue : complex
        ``lambda`` (continuous) or ``z`` (sampled), with ``Im >= 0``.
    growth_rate : float
        ``sigma``: ``Re(lambda)`` or ``ln|z| / h``.
    frequency : float
        ``omega >= 0``: ``Im(lambda)`` or ``arg(z) / h``.
    unstable_count : int or None
        Number of eigenvalues with a growth rate above the neutral tolerance
        (None from :func:`tracked_eigenvalue`, which does not compute the spectrum).
    gradient : tuple of float
        ``(d sigma / d a, d sigma / d b)`` of this eigenvalue.
    """

    eigenvalue: complex
    growth_rate: float
    frequency: float
    unstable_count: int | None
    gradient: tuple[float, float]

    @property
    def is_real(self) -> bool:
        """True for a real ``lambda`` (or a real ``z``)."""
        return self.eigenvalue.imag == 0.0


def closed_loop_matrix(plant: SecondOrderPlant, a: float, b: float,
                       loop: Loop = CONTINUOUS) -> np.ndarray:
    """Closed-loop Jacobian (continuous) or one-period map (sampled) for gains ``(a, b)``.

    Raises
    ------
    ParameterError
        For a non-finite gain, a bad plant or loop.
    """
    a, b = _gains(a, b)
    return loop_matrices(plant, loop).closed(a, b)


def eigenvalues(plant: SecondOrderPlant, a: float, b: float,
                loop: Loop = CONTINUOUS) -> np.ndarray:
    """All closed-loop eigenvalues (``lambda`` or ``z``), most unstable first."""
    mats = loop_matrices(plant, loop)
    a, b = _gains(a, b)
    ev = np.linalg.eigvals(mats.closed(a, b))
    return ev[np.argsort(-mats.growth_rates(ev), kind="stable")]


def critical_eigenvalue(plant: SecondOrderPlant, a: float, b: float,
                        loop: Loop = CONTINUOUS) -> CriticalEigenvalue:
    """The least stable eigenvalue at ``(a, b)`` (largest growth rate), with its gradient.

    Parameters
    ----------
    plant : SecondOrderPlant
    a, b : float
        Feedback gains.
    loop : ContinuousLoop or SampledLoop

    Returns
    -------
    CriticalEigenvalue

    Raises
    ------
    ParameterError
        For non-finite gains, a bad plant or loop.
    """
    mats = loop_matrices(plant, loop)
    a, b = _gains(a, b)
    return _critical(mats, a, b)


def tracked_eigenvalue(plant: SecondOrderPlant, a: float, b: float, near: complex,
                       loop: Loop = CONTINUOUS) -> CriticalEigenvalue:
    """The eigenvalue nearest ``near`` at ``(a, b)``, with its gradient.

    Follows one branch of the spectrum (through mode crossings) by Rayleigh
    quotient iteration from ``near``: a few LU factorizations instead of the
    whole spectrum, which is what makes continuation cheap. ``unstable_count``
    is None (the spectrum is not computed).
    """
    mats = loop_matrices(plant, loop)
    a, b = _gains(a, b)
    return _tracked(mats, a, b, complex(near))


def _critical(mats: LoopMatrices, a: float, b: float) -> CriticalEigenvalue:
    matrix = mats.closed(a, b)
    ev = np.linalg.eigvals(matrix)
    rates = mats.growth_rates(ev)
    unstable = int(np.count_nonzero(rates > mats.neutral_scale(ev)))
    # among (near-)ties pick the upper member of a conjugate pair
    top = rates.max()
    ties = np.flatnonzero(rates >= top - 1e-12 * max(1.0, abs(top)))
    lam = _upper(complex(ev[ties[np.argmax(ev[ties].imag)]]))
    v, u = eigenvectors(matrix, lam)
    return _record(mats, lam, v, u, unstable)


def _tracked(mats: LoopMatrices, a: float, b: float, near: complex) -> CriticalEigenvalue:
    matrix = mats.closed(a, b)
    lam = near
    for _ in range(RAYLEIGH_MAXITER):
        v, u = eigenvectors(matrix, lam)
        new = complex(np.vdot(u, matrix @ v))  # two-sided Rayleigh quotient (u^H v = 1)
        done = abs(new - lam) <= RAYLEIGH_TOLERANCE * max(1.0, abs(new))
        lam = new
        if done:
            break
    else:
        ev = np.linalg.eigvals(matrix)
        lam = complex(ev[np.argmin(np.abs(ev - near))])
        v, u = eigenvectors(matrix, lam)
    lam = _upper(lam)
    if lam != new:
        v, u = eigenvectors(matrix, lam)
    return _record(mats, lam, v, u, None)


def _upper(lam: complex) -> complex:
    """Snap a numerically real eigenvalue to the real axis; else take ``Im >= 0``."""
    if abs(lam.imag) <= 1e-12 * max(1.0, abs(lam)):
        return complex(lam.real, 0.0)
    return lam.conjugate() if lam.imag < 0 else lam


def eigenvectors(matrix: np.ndarray, eigenvalue: complex):
    """Right and left eigenvectors ``(v, u)`` of a simple eigenvalue, ``u^H v = 1``.

    By inverse iteration with one LU factorization of the shifted matrix
    (cheaper than a full eigenvector decomposition).
    """
    n = matrix.shape[0]
    shift = eigenvalue + 1e-10 * max(1.0, abs(eigenvalue))
    lu = sl.lu_factor(matrix - shift * np.eye(n))
    rng = np.random.default_rng(0)
    v = rng.standard_normal(n) + 0j
    u = v.copy()
    for _ in range(EIGENVECTOR_SWEEPS):
        v = sl.lu_solve(lu, v)
        v /= np.linalg.norm(v)
        u = sl.lu_solve(lu, u, trans=2)
        u /= np.linalg.norm(u)
    u = u / np.conj(np.vdot(u, v))
    return v, u


def _record(mats: LoopMatrices, lam: complex, v, u, unstable) -> CriticalEigenvalue:
    # d lam / d(a, b) = (u^H input)(output v) with u^H v = 1
    dlam = np.vdot(u, mats.input) * (mats.output @ v)
    if mats.loop.sampled:  # sigma = Re(ln z) / h
        dsig = (dlam / lam).real / mats.loop.period
    else:
        dsig = dlam.real
    return CriticalEigenvalue(lam, mats.growth_rate(lam), mats.frequency(lam), unstable,
                              (float(dsig[0]), float(dsig[1])))


def _gains(a, b):
    return require_real("a", a), require_real("b", b)


def stiffness_row_sensitivities(plant: SecondOrderPlant, a: float, b: float, eigenvalue: complex,
                                operator, loop: Loop = CONTINUOUS) -> np.ndarray:
    """``d sigma / d s_j`` of one closed-loop eigenvalue for row-wise stiffness changes.

    Row ``j`` of the plant's stiffness operator ``K`` changes by ``s_j``
    times row ``j`` of ``operator`` (e.g. ``dK / dS_r`` at node ``j``). The
    derivative is exact for the loop analysed -- first-order perturbation
    ``dz = u^H dM v`` of the eigenvalue ``z`` of the loop's own closed-loop
    matrix ``M``, not of the continuous Jacobian:

    - continuous: ``dM = dA`` (one row of ``A`` per ``j``);
    - ``hold='zoh'``: ``dM`` from the Frechet derivative of the matrix
      exponential; all ``j`` come from ONE adjoint derivative
      ``G = L(S^T, y z^H)``, ``u^H L(S, dS) w = <G, dS>``;
    - ``hold='integrator'``: the derivative of the trapezoidal steps,
      ``dP = R h/2 dA (P + I)``, ``dGamma = R h/2 dA Gamma``,
      ``R = (I - h/2 A)^-1``, summed over the substeps (product rule).

    On the sampled loop the continuous Jacobian's eigenvectors are no
    substitute: at the sampled loop's ``a`` they sit on the damping plateau
    (``d sigma / d a ~ 0``) and gave da/dlevel wrong by up to 14x at h = 0.001.

    Parameters
    ----------
    plant : SecondOrderPlant
    a, b : float
        Feedback gains.
    eigenvalue : complex
        The eigenvalue (``lambda`` or ``z``) to differentiate, e.g.
        :attr:`CriticalEigenvalue.eigenvalue`.
    operator : sparse or dense matrix (dof, dof)
        Row ``j`` is the change of row ``j`` of the stiffness per unit ``s_j``.
    loop : ContinuousLoop or SampledLoop

    Returns
    -------
    ndarray (dof,)
        ``d sigma / d s_j`` (``sigma = Re(lambda)`` or ``ln|z| / h``).
    """
    mats = loop_matrices(plant, loop)
    a, b = _gains(a, b)
    matrix = mats.closed(a, b)
    v, u = eigenvectors(matrix, complex(eigenvalue))
    lam = complex(np.vdot(u, matrix @ v))
    op = sp.csr_matrix(operator)
    n = plant.dof
    if not loop.sampled:
        return (np.conj(u[n:2 * n]) * (op @ v[:n])).real
    size = 2 * n
    # the plant state and the force held over the first period ([v; f] maps to M v)
    force = v[size] if loop.latency else (a * mats.output[0] + b * mats.output[1]) @ v
    left, right = u[:size], np.append(v[:size], force)
    if loop.hold == "zoh":
        dz = _zoh_row_derivative(plant, loop.period, left, right, op)
    else:
        dz = _trapezoid_row_derivative(plant, loop, left, right, op)
    return (dz / lam).real / loop.period


def _zoh_row_derivative(plant, period, left, right, op):
    """``[u; 0]^H dE_j [x; f]`` for ``E = expm([[A, B], [0, 0]] h)``, every row ``j``."""
    n = plant.dof
    s, scaled = _scaled_hold_generator(plant.state_matrix(), plant.input_matrix(), period)
    # E = D expm(S) D^-1; adjoint of the Frechet derivative at S is the one at S^T
    y = np.append(left, 0.0) * s
    z = right / s
    outer = np.outer(y, np.conj(z))
    adjoint = (sl.expm_frechet(scaled.T, outer.real, compute_expm=False)
               + 1j * sl.expm_frechet(scaled.T, outer.imag, compute_expm=False))
    # dS_j: row n + j of the velocity block, times h / s_(n+j)
    block = np.conj(adjoint[n:2 * n, :n])
    return np.asarray(op.multiply(block).sum(axis=1)).ravel() * (period / s[n])


def _trapezoid_row_derivative(plant, loop, left, right, op):
    """``[u; 0]^H dE_j [x; f]`` for the integrator's map ``E = E_step^substeps``."""
    from ..loop.integrator import discrete_linear_map

    n, size, steps = plant.dof, 2 * plant.dof, loop.substeps
    dt = loop.period / steps
    phi, gamma = discrete_linear_map(plant, dt, 1)
    phi, gamma = np.asarray(phi, dtype=float), np.asarray(gamma, dtype=float).ravel()
    resolvent_t = np.linalg.inv(np.eye(size) - 0.5 * dt * plant.state_matrix()).T
    rights = [right]                      # q_k = E_step^(steps-1-k) [x; f], k = steps-1 ... 0
    for _ in range(steps - 1):
        q = rights[-1]
        rights.append(np.append(phi @ q[:size] + gamma * q[size], q[size]))
    rights.reverse()
    total = np.zeros(n, dtype=complex)
    p = np.append(left, 0.0)              # p_k = (E_step^k)^H [u; 0]
    for q in rights:
        rho = resolvent_t @ p[:size]          # R^H p (R is real)
        y = phi @ q[:size] + q[:size] + gamma * q[size]
        total += np.conj(rho[n:]) * (op @ y[:n])
        p = np.append(phi.T @ p[:size], gamma @ p[:size] + p[size])
    return total * (0.5 * dt)
