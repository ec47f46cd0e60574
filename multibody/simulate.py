"""Integrate a scene from its ROMs: the multibody side's one entry point (numpy/scipy only)."""
from __future__ import annotations

import time

import numpy as np

from contracts.errors import InputError, SimulationError
from contracts.progress import Progress
from contracts.scene import Scene

from . import kernels
from .compile_ahead import COMPILE_SECONDS
from .explicit import RungeKutta4, highest_frequency
from .generalized_alpha import UNDAMPED_RHO_INF, GeneralizedAlpha, consistent_initial_state
from .history import BodyTrack, History
from .initial_state import changed_velocities, project_rigid
from .markers import elastic_deflection
from .model import Model, build_model
from .step_control import MAX_FRACTION, MIN_FRACTION, DeflectionErrorControl, StepSizes, local_error_factor
from .validity import DeflectionGuard, MultiplierGuard


CHECK_EVERY = 1000                           # steps between the validity checks


def _check_time(scene: Scene):
    dt, t_end = scene.data["solver"]["dt"], scene.data["scene"]["t_end"]
    if dt > t_end:
        raise InputError("solver.dt", dt, f"must not exceed scene.t_end = {t_end}")
    return dt, t_end


RESOLVED = 0.1               # a step resolves the highest mode where dt <= RESOLVED / f_max


def _stiffness_hint(model: Model, rho_inf: float, dt: float | None):
    """The cause a failed Newton names: the highest mode and what to change. A step that
    resolves that mode already (fixed steps, dt <= RESOLVED / f_max) is not suggested again:
    then fewer modes or more numerical damping of them. `dt` None: step-size control."""
    f_max = max((float(r.frequencies_hz.max()) for r in model.roms if r.n_modes), default=0.0)
    undamped = (f"; rho_inf = {rho_inf:g} leaves the index-3 method's step-to-step oscillation undamped: "
                f"try solver.rho_inf <= {UNDAMPED_RHO_INF:g}") if rho_inf > UNDAMPED_RHO_INF else ""
    if f_max == 0.0:
        return lambda: undamped or "; likely cause: a joint drive or initial state the joints cannot follow"
    mode = f"; the highest mode is {f_max:.4g} Hz (period {1 / f_max:.3g} s)"
    if dt is not None and dt <= RESOLVED / f_max:
        return lambda: (f"{mode}, which the step dt = {dt:.3g} s resolves: try fewer modes or a smaller "
                        f"solver.rho_inf (more damping of the highest modes){undamped}")
    return lambda: f"{mode}: try solver.dt <= {RESOLVED / f_max:.2g} s, fewer modes, or rho_inf < 1{undamped}"


def _check_explicit_step(system, x, dt: float):
    """RK4 is stable for h ω ≤ 2√2 on the imaginary axis: refuse a step beyond it for the highest
    frequency of the motion linearised at the initial state (the run would blow up within a few
    steps). That frequency is above the ROMs' own highest (the joints couple rigid and modal
    motion), so the ROM's frequencies alone would allow steps that diverge (README, "What
    happens at the extremes")."""
    w = highest_frequency(system, x, 0.0)
    if dt * w > 2 * np.sqrt(2):
        raise InputError("solver.dt", dt, f"must be <= {2 * np.sqrt(2) / w:.3g} s for the explicit method (RK4's "
                         f"stability limit for the highest frequency of the scene, {w / (2 * np.pi):.4g} Hz); "
                         f"or use solver.method = \"generalized-alpha\" or fewer modes")


