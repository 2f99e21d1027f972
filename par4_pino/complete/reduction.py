r"""A closed chain in actuated coordinates, from the tree functions: symbolic and exact.

A tree model closed by k 3-D point constraints (Jacobian K, drift γ; K v = 0, K a + γ = 0),
m of its velocity coordinates actuated. With K = [K_a K_p], v = S θ̇ and a = S θ̈ + s, and
the closure forces drop out (K S = 0):

.. math::
    τ = S^T \mathrm{rnea}(q, v, S\ddotθ + s),\qquad M_{red} = S^T M S.

No approximation is made. :class:`PassiveSolver` eliminates a passive coordinate that moves
one closure point only inside that closure's rows, leaving a dense system on the shared
coordinates (8×8 instead of 24×24 for this robot). The derivation and the cost:
docs/theory.md, §The reduction to actuated coordinates (Module notes:
``par4_pino.complete.reduction``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca

from ..errors import InvalidInputError
from .generator import TreeFunctions

__all__ = ["ClosedChain", "PassiveSolver", "ReducedDynamics", "reduce_closed_chain"]

#: Rows of one closure (a 3-D point).
_ROWS = 3


class PassiveSolver:
    r"""Solve K_p x = y (SX) by eliminating each closure's own coordinates first.

    Columns of K_p whose structural nonzeros lie in one closure's rows only are that closure's
    *local* coordinates; the others are *shared*. A closure with two local columns A = [a₁ a₂]
    (a universal joint) is reduced by a Gram–Schmidt QR, A = [q₁ q₂] R: its local unknowns are
    R⁻¹[q₁ q₂]ᵀ(y_c − B_c z) and it leaves one equation nᵀB_c z = nᵀy_c on the shared unknowns
    z, n = q₁ × q₂ (the closure's constraint direction, e.g. along a rod). A closure with three
    local columns is solved for them (3×3); a closure with none, one or more than three keeps
    its three rows for the shared system. The shared system is solved densely (square) or by
    its normal equations when it has more rows than unknowns (redundant closures, e.g. a
    planar loop closed by a 3-D point). All of it is SX: the result is an expression.

    Args:
        Kp: the passive columns of the closure Jacobian, (3k, n_p), rows closure-major.

    Raises:
        ValueError: the closures cannot determine the passive coordinates (a structurally zero
            column, or fewer equations than shared unknowns).
    """

    def __init__(self, Kp: ca.SX):
        rows, cols = Kp.shape
        if rows % _ROWS:
            raise InvalidInputError(f"K_p has {rows} rows, not a multiple of {_ROWS}")
        sp = Kp.sparsity()
        colind, row = sp.colind(), sp.row()
        touched = [{row[i] // _ROWS for i in range(colind[c], colind[c + 1])} for c in range(cols)]
        empty = [c for c in range(cols) if not touched[c]]
        if empty:
            raise InvalidInputError(
                f"passive columns {empty} of K_p are structurally zero: no closure moves them"
            )
        n_groups = rows // _ROWS
        local = {g: [c for c in range(cols) if touched[c] == {g}] for g in range(n_groups)}
        local = {g: cs for g, cs in local.items() if len(cs) in (2, 3)}
        eliminated = {c for cs in local.values() for c in cs}
        self.shared = [c for c in range(cols) if c not in eliminated]
        self.local = local
        self.n_cols = cols
        self._Kp = Kp
        eq_rows = []  # the shared system's rows, and how to form its right-hand sides
        self._back = []  # (group, local cols, factor)
        for g in range(n_groups):
            R = list(range(_ROWS * g, _ROWS * g + _ROWS))
            Bg = Kp[R, self.shared]
            cs = local.get(g)
            if cs is None:
                eq_rows.append((Bg, ("rows", R)))
            elif len(cs) == 3:
                self._back.append((g, cs, ("square", Kp[R, cs])))
            else:
                a1, a2 = Kp[R, cs[0]], Kp[R, cs[1]]
                n1 = ca.norm_2(a1)
                q1 = a1 / n1
                r12 = ca.dot(q1, a2)
                w = a2 - r12 * q1
                n2 = ca.norm_2(w)
                q2 = w / n2
                normal = ca.cross(q1, q2)
                eq_rows.append((normal.T @ Bg, ("normal", R, normal)))
                self._back.append((g, cs, ("qr", q1, q2, n1, r12, n2)))
        self._eq = eq_rows
        n_eq = sum(int(b.size1()) for b, _ in eq_rows)
        n_sh = len(self.shared)
        if n_sh and n_eq < n_sh:
            raise InvalidInputError(
                f"the closures leave {n_eq} equations for {n_sh} shared passive coordinates "
                f"(columns {self.shared}): the passive coordinates are not determined"
            )
        self._C = ca.vertcat(*[b for b, _ in eq_rows]) if eq_rows else ca.SX(0, n_sh)
        self._square = n_eq == n_sh

    def solve(self, Y: ca.SX) -> ca.SX:
        """x with K_p x = Y (Y: (3k, r)); exact when the system is consistent."""
        Y = ca.SX(Y)
        r = Y.size2()
        X = ca.SX(self.n_cols, r)
        z = ca.SX(0, r)
        if self.shared:
            rhs = []
            for _, how in self._eq:
                if how[0] == "rows":
                    rhs.append(Y[how[1], :])
                else:
                    rhs.append(how[2].T @ Y[how[1], :])
            D = ca.vertcat(*rhs)
            C = self._C
            z = ca.solve(C, D) if self._square else ca.solve(C.T @ C, C.T @ D)
            X[self.shared, :] = z
        for g, cs, fac in self._back:
            R = list(range(_ROWS * g, _ROWS * g + _ROWS))
            res = Y[R, :]
            if self.shared:
                res = res - self._Kp[R, self.shared] @ z
            if fac[0] == "square":
                xl = ca.solve(fac[1], res)
            else:
                _, q1, q2, n1, r12, n2 = fac
                y2 = (q2.T @ res) / n2
                y1 = (q1.T @ res - r12 * y2) / n1
                xl = ca.vertcat(y1, y2)
            X[cs, :] = xl
        return X


@dataclass(frozen=True, eq=False)
class ReducedDynamics:
    """The closed chain's dynamics in actuated coordinates at one symbolic state.

    Attributes:
        tree: the tree functions.
        q: configuration (nq), at which the loops must be closed.
        dtheta: actuated rates θ̇ (m).
        S: velocity map (nv, m), v = S θ̇.
        v: tree velocity S θ̇ (nv).
        s: bias acceleration (nv): every admissible acceleration is a = S θ̈ + s.
    """

    tree: TreeFunctions = field(repr=False)
    q: ca.SX
    dtheta: ca.SX
    S: ca.SX
    v: ca.SX
    s: ca.SX

    def acceleration(self, ddtheta: ca.SX) -> ca.SX:
        """Tree acceleration a = S θ̈ + s (nv)."""
        return self.S @ ddtheta + self.s

    def inverse_dynamics(self, ddtheta: ca.SX) -> ca.SX:
        """τ = Sᵀ rnea(q, v, S θ̈ + s) (m): one RNEA, no mass matrix."""
        return self.S.T @ self.tree.rnea(self.q, self.v, self.acceleration(ddtheta))

    def regressor(self, ddtheta: ca.SX) -> ca.SX:
        """Y = Sᵀ Y_tree(q, v, S θ̈ + s) (m × 10(njoints−1)): τ = Y π, linear in the tree's
        inertial parameters π (Pinocchio's ``toDynamicParameters`` of every joint's body, in
        joint order); the closure forces drop out as in :meth:`inverse_dynamics`."""
        return self.S.T @ self.tree.regressor(self.q, self.v, self.acceleration(ddtheta))

    @cached_property
    def mass_matrix(self) -> ca.SX:
        """M_red = SᵀMS (m×m), from m RNEA columns M S e_j = rnea(q, 0, S e_j) − g(q).

        Measured on the four-limb robot: 2.5k instructions against 4.1k through ``crba``
        (which forms the whole nv×nv M).
        """
        zero = ca.DM.zeros(self.tree.nv)
        g = self.tree.gravity(self.q)
        cols = [self.tree.rnea(self.q, zero, self.S[:, j]) - g for j in range(self.S.size2())]
        MS = ca.horzcat(*cols)
        M = self.S.T @ MS
        return 0.5 * (M + M.T)  # symmetric to the last bit

    @cached_property
    def bias(self) -> ca.SX:
        """h_red = Sᵀ rnea(q, v, s) (m): velocity-product and gravity torques."""
        return self.S.T @ self.tree.rnea(self.q, self.v, self.s)

    @cached_property
    def gravity(self) -> ca.SX:
        """G_red = Sᵀ g(q) (m)."""
        return self.S.T @ self.tree.gravity(self.q)

    @cached_property
    def coriolis_dtheta(self) -> ca.SX:
        """h_red − G_red = Sᵀ(rnea(q, v, s) − g(q)) (m): the velocity-product torques."""
        return self.S.T @ (self.tree.rnea(self.q, self.v, self.s) - self.tree.gravity(self.q))

    def forward_dynamics(self, tau: ca.SX) -> ca.SX:
        """θ̈ = M_red⁻¹(τ − h_red) (m)."""
        return ca.solve(self.mass_matrix, tau - self.bias)

    def kinetic_energy(self) -> ca.SX:
        """T = ½ vᵀ M v [J] from the tree (an oracle for M_red: T = ½ θ̇ᵀ M_red θ̇)."""
        return self.tree.energy(self.q, self.v)[0]

    def potential_energy(self) -> ca.SX:
        """V(q) [J] from the tree."""
        return self.tree.energy(self.q, self.v)[1]


class ClosedChain:
    """A tree closed by 3-D point closures, with its actuated velocity coordinates.

    Args:
        tree: tree functions generated with every closure frame among their frames.
        pairs: (frame1, frame2) per closure: the points that coincide.
        actuated: velocity indices of the actuated coordinates, in θ order.

    Attributes:
        tree, pairs, actuated: as given; passive: the other velocity indices, tree order.

    Raises:
        KeyError: a closure frame is not among the tree's frames.
        ValueError: bad or repeated actuated indices.
    """

    def __init__(
        self, tree: TreeFunctions, pairs: Sequence[tuple[str, str]], actuated: Sequence[int]
    ):
        self.tree = tree
        self.pairs = tuple((str(a), str(b)) for a, b in pairs)
        if not self.pairs:
            raise InvalidInputError("a closed chain needs at least one closure pair")
        self._cols = [(tree.frame_column(a), tree.frame_column(b)) for a, b in self.pairs]
        act = [int(i) for i in actuated]
        if len(set(act)) != len(act) or not all(0 <= i < tree.nv for i in act) or not act:
            raise InvalidInputError(
                f"actuated must be distinct indices in [0, {tree.nv}), got {act}"
            )
        self.actuated = tuple(act)
        self.passive = tuple(i for i in range(tree.nv) if i not in set(act))

    @property
    def n_rows(self) -> int:
        """Number of closure rows (3 per closure)."""
        return _ROWS * len(self.pairs)

    def closure_kinematics(self, q: ca.SX, v: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """(r, K, γ): residuals p₁ − p₂ (3k) [m], Jacobian K (3k, nv), drift γ (3k)."""
        p, J, gam = self.tree.frame_kinematics(q, v)
        r, K, g = [], [], []
        for c1, c2 in self._cols:
            r.append(p[:, c1] - p[:, c2])
            K.append(J[_ROWS * c1 : _ROWS * c1 + _ROWS, :] - J[_ROWS * c2 : _ROWS * c2 + _ROWS, :])
            g.append(gam[:, c1] - gam[:, c2])
        return ca.vertcat(*r), ca.vertcat(*K), ca.vertcat(*g)

    def _split(self, q: ca.SX) -> tuple[ca.SX, PassiveSolver]:
        _, K, _ = self.closure_kinematics(q, ca.DM.zeros(self.tree.nv))
        return K[:, list(self.actuated)], PassiveSolver(K[:, list(self.passive)])

    def _embed(self, actuated_rows: ca.SX, passive_rows: ca.SX) -> ca.SX:
        out = ca.SX(self.tree.nv, passive_rows.size2())
        out[list(self.actuated), :] = actuated_rows
        out[list(self.passive), :] = passive_rows
        return out

    def velocity_map(self, q: ca.SX) -> ca.SX:
        """S = P[I; −K_p⁻¹K_a] (nv, m) at q."""
        Ka, solver = self._split(q)
        return self._embed(ca.DM.eye(len(self.actuated)), solver.solve(-Ka))

    def bias_acceleration(self, q: ca.SX, v: ca.SX) -> ca.SX:
        """s = P[0; −K_p⁻¹γ(q, v)] (nv): the admissible acceleration at θ̈ = 0."""
        _, solver = self._split(q)
        _, _, gam = self.closure_kinematics(q, v)
        return self._embed(ca.DM.zeros(len(self.actuated), 1), solver.solve(-gam))

    def reduce(
        self, q: ca.SX, dtheta: ca.SX, *, S: ca.SX | None = None, s: ca.SX | None = None
    ) -> ReducedDynamics:
        """The reduced dynamics at (q, θ̇), q closed.

        Args:
            q: configuration expression (nq).
            dtheta: actuated rates (m).
            S: the velocity map if known another way (e.g. the tangent of an analytic
                assembly); else from the closures.
            s: the bias acceleration if known another way; else from the closures' drift.
        """
        q, dtheta = ca.SX(q), ca.SX(dtheta)
        if q.shape != (self.tree.nq, 1) or dtheta.shape != (len(self.actuated), 1):
            raise InvalidInputError(
                f"q must be ({self.tree.nq}, 1) and dtheta ({len(self.actuated)}, 1), "
                f"got {q.shape} and {dtheta.shape}"
            )
        if S is None:
            S = self.velocity_map(q)
        v = S @ dtheta
        if s is None:
            s = self.bias_acceleration(q, v)
        return ReducedDynamics(tree=self.tree, q=q, dtheta=dtheta, S=ca.SX(S), v=v, s=ca.SX(s))


def reduce_closed_chain(
    tree: TreeFunctions,
    pairs: Sequence[tuple[str, str]],
    actuated: Sequence[int],
    q: ca.SX,
    dtheta: ca.SX,
    *,
    S: ca.SX | None = None,
    s: ca.SX | None = None,
) -> ReducedDynamics:
    """Shorthand for ``ClosedChain(tree, pairs, actuated).reduce(q, dtheta, S=S, s=s)``."""
    return ClosedChain(tree, pairs, actuated).reduce(q, dtheta, S=S, s=s)
