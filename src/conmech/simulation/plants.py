"""Plants the sampled-data loop drives: conmech's own systems and external engines.

A :class:`Plant` is what :func:`conmech.simulate` steps: ``start(q0, v0)``, then at every
sample ``sample(t, tau_prev)`` (the state, and the constraint force under the torque held from
the previous period, for the sensor) and ``apply(t, tau, advance)`` (the multipliers under the
new torque, and, unless it is the last sample, one control period of integration).

- :class:`SystemPlant` integrates a :class:`~conmech.ConstrainedSystem` with a registered
  :class:`Integrator` and :class:`~conmech.simulation.Stabilization`. A system that offers a
  compiled model (``plant_model()``) runs :mod:`conmech.simulation.kernels` — the whole RK4
  period in one compiled call; any other system (or a user stabilization) runs the Python
  form of the same kernels, bound to its own methods (:meth:`conmech.compile.Kernel.bind`);
  other integrators get eq. 4 from the same stage kernel.
- :class:`EngineAdapter` wraps an :class:`EnginePlant` (e.g. MuJoCo).

Each plant holds its own workspace (a data object): two plants never share one.
"""

from __future__ import annotations

from contextlib import contextmanager, nullcontext
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np
from scipy.integrate import solve_ivp

from ..compile import backend, overridden_hook
from ..dynamics.constrained import constrained_accel_one
from ..dynamics.system import ConstrainedSystem, PlantModel
from ..errors import InitialStateError, NonFiniteError, SimulationError, StabilizationError
from ..linalg import (
    NO_CONVERGENCE,
    NON_FINITE,
    OK,
    check_on_dependent,
    copy_into,
    default_rcond,
    matvec_t_into,
    raise_status,
    warn_dependent,
)
from .kernels import (
    NO_PARAMS,
    no_velocity_bias,
    plant_sample,
    plant_workspace,
    python_hooks,
    rk4_period,
    stabilization_hooks,
    stage_accel,
    vector_normalize,
    vector_rate,
    vector_retract,
)
from .stabilization import Stabilization, compiled_form, make_stabilization

__all__ = ["Plant", "PlantSample", "SystemPlant", "EnginePlant", "EngineAdapter", "Integrator", "RK4",
           "ScipyIntegrator", "INTEGRATORS", "make_integrator", "PlantModel"]


class PlantSample(NamedTuple):
    """What a plant reports at a sample.

    Attributes
    ----------
    q : ndarray (nq,)
    v : ndarray (n,)
    force : ndarray (n,)
        Constraint (or contact) force ``A^T lam`` under the held torque — what the sensor sees.
    lam : ndarray (k,)
        Its multipliers.
    residual : float
        ``max |H(q) - c|`` (or the engine's contact residual).
    rate : float
        ``max |A v|``.
    kinetic : float
        ``1/2 v^T M v`` (NaN for an engine).
    energy : float
        Total energy (NaN when the system has no potential).
    """

    q: np.ndarray
    v: np.ndarray
    force: np.ndarray
    lam: np.ndarray
    residual: float
    rate: float
    kinetic: float
    energy: float


@runtime_checkable
class Plant(Protocol):
    """The interface of :func:`conmech.simulate`'s loop (see the module notes)."""

    n: int
    nq: int
    k: int

    def start(self, q0, v0, t0: float = 0.0) -> None: ...

    def sample(self, t: float, tau_prev: np.ndarray) -> PlantSample: ...

    def apply(self, t: float, tau: np.ndarray, advance: bool) -> np.ndarray: ...

    def info(self) -> dict[str, Any]: ...


@runtime_checkable
class EnginePlant(Protocol):
    """An external engine (structural typing): ``n``, ``nq``, ``k``, ``reset(q, v)``,
    ``state() -> (q, v)``, ``steps_per_period(T) -> int``, ``advance(tau, steps)`` and
    ``contact()`` returning a record with ``force`` (n,), ``lam`` (k,), ``residual`` (k,),
    ``residual_rate`` (k,) and ``n_contacts``; optionally ``describe()``."""

    n: int
    nq: int
    k: int

    def reset(self, q, v) -> None: ...

    def state(self) -> tuple[np.ndarray, np.ndarray]: ...

    def steps_per_period(self, period: float) -> int: ...

    def advance(self, tau, steps: int) -> None: ...

    def contact(self) -> Any: ...


