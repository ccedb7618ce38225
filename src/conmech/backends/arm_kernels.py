"""The eta-chart of an arm whose tool slides on an object (Example 3 on an arm), as kernels.

With the arm's LOCAL frame Jacobian ``J_a`` (``V = J_a qdot``) and spatial acceleration ``a``
(``qdd = 0``), and the contact chart's ``J_eta``, ``Jdot eta'`` (the placeholder ``chart_eval``,
bound by :meth:`conmech.compile.Kernel.specialize` to the contact chart's ``eval_kernel()``:
:class:`conmech.contact.charts.FingerOnSphereChart` or, for any two surfaces,
:class:`conmech.contact.charts.SurfaceContactChart`)::

    dq/deta = J_a^{-1} J_eta,     (dq/deta)' eta' = J_a^{-1} (Jdot_eta eta' - a)

``cond(J_a)`` (from a one-sided Jacobi SVD of ``J_a``, no Gram matrix) goes to ``info[0]``; status 5 when it
reaches ``cond_max`` (an arm singularity), else the contact chart's status.

A sphere whose centre moves (world; Remark 2: :func:`conmech._jit.tree.sphere_trajectory`, a
constant velocity with a harmonic sway) enters through its velocity ``ub = R^T cdot`` and
acceleration ``R^T cddot``: the contact chart reads the tool's twist relative to the sphere,
``V - (ub, 0)``, and the body velocity's rate ``(-w x ub + R^T cddot, 0)`` joins
``Jdot_eta eta'``, since ``V = J_eta eta' + (ub, 0)``. A sphere that also
spins at ``Omega`` about the world z axis through its centre carries its material coordinates
along: the contact chart's longitude ``v_o`` (``c = (rho cos u cos v, -rho cos u sin v, rho sin u)``,
decreasing with the azimuth) of a material point grows by ``Omega t`` in the world's, so the chart
reports ``eta_1 + Omega t`` and ``eta_1' + Omega``; latitude, the tool's coordinates and the angle
``psi`` (between frames that turn together) are unchanged, and so are ``J`` and ``Jdot eta'``
(``eta'' `` is the same in both). The spin does not change the constraint (the sphere's shape).

The compiled charts' parameters are ``cp = (cond_max, nc, the contact chart's parameters (nc),
frame block (14), u (3), c0 (3), amplitude (3), omega (3), phase (3), Omega, t[, packed tree])``:
for a translating sphere (``u`` or ``amplitude`` not zero) the kernels write its centre at the
sample's time into the contact chart's parameters (their first three entries,
:class:`~conmech.contact.charts.FingerOnSphereChart`'s centre) before the evaluation; the
controller writes ``t`` (:attr:`ArmContactChart.kernel_time_slot
<conmech.backends.arm_chart.ArmContactChart.kernel_time_slot>`).
"""

from __future__ import annotations

import numpy as np

from .._jit.tree import frame_terms, sphere_trajectory, terms_and_workspace, tree_frame
from ..compile import kernel
from ..linalg import lu_solve, svd_jacobi

__all__ = ["arm_chart_eval", "arm_tree_chart_eval", "arm_tree_chart", "arm_tree_model_and_chart", "ARM_SINGULAR",
           "MOTION"]

ARM_SINGULAR = 5
#: Floats between the contact chart's parameters and the packed tree in ``cp``: the frame block
#: (14), the sphere's trajectory (velocity, centre, sway amplitude, omega, phase: 3 each), its spin
#: (1) and the time (1).
MOTION = 31


@kernel
def chart_eval(R, p, V, ccp, eta, etad, J, jd):
    """Placeholder: the contact chart's kernel ``(pose, body twist, its parameters ccp) -> eta, eta',
    J, Jdot eta'`` (``specialize(chart_eval=...)``; the contact chart's ``eval_kernel()``)."""
    raise NotImplementedError("bind with specialize(chart_eval=...)")


