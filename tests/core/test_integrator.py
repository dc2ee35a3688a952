"""The fixed-step trapezoidal integrator against closed forms, expm, Radau and eigenvalues."""
from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from bifmorph_nodes.core.loop.feedback import FeedbackLaw
from bifmorph_nodes.core.loop.integrator import (
    ClosedLoopIntegrator,
    HeldForceIntegrator,
    discrete_linear_map,
)
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters
from bifmorph_nodes.core.models.plant import SecondOrderPlant
from bifmorph_nodes.core.models.sdof import SdofModel, SdofParameters
from bifmorph_nodes.core.validation import ParameterError


class Oscillator(SecondOrderPlant):
    """``x'' = -k x - c x' - eps x^3 + f`` with outputs ``(x, x)``.

    The cubic spring is the stretching form ``k (w^T Q w) T w`` with ``k = -eps``,
    ``Q = T = [[1]]``: the one nonlinear term the integrator takes.
    """

    dof = 1

    def __init__(self, k=4.0, c=0.4, eps=0.0):
        self.k, self.c, self.eps = k, c, eps

    stiffness_operator = property(lambda self: sp.csr_matrix([[-self.k]]))
    damping_operator = property(lambda self: sp.csr_matrix([[-self.c]]))
    input_vector = property(lambda self: np.array([1.0]))
    output_matrix = property(lambda self: np.array([[1.0], [1.0]]))
    is_linear = property(lambda self: self.eps == 0.0)

    def nonlinear_acceleration(self, w):
        return -self.eps * w ** 3

    def nonlinear_jacobian(self, w):
        return sp.csr_matrix([[-3.0 * self.eps * w[0] ** 2]]), np.zeros((1, 0)), np.zeros((1, 0))

    def stretching_form(self):
        return -self.eps, sp.csr_matrix([[1.0]]), sp.csr_matrix([[1.0]])


class QuarticSpring(Oscillator):
    """A nonlinear plant whose ``N`` has no stretching form."""

    def nonlinear_acceleration(self, w):
        return -self.eps * w ** 4

    def stretching_form(self):
        return None


class LinearPart(SecondOrderPlant):
    """A plant's linear part (the panel without stretching)."""

    def __init__(self, plant: SecondOrderPlant):
        self._plant, self.dof = plant, plant.dof

    stiffness_operator = property(lambda self: self._plant.stiffness_operator)
    damping_operator = property(lambda self: self._plant.damping_operator)
    input_vector = property(lambda self: self._plant.input_vector)
    output_matrix = property(lambda self: self._plant.output_matrix)


@pytest.fixture(scope="module")
def panel80():
    return PanelModel()


def oscillator_exact(t, x0, v0, k, c, force):
    """Closed form of ``x'' + c x' + k x = f`` (underdamped)."""
    sigma, omega = c / 2, math.sqrt(k - c * c / 4)
    xs = force / k
    a = x0 - xs
    b = (v0 + sigma * a) / omega
    return xs + math.exp(-sigma * t) * (a * math.cos(omega * t) + b * math.sin(omega * t))


def run_outputs(solver, steps):
    out = np.empty(steps)
    for i in range(steps):
        assert solver.step() is None
        out[i] = solver.outputs()[0]
    return out


def critical_eigenvalue(plant, a, b=0.0):
    closed = plant.state_matrix() + np.outer(plant.input_matrix(),
                                             np.array([a, b]) @ plant.output_matrix_state())
    values, vectors = np.linalg.eig(closed)
    k = np.argmax(values.real + 1e-9 * np.abs(values.imag))
    return values[k], vectors[:, k]


# -- accuracy ------------------------------------------------------------------------