# ---------------------------------------------------------------------------------------------
# integrators
# ---------------------------------------------------------------------------------------------
class Integrator:
    """Advance ``(q, v)`` over one control period under a held torque.

    ``advance(system, accel, t, q, v, period, stab) -> (q, v)`` with ``accel(q, v) -> qdd``
    (n,) — eq. 4 under the held torque with ``stab``'s bias — and ``stab.correct`` to apply
    after each step; ``name`` is the registry key. :class:`RK4` also has a compiled form.
    """

    name = "base"
    compiled = False

    def advance(self, system, accel, t, q, v, period, stab):  # pragma: no cover - interface
        raise NotImplementedError


class RK4(Integrator):
    """Classical fixed-step RK4 with ``substeps`` steps per control period.

    The tableau is :func:`conmech.simulation.kernels.rk4_period`; :meth:`advance` runs its
    Python form with ``accel``, the system's rate and normalization and ``stab.correct`` as
    the stage and correction (for subclasses and user code — a :class:`SystemPlant` calls the
    kernel directly).
    """

    name = "rk4"
    compiled = True

    def __init__(self, substeps: int = 1, **_):
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps}")
        self.substeps = int(substeps)

    def advance(self, system, accel, t, q, v, period, stab):
        q, v = np.array(q, dtype=float), np.array(v, dtype=float)
        hooks = dict(python_hooks(system), **stabilization_hooks(system, stab),
                     stage_accel=lambda nh, q_, v_, p, tau, mode, alpha, beta, rcond, allow, pws, qdd, lam:
                     _fill(qdd, accel(q_, v_)))
        qn, vn = np.empty_like(q), np.empty_like(v)
        h = period / self.substeps
        n, k = v.shape[0], system.k
        st = rk4_period.bind(**hooks)(system.n_holonomic, q, v, NO_PARAMS, float(t), -1, np.zeros(n), h, self.substeps,
                                      -1, 0.0, 0.0,
                                      0.0, 0, 0.0, False, qn, vn, np.empty(k), np.empty((n, n)), np.empty((k, n)),
                                      np.empty((n, n)), np.empty(n), np.empty((k, n)), np.empty(k), False,
                                      plant_workspace(n, k, system.n_holonomic))
        if st == NON_FINITE:
            _check_finite_state(t + period, qn, vn)
        return qn, vn


def _fill(out, x):
    out[:] = x
    return OK


class ScipyIntegrator(Integrator):
    """A SciPy adaptive method (``solve_ivp``), restarted at each sample."""

    def __init__(self, method: str, rtol: float = 1e-10, atol: float = 1e-12, **_):
        self.method, self.rtol, self.atol = method, rtol, atol
        self.name = method.lower()

    def advance(self, system, accel, t, q, v, period, stab):
        nq = q.shape[0]

        def fun(_t, x):
            if not np.all(np.isfinite(x)):
                return np.full(x.shape, np.nan)
            qq, vv = x[:nq], x[nq:]
            return np.concatenate((system.configuration_rate(qq, vv), accel(qq, vv)))

        sol = solve_ivp(fun, (t, t + period), np.concatenate((q, v)), method=self.method, rtol=self.rtol,
                        atol=self.atol)
        x = sol.y[:, -1]
        q, v = system.normalize(x[:nq].copy()), x[nq:].copy()
        _check_finite_state(t + period, q, v)
        if not sol.success:
            raise SimulationError(f"{self.method} failed at t = {t:.6g} s: {sol.message}", time=t, coordinate="x")
        return stab.correct(system, q, v)