@kernel(error_model="numpy")
def arm_chart_eval(R, p, Ja, a, qd, u, ua, spin, t, ccp, cond_max, eta, etad, Jq, jdq, info):
    """The eta-chart at a state from the frame's kinematics (see the module notes); ``u`` and ``ua``
    (3,) the object's velocity and acceleration in the world (zeros: a fixed object), ``spin`` its
    rate about the world z axis through its centre [rad/s] at time ``t`` (the material longitude),
    ``ccp`` the contact chart's parameters."""
    n = Ja.shape[1]
    U, sv, Vs = np.empty((6, n)), np.empty(n), np.empty((n, n))
    if svd_jacobi(Ja, U, sv, Vs) < 0:  # cond(J_a) = s_max / s_min, without forming J_a^T J_a
        info[0] = np.inf  # no convergence (non-finite J_a): treated as singular
        return 5
    info[0] = sv[0] / sv[n - 1] if sv[n - 1] > 0 else np.inf
    if not info[0] < cond_max:
        return 5
    V = Ja @ qd
    ub = R.T @ u
    Vrel = V.copy()
    for i in range(3):
        Vrel[i] -= ub[i]
    J = np.empty((6, 5))
    jd = np.empty(6)
    st = chart_eval(R, p, Vrel, ccp, eta, etad, J, jd)
    if st != 0:
        return st
    eta[1] += spin * t  # the longitude of the material point: the sphere turned by spin t
    etad[1] += spin
    wxub = np.array([V[4] * ub[2] - V[5] * ub[1], V[5] * ub[0] - V[3] * ub[2], V[3] * ub[1] - V[4] * ub[0]])
    ab = R.T @ ua
    rhs = np.empty((6, 6))
    for i in range(6):
        for c in range(5):
            rhs[i, c] = J[i, c]
        rhs[i, 5] = jd[i] - a[i] - (wxub[i] - ab[i] if i < 3 else 0.0)
    Jc = np.empty((6, 6))
    for i in range(6):
        for c in range(6):
            Jc[i, c] = Ja[i, c]
    if not lu_solve(Jc, rhs):
        return 5
    for i in range(6):
        for c in range(5):
            Jq[i, c] = rhs[i, c]
        jdq[i] = rhs[i, 5]
    return 0


@kernel(error_model="numpy")
def arm_tree_chart_eval(q, qd, ptree, fr, u, ua, spin, t, ccp, cond_max, eta, etad, Jq, jdq, info):
    """arm_chart_eval with the frame kinematics from conmech's tree kernels (one call); ``u`` and
    ``ua`` (3,) the object's velocity and acceleration (zeros: a fixed object), ``spin`` its rate
    about the world z axis at ``t``."""
    R = np.empty((3, 3))
    p = np.empty(3)
    Ja = np.empty((6, q.shape[0]))
    vf = np.empty(6)
    af = np.empty(6)
    tree_frame(q, qd, ptree, fr, R, p, Ja, vf, af)
    return arm_chart_eval(R, p, Ja, af, qd, u, ua, spin, t, ccp, cond_max, eta, etad, Jq, jdq, info)


@kernel(inline="always")
def _sphere_at_time(cp, nc, cd, cdd):
    """For a translating sphere (``u`` or the sway's ``amplitude`` not zero in ``cp``, see the
    module notes): its centre at the time ``cp[nc + 32]`` into the contact chart's parameters
    ``cp[2:5]``, and its velocity ``cd`` and acceleration ``cdd`` (3,) (zeros otherwise)."""
    m = nc + 16
    moving = False
    for i in range(3):
        cd[i] = 0.0
        cdd[i] = 0.0
        if cp[m + i] != 0.0 or cp[m + 6 + i] != 0.0:
            moving = True
    if moving:
        c = np.empty(3)
        sphere_trajectory(cp[m + 3:m + 6], cp[m:m + 3], cp[m + 6:m + 9], cp[m + 9:m + 12], cp[m + 12:m + 15],
                          cp[m + 16], c, cd, cdd)
        for i in range(3):
            cp[2 + i] = c[i]


@kernel(error_model="numpy")
def arm_tree_chart(q, v, cp, phi, phidot, J, jd):
    """:func:`arm_tree_chart_eval` in the chart-kernel form ``(q, v, params) -> phi, phidot, J, jd``
    of :func:`conmech.control.laws.chart_kernel`; ``cp`` as in the module notes, with the packed
    tree after the time."""
    info = np.empty(1)
    nc = int(cp[1])
    u, ua = np.empty(3), np.empty(3)
    _sphere_at_time(cp, nc, u, ua)
    return arm_tree_chart_eval(q, v, cp[nc + 2 + MOTION:], cp[nc + 2:nc + 16], u, ua, cp[nc + 31], cp[nc + 32],
                               cp[2:nc + 2], cp[0], phi, phidot, J, jd, info)


@kernel(error_model="numpy")
def arm_tree_model_and_chart(q, v, mp, cp, M, C, N, A, b, phi, phidot, J, jd):
    """The model terms (``C`` holds ``h = C + N``, ``N`` zero) and the eta-chart from one forward
    pass of the packed tree ``mp`` (:func:`conmech.control.laws.model_and_chart`); ``cp`` as in
    the module notes, without the tree (a moving sphere's time is also the model's, in ``mp``)."""
    WR, WV, WT, Ja, W6 = terms_and_workspace(q, v, mp, M, C, N, A, b)
    R = WT[8:11]
    t = WT[11]
    vf = W6[0]
    af = W6[1]
    nc = int(cp[1])
    u, ua = np.empty(3), np.empty(3)
    _sphere_at_time(cp, nc, u, ua)
    frame_terms(mp, cp[nc + 2:nc + 16], 0, WR[0], WV[0], WV[2], WV[3], WV[4], WV[5], R, t, Ja, vf, af, WT)
    info = np.empty(1)
    return arm_chart_eval(R, t, Ja, af, v, u, ua, cp[nc + 31], cp[nc + 32], cp[2:nc + 2], cp[0], phi, phidot, J, jd,
                          info)