def test_second_order_convergence_on_the_sdof_closed_form():
    plant, force, t_end = Oscillator(), 0.7, 3.0
    errors, steps = [], [40, 80, 160, 320, 640]
    for n in steps:
        solver = HeldForceIntegrator(plant, t_end / n, [1.0, 0.0], force=force)
        assert solver.advance(n) is None
        assert solver.t == pytest.approx(t_end)
        errors.append(abs(solver.y[0] - oscillator_exact(t_end, 1.0, 0.0, 4.0, 0.4, force)))
    order = -np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert order == pytest.approx(2.0, abs=0.05)
    assert errors[-1] < 1e-5


def test_closed_loop_sdof_with_velocity_feedback_matches_the_closed_form():
    """SdofModel reads ``y2 = x'``: ``f = a x + b x'`` gives ``x'' + (c-b) x' + (k-a) x = 0``."""
    params = SdofParameters(m=1.0, c=0.6, k=5.0)
    law = FeedbackLaw(a=1.0, b=0.2)
    t_end, errors, steps = 4.0, [], [100, 200, 400]
    for n in steps:
        solver = ClosedLoopIntegrator(SdofModel(params), law, t_end / n, [0.5, 1.0])
        assert solver.advance(n) is None
        errors.append(abs(solver.y[0] - oscillator_exact(t_end, 0.5, 1.0, 4.0, 0.4, 0.0)))
    order = -np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert order == pytest.approx(2.0, abs=0.05)
    assert errors[-1] < 1e-4