#: Integrators by name.
INTEGRATORS: dict[str, Any] = {
    "rk4": RK4,
    "rk45": lambda **kw: ScipyIntegrator("RK45", **kw),
    "dop853": lambda **kw: ScipyIntegrator("DOP853", **kw),
    "radau": lambda **kw: ScipyIntegrator("Radau", **kw),
}


def make_integrator(spec, **options) -> Integrator:
    """An :class:`Integrator` from an instance or a name of :data:`INTEGRATORS`."""
    if isinstance(spec, Integrator):
        return spec
    if spec not in INTEGRATORS:
        raise ValueError(f"unknown integrator {spec!r}; choose one of {sorted(INTEGRATORS)}")
    return INTEGRATORS[spec](**options)


def _check_finite_state(t, q, v):
    for name, arr in (("q", q), ("v", v)):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            i = int(bad[0])
            raise SimulationError(
                f"non-finite state at t = {t:.6g} s: {name}[{i}] = {float(arr[i])!r}; the controller or model "
                f"diverged (lower the gains or the control period, or check the model), or a constraint's "
                f"iterative solve failed (a contact or closest-point solve that did not converge or left its "
                f"surface's domain: simulate(..., compiled=False) names it)",
                time=t, coordinate=f"{name}[{i}]",
            )


# ---------------------------------------------------------------------------------------------
# conmech's own systems
# ---------------------------------------------------------------------------------------------
def _compiled_entries(model: PlantModel):
    """The two plant kernels specialized to a model's terms and residual kernels (their warm-start
    forms when it has them: the plant runs on its own copy of the parameters)."""
    manifold = {"qrate": model.rate or vector_rate, "retract": model.retract or vector_retract,
                "normalize": model.normalize or vector_normalize}
    afun = model.velocity_bias or no_velocity_bias
    terms, hfun = model.warm_terms or model.terms, model.warm_residual or model.residual  # (on the plant's copy)
    return (plant_sample.specialize(terms=terms, hfun=hfun, afun=afun),
            rk4_period.specialize(terms=terms, hfun=hfun, afun=afun, **manifold))


_NO_GUARD = nullcontext()