def simulate(scene: Scene, roms: dict, progress: Progress | None = None, step_factor: float = 1.0) -> History:
    """Integrate `scene` with `roms` (body name -> contracts.rom.ROM), at the scene's step, or
    with step-size control (solver.adaptive) at its tolerance; `step_factor` × longer steps (the
    step, or the tolerance × step_factor², which scales the controlled steps alike: e ∝ h²).
    Raises InputError on bad input and SimulationError when the run cannot go on (the time, the
    residual and a likely cause)."""
    progress = progress or Progress(enabled=False)
    dt, t_end = _check_time(scene)
    solver = scene.data["solver"]
    if not solver["adaptive"]:
        dt *= step_factor
    model = build_model(scene, roms)
    sys_ = model.system
    hint = _stiffness_hint(model, solver["rho_inf"], None if solver["adaptive"] else dt)
    if solver["method"] == "explicit":
        integrator = RungeKutta4(sys_, dt, hint)
    else:
        integrator = GeneralizedAlpha(sys_, dt, solver["rho_inf"], solver["tol"], solver["max_iterations"], hint)
    _compile_kernels(sys_, progress)              # after the integrator: it sets the system's switches
    rigid = np.array([i for i, name in enumerate(model.coordinate_names) if ".q." not in name])
    x0, xd0 = project_rigid(sys_, model.x0, model.xd0, 0.0, rigid)
    s = consistent_initial_state(sys_, x0, xd0, 0.0)
    changed = changed_velocities(model, s.x, s.xd)
    if changed:
        progress.warn("the initial velocities given were changed to meet the joints and drives (the mass-smallest "
                      f"change of the rigid rates): {'; '.join(changed)}; give velocities the joints allow to keep them")
    if solver["method"] == "explicit":
        _check_explicit_step(sys_, s.x, dt)
    deflection, multipliers = DeflectionGuard(model, solver["max_deflection"]), MultiplierGuard(solver["rho_inf"])
    deflection.check(sys_, np.array([s.t]), s.x[None], s.xd[None])          # the initial modes, before any step
    if solver["adaptive"]:
        control = _deflection_control(model, integrator, solver["step_tolerance"] * step_factor ** 2, t_end)
        sizes = StepSizes(dt, MIN_FRACTION * dt, max(dt, solver.get("dt_max") or MAX_FRACTION * t_end))
        return _adaptive(integrator, control, sizes, s, _Recorder(model, s, int(round(t_end / dt))), t_end,
                         deflection, multipliers, progress).history()
    n_steps = int(round(t_end / dt))
    rec = _Recorder(model, s, n_steps)
    t0 = time.perf_counter()
    report = max(1, n_steps // 20)
    k = 0
    while k < n_steps:                       # up to the next progress report or check in one call
        m = min(report - k % report, n_steps - k, CHECK_EVERY)
        s.t = k * dt                         # the step count's time, not a sum of steps: t_end exactly at the end
        s = integrator.advance(s, m, *rec.rows(k + 1, m))
        bad = np.flatnonzero(~np.isfinite(rec.X[k + 1:k + 1 + m]).all(axis=1))
        if bad.size:
            raise SimulationError(f"the state is not finite at step {k + 1 + bad[0]}, "
                                  f"t = {rec.t[k + 1 + bad[0]]:.6g} s{integrator.hint()}")
        deflection.check(sys_, *rec.rows(k + 1, m)[:3])
        multipliers.check(rec.t[max(k - 1, 0):k + 1 + m], rec.L[max(k - 1, 0):k + 1 + m])
        k += m
        if k % report == 0 or k == n_steps:
            el = time.perf_counter() - t0
            progress.say(f"  t = {s.t:.4g} / {t_end:.4g} s, step {k}/{n_steps}, {el:.1f} s elapsed, "
                         f"~{el / k * (n_steps - k):.1f} s to go")
    return rec.history()


def _deflection_control(model: Model, integrator, tolerance: float, t_end: float):
    """The step-size control on the scene's flexible sensors (multibody/step_control.py; the scene's
    check of references has made sure there is one, and an implicit method)."""
    sys_ = model.system
    sensors = [(sys_.modal_slice(mk.body), mk.Phi_t, model.roms[mk.body].K, model.roms[mk.body].M)
               for mk in model.sensors.values() if mk.body is not None and mk.Phi_t.shape[1]]
    if not sensors:
        raise InputError("solver.adaptive", True, "needs a sensor on a body with elastic modes")
    c = local_error_factor(integrator.am, integrator.af, integrator.beta)
    return DeflectionErrorControl(sensors, c, tolerance, t_end)


def _adaptive(integrator, control, sizes, s, rec, t_end: float, deflection, multipliers, progress):
    """Steps from s to t_end, each as long as `control` and `sizes` allow (multibody/step_control.py);
    a step that fails to converge is taken again shorter, like one that is too inaccurate."""
    n, nc = len(s.x), len(s.lam)
    control.start(s.a)
    t0, k, checked, said = time.perf_counter(), 0, 0, 0.0
    while s.t < t_end * (1 - 1e-12):
        step = min(sizes.h, t_end - s.t)
        integrator.set_step(step)
        T, X, V, L = np.empty(1), np.empty((1, n)), np.empty((1, n)), np.empty((1, nc))   # new's own rows
        try:
            new = integrator.advance(s, 1, T, X, V, L)
            ratio = control.ratio(step, new.x, new.a)
        except SimulationError:
            if step <= sizes.h_min:
                raise
            ratio = np.inf
        if not sizes.after(ratio):
            continue
        k += 1
        rec.put(k, T[0], X[0], V[0], L[0])
        control.accept(step, new.x, new.a)
        s = new
        if k - checked >= CHECK_EVERY // 10 or s.t >= t_end * (1 - 1e-12):
            deflection.check(integrator.sys, *rec.rows(checked + 1, k - checked)[:3])
            multipliers.check(rec.t[max(checked - 1, 0):k + 1], rec.L[max(checked - 1, 0):k + 1])
            checked = k
        if s.t >= said + t_end / 20 * (1 - 1e-9) or s.t >= t_end * (1 - 1e-12):
            said = s.t
            el = time.perf_counter() - t0
            progress.say(f"  t = {s.t:.4g} / {t_end:.4g} s, step {k} (h = {step:.3g} s, {sizes.rejected} taken "
                         f"again), {el:.1f} s elapsed, ~{el / s.t * (t_end - s.t):.1f} s to go")
    if sizes.forced:
        progress.warn(f"step-size control: {sizes.forced} step(s) at the shortest step allowed ({sizes.h_min:.3g} s, "
                      f"{MIN_FRACTION:g} x solver.dt) were above the tolerance: a smaller solver.dt starts lower")
    rec.rejected = sizes.rejected
    rec.trim(k)
    return rec


def _compile_kernels(sys_, progress: Progress):
    """Compile the kernels the run calls before its time loop (or load them from numba's cache),
    so that the loop's progress lines and its estimate of the time to go measure steps alone."""
    estimate = COMPILE_SECONDS["planar" if sys_.planar else "3-D"]
    dt = kernels.warm_up([sys_.switches], lambda: progress.say(
        f"compiling the solver kernels once (~{estimate} s; cached afterwards) ..."))
    if dt is not None:
        progress.times["compile"] = dt
        progress.say(f"compiled the solver kernels: {dt:.1f} s")


class _Recorder:
    """The run as arrays: times, coordinates, velocities and multipliers of every step."""

    def __init__(self, model: Model, s, n_steps: int):
        self.model, self.rejected = model, 0
        N = n_steps + 1
        self.t, self.X, self.V = np.empty(N), np.empty((N, len(s.x))), np.empty((N, len(s.x)))
        self.L = np.empty((N, len(s.lam)))
        self.t[0], self.X[0], self.V[0], self.L[0] = s.t, s.x, s.xd, s.lam

    def rows(self, i: int, m: int):
        return self.t[i:i + m], self.X[i:i + m], self.V[i:i + m], self.L[i:i + m]

    def put(self, i: int, t, x, xd, lam):
        """Row i (adaptive runs, whose step count is not known ahead): the arrays double when full."""
        if i == len(self.t):
            self.t, self.X, self.V, self.L = (np.concatenate([a, np.empty_like(a)]) for a in
                                              (self.t, self.X, self.V, self.L))
        self.t[i], self.X[i], self.V[i], self.L[i] = t, x, xd, lam

    def trim(self, k: int):
        self.t, self.X, self.V, self.L = self.t[:k + 1], self.X[:k + 1], self.V[:k + 1], self.L[:k + 1]

    def history(self) -> History:
        """Energies, constraint residuals, frames and sensors of all steps at once (compiled loops)."""
        model, sys_ = self.model, self.model.system
        t, X, V, L = self.t, self.X, self.V, self.L
        energies, residual = sys_.history(t, X, V)
        sensors = {name: sys_.marker_history(mk, X) for name, mk in model.sensors.items()}
        deflections = {name: elastic_deflection(mk, X[:, sys_.modal_slice(mk.body)])
                       for name, mk in model.sensors.items() if mk.body is not None and mk.Phi_t.shape[1]}
        tracks = []
        for i, (b, rom) in enumerate(zip(sys_.bodies, model.roms)):
            R, A = sys_.frame_history(X, i)
            tracks.append(BodyTrack(b.name, rom, R, A, X[:, sys_.modal_slice(i)].copy()))
        return History(t=t, coordinates=X, velocities=V, multipliers=L, coordinate_names=model.coordinate_names,
                       energy={"kinetic": energies[:, 0], "potential": energies[:, 1], "elastic": energies[:, 2],
                               "total": energies.sum(axis=1)},
                       constraint_residual=residual, sensors=sensors, bodies=tracks, deflections=deflections,
                       rejected_steps=self.rejected)
