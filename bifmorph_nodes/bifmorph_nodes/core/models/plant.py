"""The interface every plant model implements.

All plants here are second-order systems in a displacement vector ``w`` of
``dof`` entries, written as accelerations::

    w'' = L w + G w' + N(w) + B f,      y = C w

with constant linear operators ``L`` (stiffness, aerodynamic and in-plane
terms, divided by mass) and ``G`` (damping), a nonlinear structural term
``N``, a single scalar actuator force ``f`` entering through ``B``, and two
outputs ``y = (y1, y2)`` read by the sensor (for the panel ``w`` and ``w'``
at ``x_s``; for the 2-DOF system ``x1`` and ``x2``). The first-order state is
``X = [w, w']`` as in Eq. (3) of the paper.

This split is what the integrator exploits: ``L`` and ``G`` are banded (the
finite-difference stencil), and the Jacobian of ``N`` is banded plus a
low-rank correction.
"""
from __future__ import annotations

from abc import ABC

import numpy as np
import scipy.sparse as sp


class SecondOrderPlant(ABC):
    """Abstract plant ``w'' = L w + G w' + N(w) + B f``, outputs ``y = C w``."""

    #: Number of displacement unknowns (the first-order state has twice as many).
    dof: int
    #: Names of the two outputs, for logs and files.
    output_names: tuple[str, str] = ("y1", "y2")

    # Subclasses set ``_stiffness``, ``_damping`` (sparse), ``_input`` and ``_output``
    # (arrays) in ``__init__``; the four properties below only expose them.

    @property
    def stiffness_operator(self) -> sp.spmatrix:
        """``L`` (dof x dof, sparse banded): acceleration per unit displacement."""
        return self._stiffness

    @property
    def damping_operator(self) -> sp.spmatrix:
        """``G`` (dof x dof, sparse banded): acceleration per unit velocity."""
        return self._damping

    @property
    def input_vector(self) -> np.ndarray:
        """``B`` (dof,): acceleration per unit actuator force."""
        return self._input

    @property
    def output_matrix(self) -> np.ndarray:
        """``C`` (2, dof): the two sensor outputs as linear functions of ``w``."""
        return self._output

    def nonlinear_acceleration(self, w: np.ndarray) -> np.ndarray:
        """``N(w)``; zero for a linear structure."""
        return np.zeros_like(w)

    def nonlinear_jacobian(self, w: np.ndarray
                           ) -> tuple[sp.spmatrix | None, np.ndarray, np.ndarray]:
        """Jacobian of ``N`` at ``w`` as ``(banded, u, v)`` meaning ``banded + u v^T``.

        ``banded`` may be None (no banded part); ``u`` and ``v`` are
        (dof, r) arrays with r >= 0 columns.
        """
        empty = np.zeros((self.dof, 0))
        return None, empty, empty

    @property
    def is_linear(self) -> bool:
        """True when ``N`` is identically zero."""
        return True

    def stretching_form(self) -> tuple[float, sp.spmatrix, sp.spmatrix] | None:
        """``(k, Q, T)`` when ``N(w) = k (w^T Q w) T w`` with banded ``Q``, ``T``, else None.

        The von Karman stretching structure (a single cubic spring is one too:
        ``Q = T = e_i e_i^T``); the integrator's compiled kernel evaluates ``N``
        through it, and refuses a nonlinear plant that returns None.
        """
        return None

    # -- derived quantities, shared by every plant ---------------------------------

    def state_matrix(self) -> np.ndarray:
        """Dense first-order matrix ``A`` of Eq. (3) for ``X = [w, w']``."""
        n = self.dof
        a = np.zeros((2 * n, 2 * n))
        a[:n, n:] = np.eye(n)
        a[n:, :n] = self.stiffness_operator.toarray()
        a[n:, n:] = self.damping_operator.toarray()
        return a

    def input_matrix(self) -> np.ndarray:
        """First-order input column ``[0, B]`` (2 dof,)."""
        return np.concatenate([np.zeros(self.dof), self.input_vector])

    def output_matrix_state(self) -> np.ndarray:
        """Outputs as functions of the first-order state: ``[C, 0]`` (2, 2 dof)."""
        return np.hstack([self.output_matrix, np.zeros((2, self.dof))])

    def outputs(self, state: np.ndarray) -> np.ndarray:
        """Sensor outputs ``(y1, y2)`` for a first-order state ``[w, w']``."""
        return self.output_matrix @ state[: self.dof]

    def rhs(self, state: np.ndarray, force: float) -> np.ndarray:
        """First-order right-hand side ``X' = F(X, f)`` (for reference solvers)."""
        n = self.dof
        w, v = state[:n], state[n:]
        acc = (self.stiffness_operator @ w + self.damping_operator @ v
               + self.nonlinear_acceleration(w) + self.input_vector * force)
        return np.concatenate([v, acc])

    def zero_state(self) -> np.ndarray:
        """The fixed point at the origin, ``X = 0``."""
        return np.zeros(2 * self.dof)