class SystemPlant:
    """A :class:`~conmech.ConstrainedSystem` as a :class:`Plant` (see the module notes).

    Parameters
    ----------
    system : ConstrainedSystem
    period : float
        Control period [s].
    integrator : str or Integrator
    stabilization : str or Stabilization
    substeps, rtol, atol
        Integrator options.
    on_dependent : {"raise", "min_norm"}
        Dependent constraint rows: raise, or use minimum-norm multipliers (one
        :class:`~conmech.errors.RankDeficiencyWarning` per simulation).
    compiled : bool or None
        None: the compiled path when the system, integrator and stabilization offer it; True:
        require it (an error says why not); False: the per-stage path.
    project_initial : bool
        An initial state off the constraints (``max |H(q0)|`` or ``max |A(q0) v0|`` above
        ``initial_tol``) raises :class:`~conmech.errors.InitialStateError` (default); True projects
        it onto them (Gauss–Newton in the metric M, then ``v <- P_T v``) and reports the change in
        ``info()["initial_projection"]``.
    initial_tol : float
        The tolerance of that check.
    """

    def __init__(self, system: ConstrainedSystem, *, period: float, integrator="rk4", stabilization="projection",
                 substeps: int = 1, rtol: float = 1e-10, atol: float = 1e-12, on_dependent: str = "raise",
                 compiled: bool | None = None, project_initial: bool = False, initial_tol: float = 1e-8):
        self.system = system
        self.project_initial, self.initial_tol = bool(project_initial), float(initial_tol)
        self.initial_projection: dict[str, Any] | None = None
        self.n, self.k, self.nq, self.nh = system.n, system.k, system.nq, system.n_holonomic
        self.period = float(period)
        self.integrator = make_integrator(integrator, substeps=substeps, rtol=rtol, atol=atol)
        self.stab: Stabilization = make_stabilization(stabilization)
        self.substeps = getattr(self.integrator, "substeps", 1)
        self.stab.check(self.period / self.substeps, self.integrator.name)
        self.allow = check_on_dependent(on_dependent)
        self.rcond = default_rcond(self.n, self.k)
        self._sampled = (np.empty((self.n, self.n)), np.empty(self.n), np.empty((self.k, self.n)), np.empty(self.k))
        self.min_rank = self.k
        self._warned = False
        self.rk4 = self.integrator.compiled and not overridden_hook(self.integrator, "compiled", ("advance",))
        self.settings, self.why_not_settings = compiled_form(self.stab)
        # (mode, alpha, beta, tol, max_iter) of the kernels; mode -1: the stabilization's own Python
        # methods, bound into them as hooks
        self.mode = self.settings if self.settings is not None else (-1, 0.0, 0.0, 0.0, 0)
        self.kern, self.why_not_compiled = self._compiled(compiled)
        self.rheonomic = bool(getattr(system, "is_rheonomic", False))
        if self.rheonomic and self.settings is None:
            raise ValueError(f"{type(system).__name__} has rheonomic constraints: use a built-in stabilization "
                             f"('projection', 'baumgarte' or 'none'), which evaluate them at each stage's time")
        if self.rheonomic and not self.rk4:
            raise ValueError(f"{type(system).__name__} has rheonomic constraints (they move with time): integrate it "
                             f"with integrator='rk4' (the {self.integrator.name} path evaluates the constraint at "
                             f"fixed time)")
        pm = system.plant_model() if self.kern is not None else None
        self.tslot = int(pm.time_slot) if pm is not None else -1
        self.has_energy = False
        self._qdd, self._lam, self._info = np.empty(self.n), np.empty(self.k), np.empty(4)
        self._fc = np.empty(self.n)
        self._force = np.empty(self.n)
        self._lam_adv = np.empty(self.k)
        self._fresh = False  # whether _sampled holds the terms at the current (q, v, t)
        self._pws = plant_workspace(self.n, self.k, self.nh)  # the kernels' scratch, allocated once
        self._qn, self._vn = np.empty(self.nq), np.empty(self.n)
        self._failed = (np.empty((self.n, self.n)), np.empty((self.k, self.n)))  # a failed stage's M, A

    def _compiled(self, want):
        """``(kernels, reason)``: the compiled ``(sample, advance, p)`` — or None, and why not."""
        if want is False:
            return None, "compiled=False"
        reasons = []
        model = self.system.plant_model()
        if model is None:
            reasons.append(f"{type(self.system).__name__} offers no compiled model (plant_model())")
        elif self.nq != self.n and None in (model.rate, model.retract, model.normalize):
            reasons.append(f"{type(self.system).__name__}'s compiled model lacks the rate, retract and normalize "
                           f"kernels its configuration space needs (nq = {self.nq} != n = {self.n})")
        if not self.rk4:
            reasons.append(f"integrator {self.integrator.name!r} has no compiled form" if not self.integrator.compiled
                           else f"{type(self.integrator).__name__} overrides RK4.advance, so the compiled RK4 "
                                f"kernel would not run it")
        if self.settings is None:
            reasons.append(self.why_not_settings)
        if reasons:
            if want:
                raise ValueError("compiled=True but the compiled plant path is unavailable: " + "; ".join(reasons)
                                 + "; pass compiled=None to use the per-stage path")
            return None, "; ".join(reasons)
        sample, advance = _compiled_entries(model)
        return (sample, advance, model.params), ""

    # -- Plant ----------------------------------------------------------------------------
    def start(self, q0, v0, t0: float = 0.0) -> None:
        """Start from ``(q0, v0)`` at time ``t0`` (the time a rheonomic system's initial state is
        checked at; :func:`conmech.simulate` passes its ``t0``)."""
        q, v = self.system.check_state(q0, v0)
        self._sys = sys_ = self.system.with_data(self.system.create_data())  # the plant's own data
        self._t0 = float(t0)
        if self.kern is not None:
            sample, advance, p = self.kern
            self._run = (sample, advance, p.copy())  # the plant's own parameters (a rheonomic model's clock)
        else:  # the same kernels' Python form on the system's own methods (see Kernel.bind)
            hooks = python_hooks(sys_)
            if self.settings is None:
                hooks.update(stabilization_hooks(sys_, self.stab))
            self._run = (plant_sample.bind(**hooks), rk4_period.bind(**hooks), NO_PARAMS)
            self._stage = stage_accel.bind(**hooks)
        q, v = self._check_initial(q, v)
        self.q, self.v = q.copy(), v.copy()
        self._fresh = False
        try:
            self.system.potential_energy(self.q)
            self.has_energy = True
        except NotImplementedError:
            self.has_energy = False

    def _check_initial(self, q, v):
        """The initial-state check (see ``project_initial``); returns the state to start from."""
        sys_ = self._sys.at_time(self._t0) if self.rheonomic else self._sys
        H = np.abs(sys_.constraint_residual(q)) if self.nh else np.zeros(0)
        Av = np.abs(sys_.constraint_jacobian(q) @ v + sys_.constraint_velocity_bias(q)) if self.k else np.zeros(0)
        h_max, v_max = float(H.max(initial=0.0)), float(Av.max(initial=0.0))
        if h_max <= self.initial_tol and v_max <= self.initial_tol:
            return q, v
        if not self.project_initial:
            where = []
            if h_max > self.initial_tol:
                where.append(f"max |H(q0)| = {h_max:.3e} (row {int(H.argmax())})")
            if v_max > self.initial_tol:
                rate = "A(q0) v0 + a(q0)" if self.rheonomic else "A(q0) v0"
                where.append(f"max |{rate}| = {v_max:.3e} (row {int(Av.argmax())})")
            raise InitialStateError(f"the initial state is off the constraints: {', '.join(where)} > "
                                    f"{self.initial_tol:g}; start on the constraint manifold, or project it: "
                                    f"project_initial=True (CLI --project-initial, scenario "
                                    f"simulation.project_initial = true; the change is reported in "
                                    f"info['initial_projection'])")
        from .stabilization import Projection

        q1, v1 = Projection(tol=min(1e-12, self.initial_tol), max_iter=50).correct(sys_, q, v)
        self.initial_projection = {"residual_before": h_max, "rate_before": v_max,
                                   "q_change_max": float(np.abs(sys_.difference(q, np.asarray(q1))).max()),
                                   "v_change_max": float(np.abs(np.asarray(v1) - v).max())}
        return np.asarray(q1, dtype=float), np.asarray(v1, dtype=float)

    def info(self) -> dict[str, Any]:
        out = {"integrator": self.integrator.name, "substeps": self.substeps, "stabilization": self.stab.name,
               "rheonomic": self.rheonomic,
               "compiled": self.kern is not None and backend() == "numba",
               "compiled_path": "plant kernels" if self.kern is not None else self.why_not_compiled,
               "rank_min": int(self.min_rank)}
        if self.initial_projection is not None:
            out["initial_projection"] = self.initial_projection
        return out

    def sample(self, t, tau_prev):
        q, v = self.q, self.v
        sample, _, p = self._run
        mode, alpha, beta, _, _ = self.mode
        M, h, A, b = self._sampled
        with self._guard(t) if self.kern is None else _NO_GUARD:
            st = sample(self.nh, q, v, p, float(t), self.tslot, tau_prev, mode, alpha, beta, self.rcond, self.allow,
                        M, h, A, b, self._qdd, self._lam, self._info, self._pws)
        self._check(st, t)
        self._note_rank(int(self._info[3]))
        matvec_t_into(A, self._lam, self._force)
        self._fresh = True
        return self.last_sample()

    def mark_sampled(self) -> None:
        """The sample arrays hold the current state's terms (the compiled loop sampled it): the next
        period's first RK4 stage may reuse them."""
        self._fresh = True

    def last_sample(self) -> PlantSample:
        """The sample last evaluated (by :meth:`sample` or the compiled closed loop), from the plant's
        arrays: the state, ``A^T lam``, the multipliers and the logged figures."""
        q, v = self.q, self.v
        residual, rate, kin = float(self._info[0]), float(self._info[1]), float(self._info[2])
        energy = kin + self._sys.potential_energy(q) if self.has_energy else np.nan
        return PlantSample(q.copy(), v.copy(), self._force.copy(), self._lam.copy(), residual, rate, kin, energy)

    # -- the compiled closed loop (conmech.simulation.closed_loop) ---------------------------
    def loop_kernels(self):
        """``(sample, advance)``: the compiled plant kernels the closed loop runs, or None (no compiled
        plant path, or the ``"python"`` backend)."""
        if self.kern is None or backend() != "numba":
            return None
        return self._run[0], self._run[1]

    def loop_arguments(self) -> tuple:
        """The plant's part of :func:`conmech.simulation.closed_loop.closed_loop`'s arguments: its
        state, parameters, settings and scratch arrays (the loop advances ``q, v`` in place)."""
        mode, alpha, beta, tol, maxit = self.mode
        M, h, A, b = self._sampled
        return (self.nh, self.q, self.v, self._run[2], self.tslot, mode, alpha, beta, tol, maxit, self.rcond,
                self.allow, self.period / self.substeps, self.substeps, M, h, A, b, self._qdd, self._lam, self._info,
                self._qn, self._vn, self._lam_adv, *self._failed, self._warned, self._force, self._pws)

    def loop_ranks(self, ranks: np.ndarray) -> None:
        """Take the ranks of ``A`` the closed loop logged (it returns to the per-sample path for the
        first rank-deficient sample, which warns)."""
        if ranks.size:
            self.min_rank = min(self.min_rank, int(ranks.min()))

    def energies(self, Q: np.ndarray, kinetic: np.ndarray) -> np.ndarray:
        """The total energy of logged rows ``Q`` (N, nq) with their kinetic energies (N,); NaN
        without a potential."""
        if not self.has_energy:
            return np.full(kinetic.shape[0], np.nan)
        batch = getattr(self._sys, "potential_energies", None)
        if batch is None or overridden_hook(self._sys, "potential_energies", ("potential_energy",)):
            V = np.array([self._sys.potential_energy(qi) for qi in Q])  # a subclass's own potential
        else:
            V = batch(Q)
        return kinetic + V

    def apply(self, t, tau, advance):
        if not advance:  # the last sample: the multipliers under the new torque, from the sampled terms
            M, h, A, b = self._sampled
            st, _ = constrained_accel_one(M, h, A, b, tau, self.rcond, self.allow, self._qdd, self._lam, self._fc)
            self._check(st, t)
            return self._lam.copy()
        _, adv, p = self._run
        mode, alpha, beta, tol, maxit = self.mode
        with self._guard(t) if self.kern is None else _NO_GUARD:
            if self.rk4:
                st = adv(self.nh, self.q, self.v, p, float(t), self.tslot, tau, self.period / self.substeps,
                         self.substeps, mode, alpha, beta, tol, maxit, self.rcond, self.allow, self._qn, self._vn,
                         self._lam, *self._failed, *self._sampled, self._fresh and self.kern is not None, self._pws)
                self._fresh = False  # (the terms were the sample's state's: the next period needs its own)
                self._check(st, t, self._qn, self._vn, stage=True)
                copy_into(self._qn, self.q)  # in place: the closed loop holds these arrays
                copy_into(self._vn, self.v)
                return self._lam.copy()
            lam = np.empty(self.k)
            pws = plant_workspace(self.n, self.k, self.nh)

            def accel(q_, v_):  # eq. 4 with the stabilized bias: the stage of any integrator
                qdd = np.empty(self.n)
                st = self._stage(self.nh, q_, v_, p, tau, mode, alpha, beta, self.rcond, self.allow, pws, qdd, lam)
                if st != OK:
                    self._failed[0][:, :], self._failed[1][:, :] = pws[0], pws[3]
                    self._check(st, t, stage=True)
                return qdd

            accel(self.q, self.v)
            lam0 = lam.copy()
            self.q, self.v = self.integrator.advance(self._sys, accel, t, self.q, self.v, self.period, self.stab)
            return lam0

    # -- helpers --------------------------------------------------------------------------
    @contextmanager
    def _guard(self, t):
        """The Python path: model terms overflowing inside a stage (a Python system's
        NonFiniteError) mean the state diverged. (Compiled kernels report that by status.)"""
        try:
            with np.errstate(over="ignore", invalid="ignore"):
                yield
        except NonFiniteError as exc:
            coord = f"{exc.name}[{', '.join(map(str, exc.index))}]"
            raise SimulationError(f"non-finite model term during the step from t = {t:.6g} s: {exc}; the state "
                                  f"diverged (lower the gains or the control period, or check the model)",
                                  time=t, coordinate=coord) from None

    # -- helpers --------------------------------------------------------------------------
    def _note_rank(self, r):
        if r == self.k:
            return
        if r < self.min_rank:
            self.min_rank = r
        if r < self.k and not self._warned:
            self._warned = True
            M, A = self._sampled[0], self._sampled[2]
            warn_dependent(A, M, stacklevel=5, rcond=self.rcond, note=" (warned once per simulation)")

    def _raise(self, st, t, M, A):
        raise_status(st, M=M, A=A, where=f"at t = {t:.6g} s: ", rcond=self.rcond)

    def _check(self, st, t, q=None, v=None, stage=False):
        if st == OK:
            return
        if st == NON_FINITE:
            _check_finite_state(t + self.period, q if q is not None else self.q, v if v is not None else self.v)
            raise SimulationError(f"non-finite model term (acceleration) during the step from t = {t:.6g} s; the "
                                  f"state diverged (lower the gains or the control period, or check the model)",
                                  time=t, coordinate="qdd")
        if st == NO_CONVERGENCE:
            raise StabilizationError(
                f"position projection did not converge in {self.mode[4]} Gauss–Newton "
                f"iterations in the period from t = {t:.6g} s; the step is too large or q is near a singularity "
                f"of the constraint")
        M, A = (np.array(x) for x in (self._failed if stage else (self._sampled[0], self._sampled[2])))
        self._raise(st, t, M, A)