def test_held_force_linear_panel_matches_the_matrix_exponential():
    plant = LinearPart(PanelModel(PanelParameters(sections=20)))
    h, hold, holds = 1e-4, 10, 200  # force piecewise constant over 10 steps, as a sampled loop
    state = PanelModel(PanelParameters(sections=20)).first_mode_state(0.05)
    a_mat, b_vec = plant.state_matrix(), plant.input_matrix()
    n = a_mat.shape[0]
    augmented = np.zeros((n + 1, n + 1))
    augmented[:n, :n], augmented[:n, n] = a_mat, b_vec
    exact_hold = expm(augmented * h * hold)
    forces = 2.0 * np.sin(0.3 * np.arange(holds))
    solver = HeldForceIntegrator(plant, h, state)
    exact = state.copy()
    worst = 0.0
    for f in forces:
        solver.set_force(f)
        assert solver.advance(hold) is None
        exact = exact_hold[:n, :n] @ exact + exact_hold[:n, n] * f
        worst = max(worst, abs(solver.outputs()[0] - plant.output_matrix[0] @ exact[:n // 2]))
    scale = np.max(np.abs(plant.output_matrix[0] @ exact[:n // 2])) + 0.05
    assert worst / scale < 1e-4  # (omega h)^2 ~ 1e-5 phase error over ~3 flutter periods
    assert solver.nlu == 1 and solver.njev == 1
    assert solver.newton_iterations == solver.nsteps == hold * holds
    assert solver.nfev == solver.newton_iterations


def test_held_force_steps_are_the_discrete_linear_map(panel80):
    plant = LinearPart(panel80)
    h, substeps = 0.0005, 3
    phi, gamma = discrete_linear_map(plant, h, substeps)
    # independent form: the Cayley map of the first-order system, composed
    a_mat, eye = plant.state_matrix(), np.eye(2 * plant.dof)
    cayley = np.linalg.solve(eye - h / 2 * a_mat, eye + h / 2 * a_mat)
    kick = np.linalg.solve(eye - h / 2 * a_mat, h * plant.input_matrix())
    phi3 = cayley @ cayley @ cayley
    gamma3 = cayley @ cayley @ kick + cayley @ kick + kick
    assert np.allclose(phi, phi3, rtol=0, atol=1e-7 * np.abs(phi3).max())
    assert np.allclose(gamma, gamma3, rtol=0, atol=1e-7 * np.abs(gamma3).max())

    state = panel80.first_mode_state(0.1)
    solver = HeldForceIntegrator(plant, h, state)
    mapped = state.copy()
    for k in range(40):
        f = 0.5 * math.cos(0.2 * k)
        solver.set_force(f)
        assert solver.advance(substeps) is None
        mapped = phi @ mapped + gamma * f
    assert np.abs(solver.y - mapped).max() < 1e-9 * np.abs(mapped).max()


def test_nonlinear_panel_matches_radau():
    """Stretching and a cubic feedback at m = 8: the error is the trapezoid's h^2 term."""
    plant = PanelModel(PanelParameters(sections=8))
    state = plant.first_mode_state(0.8)  # stretching comparable to bending
    law = FeedbackLaw(a=-300.0, b=2.0, beta=-1e3)
    t_end = 0.1
    ref = solve_ivp(lambda t, x: plant.rhs(x, law.force(*plant.outputs(x))[0]), (0, t_end),
                    state, method="Radau", rtol=1e-10, atol=1e-12, dense_output=True)
    runs = {}
    for h in (4e-5, 2e-5):
        solver = ClosedLoopIntegrator(plant, law, h, state, newton_tol=1e-12)
        steps = int(round(t_end / h))
        y1 = run_outputs(solver, steps)
        exact = plant.output_matrix[0] @ ref.sol(h * np.arange(1, steps + 1))[: plant.dof]
        runs[h] = (np.abs(y1 - exact).max() / np.abs(exact).max(), solver.y)
    (coarse, y_coarse), (fine, y_fine) = runs[4e-5], runs[2e-5]
    assert coarse / fine == pytest.approx(4.0, rel=0.05)  # order 2
    assert fine < 5e-6
    # the h^2 term removed (Richardson): what is left is O(h^4)
    extrapolated = (4 * y_fine - y_coarse) / 3
    exact_end = ref.sol(t_end)
    assert np.linalg.norm(extrapolated - exact_end) < 1e-6 * np.linalg.norm(exact_end)


def test_cubic_spring_as_a_stretching_form_matches_radau():
    plant, h, t_end = Oscillator(eps=5.0), 1e-3, 2.0
    law = FeedbackLaw(a=1.0, b=0.5, force_limit=0.8)  # saturates at the start
    ref = solve_ivp(lambda t, x: plant.rhs(x, law.force(*plant.outputs(x))[0]), (0, t_end),
                    [1.0, 0.0], method="Radau", rtol=1e-9, atol=1e-12)
    solver = ClosedLoopIntegrator(plant, law, h, [1.0, 0.0])
    assert solver.advance(int(round(t_end / h))) is None
    assert abs(solver.y[0] - ref.y[0, -1]) < 1e-5
    assert solver.njev == solver.nlu == 1


# -- stability -----------------------------------------------------------------------

@pytest.mark.parametrize("linear", [True, False])
def test_highest_fd_mode_does_not_grow_at_a_large_step(panel80, linear):
    plant = LinearPart(panel80) if linear else panel80
    values, vectors = np.linalg.eig(panel80.stiffness_operator.toarray())
    top = np.argmax(np.abs(values))
    assert math.sqrt(abs(values[top])) > 2.5e4  # the stiff mode of NOTES.md
    mode = np.real(vectors[:, top])
    state = np.concatenate([1e-3 * mode / np.abs(mode).max(), np.zeros(plant.dof)])
    solver = HeldForceIntegrator(plant, 0.01, state)
    norms = []
    for _ in range(100):
        assert solver.advance(10) is None
        norms.append(np.abs(solver.y[: plant.dof]).max())
    assert max(norms) <= 1.001e-3  # no growth (the trapezoid is A-stable)
    assert solver.nlu <= 2


def test_large_amplitude_at_a_large_step_converges(panel80):
    solver = HeldForceIntegrator(panel80, 0.01, panel80.first_mode_state(1.0))
    assert solver.advance(200) is None
    assert solver.newton_iterations / solver.nsteps < 6


def test_a_failed_attempt_leaves_the_state_for_the_refreshed_retry(panel80):
    # at amplitude 2.5 and h = 0.01 one step outgrows the iteration matrix: the
    # kernel gives up, the Jacobian is refreshed at the step's start, the step retried
    solver = HeldForceIntegrator(panel80, 0.01, panel80.first_mode_state(2.5))
    for _ in range(50):
        before, refreshes = solver.y, solver.njev
        assert solver.step() is None
        if solver.njev > refreshes:
            break
    else:
        pytest.fail("no step needed a refreshed iteration matrix")
    # the retry is the step a solver built fresh at that state takes
    fresh = HeldForceIntegrator(panel80, 0.01, before)
    assert fresh.step() is None and fresh.njev == 1
    np.testing.assert_allclose(solver.y, fresh.y, rtol=0, atol=1e-12 * np.abs(fresh.y).max())
    assert solver.peak_displacement() == pytest.approx(fresh.peak_displacement(), rel=1e-12)


def test_outputs_and_peak_are_those_of_the_state_after_every_call(panel80):
    # the kernel computes them with the step; here they come from y and C directly,
    # for the panel (outputs of w) and the SDOF (its second output is x', a velocity)
    sdof = SdofModel(SdofParameters())
    for plant, state in ((panel80, panel80.first_mode_state(0.3)),
                         (sdof, np.array([0.2, -1.5]))):
        solver = HeldForceIntegrator(plant, 0.002, state, force=0.7)
        n = plant.dof
        for steps in (0, 1, 7):
            assert solver.advance(steps) is None
            y = solver.y
            expected = plant.output_matrix_state() @ y
            assert solver.outputs() == pytest.approx(tuple(expected), rel=1e-12, abs=1e-15)
            assert solver.peak_displacement() == np.abs(y[:n]).max()
        solver.reset(-state)
        assert solver.outputs() == pytest.approx(tuple(plant.output_matrix_state() @ -state))
        assert solver.peak_displacement() == np.abs(state[:n]).max()


@pytest.mark.parametrize("offset", [-4.0, 4.0])
def test_closed_loop_growth_rate_is_the_critical_eigenvalue(panel80, offset):
    a = -467.81 - offset  # either side of the continuous Hopf point (DESIGN.md)
    eigenvalue, vector = critical_eigenvalue(panel80, a)
    assert abs(eigenvalue.imag - 31.7) < 0.5
    state = np.real(vector)
    state *= 1e-6 / abs(panel80.outputs(state)[0])  # tiny: stretching negligible
    h = 0.0005
    solver = ClosedLoopIntegrator(panel80, FeedbackLaw(a=a), h, state)
    y1 = run_outputs(solver, int(2.0 / h))
    peaks = np.flatnonzero((y1[1:-1] > y1[:-2]) & (y1[1:-1] >= y1[2:])) + 1
    rate = np.polyfit(peaks * h, np.log(y1[peaks]), 1)[0]
    assert rate == pytest.approx(eigenvalue.real, abs=2e-4)  # measured: within 2e-5
    assert np.sign(rate) == np.sign(offset)


def test_saturated_closed_loop_stays_within_the_limit(panel80):
    law = FeedbackLaw(a=-600.0, beta=-1e5, force_limit=0.5)
    solver = ClosedLoopIntegrator(panel80, law, 0.0005, panel80.first_mode_state(0.05))
    forces = []
    for _ in range(400):
        assert solver.advance(5) is None
        forces.append(solver.force)
    assert max(abs(f) for f in forces) == pytest.approx(0.5)
    y1, y2 = solver.outputs()
    assert solver.force == pytest.approx(law.force(y1, y2)[0], abs=1e-6)


# -- contract ------------------------------------------------------------------------

def test_status_counters_and_reset(panel80):
    solver = HeldForceIntegrator(panel80, 0.001, panel80.first_mode_state(0.1), t_bound=0.05)
    assert solver.status == "running" and solver.t_old is None
    assert solver.advance(100) is None  # clipped at t_bound
    assert solver.status == "finished" and solver.nsteps == 50
    assert solver.t == pytest.approx(0.05) and solver.t_old == pytest.approx(0.049)
    with pytest.raises(RuntimeError):
        solver.step()
    assert solver.nfev == solver.newton_iterations + 1  # one restart evaluation
    assert solver.nlu == solver.njev == 1
    solver.reset(panel80.zero_state(), t0=1.0)
    assert solver.status == "running" and solver.t == 1.0
    assert solver.step() is None and not solver.y.any()


def test_divergence_fails_cleanly(panel80):
    law = FeedbackLaw(a=-2000.0, beta=-1e7)  # the cubic point force outgrows the stretching
    solver = ClosedLoopIntegrator(panel80, law, 0.001, panel80.first_mode_state(0.3))
    message = solver.advance(5000)
    assert solver.status == "failed" and message == solver.message
    assert message is not None


@pytest.mark.parametrize("kwargs, needle", [
    ({"step": 0.0}, "step must be > 0"),
    ({"step": -1e-3}, "step must be > 0"),
    ({"step": math.nan}, "step must be finite"),
    ({"state0": np.zeros(3)}, "state0 must have shape (158,)"),
    ({"state0": np.full(158, math.nan)}, "state0 must be finite"),
    ({"t_bound": -1.0}, "t_bound must be > t0"),
    ({"force": math.inf}, "force must be finite"),
    ({"newton_tol": 0.0}, "newton_tol must be > 0"),
])
def test_bad_inputs_name_the_argument(panel80, kwargs, needle):
    args = {"step": 0.001, **kwargs}
    with pytest.raises(ParameterError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        HeldForceIntegrator(panel80, **args)


def test_bad_arguments_elsewhere(panel80):
    with pytest.raises(ParameterError, match="plant must be a SecondOrderPlant"):
        HeldForceIntegrator("panel", 0.001)
    with pytest.raises(ParameterError, match="law must be a FeedbackLaw"):
        ClosedLoopIntegrator(panel80, -468.0, 0.001)
    with pytest.raises(ParameterError, match="substeps must be an integer >= 1"):
        discrete_linear_map(panel80, 0.001, 0)
    with pytest.raises(ParameterError, match="QuarticSpring is nonlinear without a stretching"):
        HeldForceIntegrator(QuarticSpring(eps=1.0), 0.001)
    with pytest.raises(ParameterError, match="steps must be an integer >= 0"):
        HeldForceIntegrator(panel80, 0.001).advance(-1)
    with pytest.raises(ParameterError, match="force must be a real number"):
        HeldForceIntegrator(panel80, 0.001).set_force("1")


def test_two_dof_runs_match_solve_ivp():
    """The 2-DOF model (dof 2, smaller than its band) in both integrators vs solve_ivp."""
    from bifmorph_nodes.core.models.two_dof import TwoDofModel

    plant = TwoDofModel()
    state0 = np.array([0.1, -0.05, 0.0, 0.2])
    a_mat, b_vec = plant.state_matrix(), plant.input_matrix()
    law = FeedbackLaw(a=-2.5, b=1.0, beta=-2.0, cubic_output=1)
    step, steps = 1e-3, 5000

    def closed(t, x):
        y = plant.output_matrix_state() @ x
        return a_mat @ x + b_vec * law.requested_force(y[0], y[1])

    solver = ClosedLoopIntegrator(plant, law, step, state0)
    assert solver.advance(steps) is None
    reference = solve_ivp(closed, (0.0, steps * step), state0, method="Radau",
                          rtol=1e-11, atol=1e-13).y[:, -1]
    np.testing.assert_allclose(solver.y, reference, atol=1e-6)

    held = HeldForceIntegrator(plant, step, state0, force=0.3)
    assert held.advance(steps) is None
    reference = solve_ivp(lambda t, x: a_mat @ x + b_vec * 0.3, (0.0, steps * step), state0,
                          method="Radau", rtol=1e-11, atol=1e-13).y[:, -1]
    np.testing.assert_allclose(held.y, reference, atol=1e-6)
