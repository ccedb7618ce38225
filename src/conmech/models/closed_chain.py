"""Closed-chain mechanisms: planar serial chains whose end points are tied by loop closure.

Each chain is a planar serial arm of revolute joints from a fixed base; joint angles are
relative (link i's absolute angle is ``theta_1 + ... + theta_i``). The configuration is
the stack of every chain's angles, so the mass matrix is block diagonal, one block per
chain (Example 5). Loop closure ties the end points: with ``loops="star"`` the end of
every chain equals the end of chain 0 (``2 (c - 1)`` holonomic rows for c chains, the
paper's eq. 35 for three chains); ``loops`` may also list pairs ``(i, j)``, which can make
rows dependent — that is detected by rank (see :meth:`ClosedChainMechanism.independent_rows`).

The end-point chart (:func:`endpoint_chart`) needs two-link chains: each chain's inverse
kinematics in closed form with a declared elbow branch.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import sympy as sp

from ..dynamics.chart import SymbolicChart
from ..dynamics.symbolic import SymbolicSystem
from ..errors import ShapeError

__all__ = ["PlanarChain", "ClosedChainMechanism", "endpoint_chart"]


@dataclass(frozen=True)
class PlanarChain:
    """One planar serial chain.

    Parameters
    ----------
    base : (float, float)
        Position of the first joint [m].
    lengths : sequence of float
        Link lengths [m].
    masses : sequence of float
        Link masses [kg].
    com : sequence of float, optional
        Distance of each link's centre of mass from its proximal joint (default l/2).
    inertias : sequence of float, optional
        Each link's inertia about its centre of mass [kg m^2] (default m l^2 / 12).
    actuated : sequence of bool
        Which joints carry a motor.
    name : str
        Label, e.g. "A".
    """

    base: tuple[float, float]
    lengths: tuple[float, ...]
    masses: tuple[float, ...]
    actuated: tuple[bool, ...]
    com: tuple[float, ...] | None = None
    inertias: tuple[float, ...] | None = None
    name: str = ""

    def __post_init__(self):
        nl = len(self.lengths)
        for attr in ("masses", "actuated") + (("com",) if self.com is not None else ()) + \
                (("inertias",) if self.inertias is not None else ()):
            if len(getattr(self, attr)) != nl:
                raise ShapeError(f"chain {self.name!r}: {attr} has {len(getattr(self, attr))} entries, "
                                 f"lengths has {nl}")
        if any(m <= 0 for m in self.masses) or any(length <= 0 for length in self.lengths):
            raise ValueError(f"chain {self.name!r}: link lengths and masses must be positive")

    @property
    def n_joints(self) -> int:
        return len(self.lengths)


def _chain_kinematics(chain: PlanarChain, th: Sequence[sp.Symbol], thd: Sequence[sp.Symbol]):
    """End point, kinetic and potential energy (per unit g) of one chain, symbolically."""
    x, y = sp.Float(chain.base[0]), sp.Float(chain.base[1])
    ang, angd = sp.Integer(0), sp.Integer(0)
    T, Vg = sp.Integer(0), sp.Integer(0)
    com = chain.com or tuple(0.5 * length for length in chain.lengths)
    inertia = chain.inertias or tuple(m * length**2 / 12 for m, length in zip(chain.masses, chain.lengths))
    for i, (length, m) in enumerate(zip(chain.lengths, chain.masses)):
        ang = ang + th[i]
        angd = angd + thd[i]
        cx, cy = x + com[i] * sp.cos(ang), y + com[i] * sp.sin(ang)
        # centre-of-mass velocity by the chain rule
        vx = sum(sp.diff(cx, t) * td for t, td in zip(th, thd))
        vy = sum(sp.diff(cy, t) * td for t, td in zip(th, thd))
        T += sp.Rational(1, 2) * m * (vx**2 + vy**2) + sp.Rational(1, 2) * inertia[i] * angd**2
        Vg += m * cy
        x, y = x + length * sp.cos(ang), y + length * sp.sin(ang)
    return (x, y), T, Vg


class ClosedChainMechanism(SymbolicSystem):
    """A mechanism of planar serial chains joined at their end points (holonomic closure).

    Parameters
    ----------
    chains : sequence of PlanarChain
    loops : "star" or sequence of (int, int)
        Closure pairs; "star" ties every chain's end to chain 0's.
    gravity : float
        Gravity along -y [m/s^2] (0 for a horizontal mechanism).
    name : str
        A label.

    Attributes
    ----------
    actuated : ndarray of bool (n,)
        Actuated joints.
    chain_slices : list of slice
        Each chain's coordinates in q.
    closure_pairs : list of (int, int)
    """

    #: The loop-closure rows are differences of the chains' end points [m], so the multipliers are
    #: forces [N] at the end point (``lambda_from_newtons`` is the identity).
    constraint_rows_in_newtons = True

    def __init__(self, chains: Sequence[PlanarChain], *, loops="star", gravity: float = 0.0,
                 name: str = "closed chain"):
        if len(chains) < 2:
            raise ValueError("a closed chain needs at least two chains")
        self.chains = tuple(chains)
        q, v, slices = [], [], []
        for ci, ch in enumerate(self.chains):
            lab = ch.name or str(ci)
            start = len(q)
            q += [sp.Symbol(f"theta_{lab}{j + 1}", real=True) for j in range(ch.n_joints)]
            v += [sp.Symbol(f"theta_{lab}{j + 1}_dot", real=True) for j in range(ch.n_joints)]
            slices.append(slice(start, len(q)))
        self.chain_slices = slices
        ends, T, V = [], sp.Integer(0), sp.Integer(0)
        for ch, sl in zip(self.chains, slices):
            e, Ti, Vi = _chain_kinematics(ch, q[sl], v[sl])
            ends.append(e)
            T += Ti
            V += gravity * Vi
        self.end_sym = ends
        if loops == "star":
            pairs = [(0, i) for i in range(1, len(chains))]
        else:
            pairs = [tuple(p) for p in loops]
            for i, j in pairs:
                if not (0 <= i < len(chains) and 0 <= j < len(chains)) or i == j:
                    raise ValueError(f"loop pair {(i, j)} must name two different chains of {len(chains)}")
        self.closure_pairs = pairs
        H = []
        for i, j in pairs:
            H += [ends[i][0] - ends[j][0], ends[i][1] - ends[j][1]]
        super().__init__(q, v, kinetic=T, potential=V, holonomic=H, name=name)
        self.actuated = np.array([a for ch in self.chains for a in ch.actuated], dtype=bool)
        from ..dynamics._codegen import Vec, lambdify

        self._ends = lambdify((self.q_sym, self.param_sym), Vec(sp.Matrix([c for e in ends for c in e])), "ends")

    def end_points(self, q) -> np.ndarray:
        """End point of every chain, shape (chains, 2)."""
        return self._ends(np.asarray(q, float), self._p).reshape(-1, 2)

    def joint_points(self, q) -> list[np.ndarray]:
        """The joints of every chain, base first and end point last: a list of (n_joints + 1, 2)
        [m] (planar forward kinematics, angles relative to the previous link)."""
        q = np.asarray(q, float)
        out = []
        for ch, sl in zip(self.chains, self.chain_slices):
            P = [np.array(ch.base, float)]
            ang = 0.0
            for length, th in zip(ch.lengths, q[sl]):
                ang += th
                P.append(P[-1] + length * np.array([np.cos(ang), np.sin(ang)]))
            out.append(np.array(P))
        return out

    def independent_rows(self, q, rank_tol: float | None = None) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """Split the closure rows at ``q`` into an independent subset and the dependent rest.

        Uses the column-pivoted QR of ``A(q)^T`` with the same rank tolerance as
        :func:`conmech.linalg.constraint_rank`.

        Returns
        -------
        kept, dropped : tuple of int
        """
        A = self.constraint_jacobian(q)
        sv = np.linalg.svd(A, compute_uv=False)
        tol = rank_tol if rank_tol is not None else max(A.shape) * np.finfo(float).eps * sv[0]
        r = int(np.sum(sv > tol))
        _, _, piv = sla.qr(A.T, mode="economic", pivoting=True)
        return tuple(sorted(int(i) for i in piv[:r])), tuple(sorted(int(i) for i in piv[r:]))


def endpoint_chart(mech: ClosedChainMechanism, branches: Sequence[int], margin: float = 0.02,
                   name: str = "end-point chart") -> SymbolicChart:
    """The chart ``phi = (x, y)`` (the common end point) with per-chain elbow branches.

    For each two-link chain with base b and lengths l1, l2, with ``d = (x, y) - b``::

        c2 = (|d|^2 - l1^2 - l2^2) / (2 l1 l2),   theta2 = s acos(c2),
        theta1 = atan2(d_y, d_x) - atan2(l2 sin theta2, l1 + l2 cos theta2)

    with the declared branch ``s = +1`` or ``-1``. The domain is ``|c2| < 1 - margin`` for
    every chain (away from the workspace boundary and the inner circle, where the branches
    meet and J is singular); the inverse map (forward kinematics of chain 0) is valid on
    ``s sin(theta2) > 0`` for every chain (the configuration is on the declared branch).
    """
    if len(branches) != len(mech.chains) or any(s not in (-1, 1) for s in branches):
        raise ValueError(f"branches must give +1 or -1 for each of the {len(mech.chains)} chains, got {branches}")
    for ch in mech.chains:
        if ch.n_joints != 2:
            raise ValueError(f"the end-point chart needs two-link chains; chain {ch.name!r} has {ch.n_joints} joints")
    x, y = sp.symbols("x y", real=True)
    psi, domain, inv_domain = [], [], []
    for ch, s, sl in zip(mech.chains, branches, mech.chain_slices):
        l1, l2 = (sp.Float(v) for v in ch.lengths)
        dx, dy = x - ch.base[0], y - ch.base[1]
        c2 = (dx**2 + dy**2 - l1**2 - l2**2) / (2 * l1 * l2)
        th2 = s * sp.acos(c2)
        th1 = sp.atan2(dy, dx) - sp.atan2(l2 * sp.sin(th2), l1 + l2 * sp.cos(th2))
        psi += [th1, th2]
        domain += [c2 < 1 - margin, c2 > -1 + margin]
        inv_domain.append(s * sp.sin(mech.q_sym[sl][1]) > 0)
    fk = mech.end_sym[0]
    return SymbolicChart([x, y], psi, domain=domain, q=mech.q_sym, inverse=list(fk), inverse_domain=inv_domain,
                         name=name)