# ---------------------------------------------------------------------------------------------
# external engines
# ---------------------------------------------------------------------------------------------
class EngineAdapter:
    """An :class:`EnginePlant` as a :class:`Plant`: the engine steps the period (a whole number of
    its own steps) under the held torque; the contact force and its coordinates are the engine's."""

    def __init__(self, engine: EnginePlant, *, period: float):
        self.engine = engine
        self.n, self.nq, self.k = engine.n, engine.nq, engine.k
        self.per = engine.steps_per_period(period)
        self.residuals: list[np.ndarray] = []
        self.contacts: list[float] = []

    def start(self, q0, v0, t0: float = 0.0) -> None:
        """Reset the engine to ``(q0, v0)`` (the engine keeps its own clock)."""
        self.engine.reset(q0, v0)

    def sample(self, t, tau_prev):
        q, v = self.engine.state()
        c = self.engine.contact()
        self._lam = np.array(c.lam, dtype=float)
        self.residuals.append(np.array(c.residual, dtype=float))
        self.contacts.append(float(c.n_contacts))
        res = float(np.abs(c.residual).max()) if self.k else 0.0
        rate = float(np.abs(c.residual_rate).max()) if self.k else 0.0
        return PlantSample(np.array(q), np.array(v), np.array(c.force, dtype=float), self._lam, res, rate,
                           np.nan, np.nan)

    def apply(self, t, tau, advance):
        if advance:
            self.engine.advance(tau, self.per)
        return self._lam

    def info(self) -> dict[str, Any]:
        out: dict[str, Any] = {"integrator": "engine", "engine_steps_per_period": self.per}
        if hasattr(self.engine, "describe"):
            out["plant"] = self.engine.describe()
        return out

    def extra_signals(self) -> dict[str, np.ndarray]:
        return {"plant_residual": np.array(self.residuals).reshape(len(self.residuals), self.k),
                "plant_contacts": np.array(self.contacts)}
