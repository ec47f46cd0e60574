"""Integrate a scene from its ROMs: the multibody side's one entry point (numpy/scipy only)."""
from __future__ import annotations

import time

import numpy as np

from ffrf.errors import InputError
from ffrf.progress import Progress
from ffrf.scene import Scene

from .explicit import RungeKutta4
from .generalized_alpha import GeneralizedAlpha, SimulationError, consistent_initial_state
from .history import BodyTrack, History
from .initial_state import project_rigid
from .model import Model, build_model


def _check_time(scene: Scene):
    dt, t_end = scene.data["solver"]["dt"], scene.data["scene"]["t_end"]
    if dt > t_end:
        raise InputError("solver.dt", dt, f"must not exceed scene.t_end = {t_end}")
    return dt, t_end


def _stiffness_hint(model: Model, dt: float):
    f_max = max((float(r.frequencies_hz.max()) for r in model.roms if r.n_modes), default=0.0)
    if f_max == 0.0:
        return lambda: "; likely cause: a joint drive or initial state the joints cannot follow"
    return lambda: (f"; the highest mode is {f_max:.4g} Hz (period {1 / f_max:.3g} s): try "
                    f"solver.dt <= {0.1 / f_max:.2g} s, fewer modes, or rho_inf < 1")


def simulate(scene: Scene, roms: dict, progress: Progress | None = None) -> History:
    """Integrate `scene` with `roms` (body name -> ffrf.rom.ROM). Raises InputError on bad input
    and SimulationError when the run cannot go on (the time, the residual and a likely cause)."""
    progress = progress or Progress(enabled=False)
    dt, t_end = _check_time(scene)
    solver = scene.data["solver"]
    model = build_model(scene, roms)
    sys_ = model.system
    hint = _stiffness_hint(model, dt)
    if solver["method"] == "explicit":
        integrator = RungeKutta4(sys_, dt, hint)
    else:
        integrator = GeneralizedAlpha(sys_, dt, solver["rho_inf"], solver["tol"], solver["max_iterations"], hint)
    rigid = np.array([i for i, name in enumerate(model.coordinate_names) if ".q." not in name])
    x0, xd0 = project_rigid(sys_, model.x0, model.xd0, 0.0, rigid)
    s = consistent_initial_state(sys_, x0, xd0, 0.0)
    n_steps = int(round(t_end / dt))
    rec = _Recorder(model, n_steps + 1)
    rec.add(s)
    t0 = time.perf_counter()
    report = max(1, n_steps // 20)
    for k in range(1, n_steps + 1):
        s = integrator.step(s)
        if not np.all(np.isfinite(s.x)):
            raise SimulationError(f"the state is not finite at step {k}, t = {s.t:.6g} s{integrator.hint()}")
        rec.add(s)
        if k % report == 0 or k == n_steps:
            el = time.perf_counter() - t0
            progress.say(f"  t = {s.t:.4g} / {t_end:.4g} s, step {k}/{n_steps}, {el:.1f} s elapsed, "
                         f"~{el / k * (n_steps - k):.1f} s to go")
    return rec.history()


class _Recorder:
    def __init__(self, model: Model, n: int):
        self.model, self.rows = model, []

    def add(self, s):
        self.rows.append(s)

    def history(self) -> History:
        model, sys_ = self.model, self.model.system
        steps = self.rows
        t = np.array([s.t for s in steps])
        X = np.array([s.x for s in steps])
        V = np.array([s.xd for s in steps])
        L = np.array([s.lam for s in steps])
        energies = np.array([sys_.energies(s.x, s.xd) for s in steps])
        residual = np.array([np.max(np.abs(sys_.constraints(s.x, s.t, False)[0]), initial=0.0) for s in steps])
        states = [sys_.state(x) for x in X]
        sensors = {name: np.array([np.pad(mk.position(st), (0, 3 - len(mk.position(st)))) for st in states])
                   for name, mk in model.sensors.items()}
        frames = [sys_.frames(x) for x in X]
        tracks = []
        for i, (b, rom) in enumerate(zip(sys_.bodies, model.roms)):
            tracks.append(BodyTrack(b.name, rom, np.array([f[i][0] for f in frames]),
                                    np.array([f[i][1] for f in frames]), np.array([st[i].q for st in states])))
        return History(t=t, coordinates=X, velocities=V, multipliers=L, coordinate_names=model.coordinate_names,
                       energy={"kinetic": energies[:, 0], "potential": energies[:, 1], "elastic": energies[:, 2],
                               "total": energies.sum(axis=1)},
                       constraint_residual=residual, sensors=sensors, bodies=tracks)
