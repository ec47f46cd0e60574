"""`ffrf study` as processes: the grid of ffrf/study.py run stage by stage, each stage of each
run in a fresh subprocess of its own, up to `jobs` at once, so that each one's wall time and
peak memory (ru_maxrss of that process, from wait4) are its own.

How cost is counted (the same in the tables):
- Every distinct FE model (content hash, contracts/hashing.py) is meshed and assembled once and every
  distinct ROM reduced once, into DIR/build/ (a build cache of the study's own, never the
  user's; not bounded, since every entry is in use), each in its own process. A run is charged
  the full cost of the FE models and ROMs it uses: what the run costs alone from an empty cache.
  Runs that share a model (e.g. dt varied at fixed modes) each show its full cost; the study's
  own wall time, which pays it once, is reported separately.
- preprocess_s, reduce_s and simulate_s are measured inside the process around the work (the
  job's functions, including their file writes and the reading of their inputs); interpreter
  start-up and imports (about 1–2 s per process, the same for every run) are not counted.
  simulate_s is loading the ROMs plus the integration; it follows a 2-step warm-up of the same
  scene in the same process, so that numba's one-time compilation (or cache loading) is not
  charged to whichever run happens to come first.
- peak_rss_mb is the largest peak resident set over the processes of the run (FE, ROM, simulation).
- Every process runs with one BLAS/OpenMP thread, so that `jobs` processes share the cores
  without oversubscription; with jobs > 1 the runs compete for memory bandwidth, and the
  times are comparable as ratios within one study, not across machines.

Worker entry point: python -m ffrf.study_runner TASK.json (JSON in, JSON out, no pickle).
"""
from __future__ import annotations

import json
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from contracts.cache import UNBOUNDED, cache_path
from contracts.errors import InputError
from contracts.files import STUDY_ENTRIES, atomic_path, check_results_folder
from contracts.progress import Progress
from contracts.scene import target_problem
from .study import (expand_grid, finest_index, headline, knob_lines, markdown, pareto_mask, plot_pareto,
                    sensor_error, write_csv)

STAGES = ("preprocess", "reduce", "simulate")   # the cost of a run; "estimate" tasks are counted apart
ESTIMATE_SOURCES = ("time_step", "modes", "mesh", "model_form")
REPEATS = 3                   # simulate runs per grid point; its cost is their median


@dataclass
class Task:
    id: str
    kind: str                         # one of STAGES, or "estimate" (a run's error-estimate companions)
    spec: dict                        # what the worker needs (JSON)
    deps: list
    folder: Path
    what: str                         # for progress lines
    result: dict = field(default_factory=dict)
    rss_mb: float = math.nan


def _mpi_pool():
    """The MPI workers this study was launched with and their count (mpi4py.futures: `mpirun -n N
    python -m mpi4py.futures -m ffrf.cli study ...`; N − 1 workers, rank 0 runs the study)."""
    from mpi4py import MPI
    from mpi4py.futures import MPIPoolExecutor
    if MPI.COMM_WORLD.size < 2:
        raise InputError("--executor", "mpi", "needs MPI workers: run it as mpirun -n N python -m mpi4py.futures "
                         "-m ffrf.cli study ... --executor mpi (N >= 2)")
    return MPIPoolExecutor(), MPI.COMM_WORLD.size - 1


def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


# ---------------------------------------------------------------- planning

def plan_tasks(points: list, knobs: list, out_dir: Path, estimate: bool = False) -> tuple[dict, list]:
    """The processes of a study: one per distinct FE model, one per distinct ROM, one per run, and
    with `estimate` one per run for its error estimate after it. Returns (tasks by id in a
    runnable order, per run {"build": [task ids], "simulate": id, "estimate": id or None})."""
    from .pipeline import built_inputs

    fe_tasks, rom_tasks, sims, ests, runs = {}, {}, {}, {}, []
    build = out_dir / "build"                 # the study's own build cache; each task logs in a folder of its own
    for i, p in enumerate(points):
        scene = p.scene
        spec = {"scene": scene.data, "base_dir": str(scene.base_dir), "source": scene.source}
        run_dir = out_dir / "runs" / f"{i:03d}"
        used = []
        for b in scene.bodies:
            name = b["name"]
            fe_hash, rom_hash = built_inputs(scene, b)
            fe_id = rom_id = None
            if fe_hash:
                fe_id = f"fe-{name}-{fe_hash[:16]}"
                if fe_id not in fe_tasks:
                    fe_tasks[fe_id] = Task(fe_id, "preprocess",
                                           dict(spec, body=name, out=str(cache_path(build, name, fe_hash, "fe"))),
                                           [], build / fe_id, f"FE model of {name} ({p.label(knobs)})")
                used.append(fe_id)
            if rom_hash:
                rom_id = f"rom-{name}-{rom_hash[:16]}"
                if rom_id not in rom_tasks:
                    rom_tasks[rom_id] = Task(rom_id, "reduce",
                                             dict(spec, body=name, out=str(cache_path(build, name, rom_hash, "rom")),
                                                  build_dir=str(build)),
                                             [fe_id] if fe_id else [], build / rom_id,
                                             f"ROM of {name} ({p.label(knobs)})")
                used.append(rom_id)
        sim_id = f"run-{i:03d}"
        sims[sim_id] = Task(sim_id, "simulate", dict(spec, build_dir=str(build), out=str(run_dir / "sensors.csv")),
                            list(used), run_dir, f"run {i} ({p.label(knobs)})")
        est_id = f"est-{i:03d}" if estimate else None
        if estimate:
            ests[est_id] = Task(est_id, "estimate", dict(spec, build_dir=str(build)), [sim_id], run_dir,
                                f"error estimate of run {i} ({p.label(knobs)})")
        runs.append({"build": used, "simulate": sim_id, "estimate": est_id})
    return {**fe_tasks, **rom_tasks, **sims, **ests}, runs


# ---------------------------------------------------------------- processes

def _child_env() -> dict:
    env = dict(os.environ)
    env.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    return env


def _command(task: Task) -> list:
    """Write the task's spec beside its log; the command of its worker process."""
    task.folder.mkdir(parents=True, exist_ok=True)
    spec_path = task.folder / f"{task.id}.task.json"
    result = task.folder / f"{task.id}.result.json"
    result.unlink(missing_ok=True)                                 # of an earlier study in DIR
    spec_path.write_text(json.dumps(dict(task.spec, kind=task.kind, result=str(result))))
    return [sys.executable, "-m", "ffrf.study_runner", str(spec_path)]


def _finish(task: Task, code: int, maxrss_kb: float):
    task.rss_mb = maxrss_kb / 1024.0                          # Linux: kilobytes
    path = task.folder / f"{task.id}.result.json"
    if path.is_file():
        task.result = json.loads(path.read_text())
        return
    why = f"killed by signal {-code}" + (" (out of memory?)" if code == -9 else "") if code < 0 else f"exit code {code}"
    log = (task.folder / f"{task.id}.log").read_text().strip().splitlines()
    task.result = {"ok": False, "error": f"the {task.kind} process ended without a result ({why})"
                   + (f": {log[-1]}" if log else "")}


def run_tasks(tasks: dict, jobs: int, progress: Progress, pool=None):
    """Run every task in its own process, at most `jobs` at once, each after its dependencies;
    a task whose dependency failed is not started and fails with that diagnosis. With `pool` (an
    mpi4py.futures.MPIPoolExecutor) each process is started by an MPI worker, on whichever
    node it runs (the study folder must be on a file system they share)."""
    env = _child_env()
    pending, running, done = list(tasks.values()), {}, 0
    try:
        while pending or running:
            before = len(pending)
            for task in list(pending):
                if len(running) >= jobs:
                    break
                deps = [tasks[d] for d in task.deps]
                failed = next((d for d in deps if d.result and not d.result["ok"]), None)
                if failed is not None:
                    task.result = {"ok": False, "error": failed.result["error"],
                                   "stage": failed.result.get("stage", failed.kind)}
                    pending.remove(task)
                    done += 1
                elif all(d.result for d in deps):
                    running[task.id] = (task, LocalProcess(task, env) if pool is None else PoolProcess(task, env, pool))
                    pending.remove(task)
            if not running:
                if len(pending) == before:        # nothing could start: a dependency that never runs
                    raise RuntimeError(f"study tasks wait on each other: {', '.join(t.id for t in pending)}")
                continue
            finished = False
            for tid, (task, proc) in list(running.items()):
                ended = proc.poll()
                if ended is None:
                    continue
                _finish(task, *ended)
                del running[tid]
                done += 1
                finished = True
                r = task.result
                state = f"{r['work_s']:.2f} s" if r["ok"] else f"FAILED: {r['error']}"
                progress.say(f"[{done}/{len(tasks)}] {task.what}: {state}, peak {task.rss_mb:.0f} MB")
            if not finished:
                time.sleep(0.05)
    finally:
        for task, proc in running.values():       # interrupted: stop the processes this study started
            proc.kill()


class LocalProcess:
    """A task's process on this machine."""

    def __init__(self, task: Task, env: dict):
        command = _command(task)
        with open(task.folder / f"{task.id}.log", "w") as log:
            self.proc = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                         env=env, cwd=task.folder)

    def poll(self):
        """None while it runs, then (exit code, peak RSS in kB) from wait4."""
        pid, status, rusage = os.wait4(self.proc.pid, os.WNOHANG)
        if pid == 0:
            return None
        self.proc.returncode = os.waitstatus_to_exitcode(status)      # reaped here by wait4, not by Popen
        return self.proc.returncode, rusage.ru_maxrss

    def kill(self):
        self.proc.kill()
        self.proc.wait()


class PoolProcess:
    """A task's process started by an MPI worker (mpi4py.futures): the same command, and the same
    measurements taken there."""

    def __init__(self, task: Task, env: dict, pool):
        self.future = pool.submit(run_process, _command(task), str(task.folder / f"{task.id}.log"),
                                  str(task.folder), env)

    def poll(self):
        return self.future.result() if self.future.done() else None

    def kill(self):
        self.future.cancel()


def run_process(command: list, log: str, cwd: str, env: dict) -> tuple:
    """Run `command` to its end (on an MPI worker): (exit code, peak RSS in kB). The child starts
    MPI on its own: the worker's launcher variables are not passed on."""
    env = {k: v for k, v in env.items() if not k.startswith(("OMPI_", "PMIX_", "PMI_"))}
    with open(log, "w") as out:
        proc = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT, env=env,
                                cwd=cwd)
    _, status, rusage = os.wait4(proc.pid, 0)
    return os.waitstatus_to_exitcode(status), rusage.ru_maxrss


# ---------------------------------------------------------------- the study

def _remove_stale_runs(runs_dir: Path, n: int):
    """An earlier, larger study's run folders (runs/NNN, NNN >= n) in the folder this one rewrites."""
    if runs_dir.is_dir():
        for old in runs_dir.iterdir():
            if old.is_dir() and re.fullmatch(r"\d{3}", old.name) and int(old.name) >= n:
                shutil.rmtree(old)


def run_study(scene_path, knobs: list, out_dir, reference: str = "finest", sensor: str | None = None,
              jobs: int | None = None, progress: Progress | None = None, target: float | None = None,
              estimate: bool = False, executor: str = "local") -> dict:
    """Run the grid of `knobs` over the scene file, measure each run's error against the
    reference (the finest grid point, or a sensors.csv file) and its cost, write DIR/study.csv,
    DIR/study.md and DIR/pareto.png; return the summary, with `target` the cheapest run whose
    headline error meets it. With `estimate`, each run's own error estimate (multibody/accuracy.py)
    beside its measured error: est_*_rel per source and in total, relative to the run's deflection
    signal, and est_over_true. `executor`: "local" (processes on this machine) or "mpi" (started by
    the MPI workers of `mpirun -n N python -m mpi4py.futures -m ffrf.cli study ...`, N − 1 at a
    time, on any node). Bad input raises InputError before anything is written."""
    from multibody.results import read_sensors_csv

    from contracts.scene import read_scene_file

    progress = progress or Progress(enabled=False)
    t_start, load_start = time.perf_counter(), os.getloadavg()
    scene_path, out_dir = Path(scene_path), Path(out_dir)
    points = expand_grid(read_scene_file(scene_path), knobs, scene_path.resolve().parent, str(scene_path))
    names = [s["name"] for s in points[0].scene.data["sensors"]]
    if not names:
        raise InputError("--sensor", sensor, "the scene has no [[sensors]]; a study compares a sensor's track")
    sensor = sensor if sensor is not None else names[0]
    if sensor not in names:
        raise InputError("--sensor", sensor, f"allowed: {', '.join(names)}")
    if reference == "finest":
        ref_index, ref_track = finest_index(points, knobs), None
    else:
        ref_index = None
        t_ref, tracks, defl = read_sensors_csv(reference, "--reference")
        if sensor not in tracks:
            raise InputError("--reference", reference,
                             f"has no sensor '{sensor}'; it has: {', '.join(tracks) or 'none'}")
        t_end = max(p.scene.data["scene"]["t_end"] for p in points)
        if t_ref[0] > 1e-9 * t_end or t_ref[-1] < t_end * (1 - 1e-9):
            raise InputError("--reference", reference,
                             f"covers t = {t_ref[0]:g}..{t_ref[-1]:g} s; the runs need 0..{t_end:g} s")
        ref_track = (t_ref, tracks[sensor], defl.get(sensor))
    if target is not None and target_problem(target):
        raise InputError("--target", target, target_problem(target))
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise InputError("--jobs", jobs, "allowed: an integer >= 1")
    check_results_folder(out_dir, "--out", STUDY_ENTRIES, "study")    # before its old runs are removed, below
    pool, workers = _mpi_pool() if executor == "mpi" else (None, _cores())
    tasks, runs = plan_tasks(points, knobs, out_dir.resolve(), estimate)   # the processes run in their own folders
    width = max(sum(t.kind == k for t in tasks.values()) for k in STAGES)
    jobs = min(jobs, width) if jobs else max(1, min(workers, width))   # no more at a time than a stage has runs
    progress.say(f"study of {scene_path}: {len(points)} runs ({' x '.join(str(len(k.values)) for k in knobs)}), "
                 f"{sum(t.kind == 'preprocess' for t in tasks.values())} FE models, "
                 f"{sum(t.kind == 'reduce' for t in tasks.values())} ROMs, {jobs} processes at a time")
    build = out_dir.resolve() / "build"              # every entry is in use: never bounded (contracts/cache.py)
    build.mkdir(parents=True, exist_ok=True)
    _remove_stale_runs(out_dir.resolve() / "runs", len(points))
    (build / UNBOUNDED).touch()
    try:
        run_tasks(tasks, jobs, progress, pool)
    finally:
        if pool is not None:
            pool.shutdown()
    rows = _rows(points, tasks, runs, sensor)
    if ref_track is None:
        ref = rows[ref_index]
        if ref["status"] == "ok":
            t_ref, tracks, defl = read_sensors_csv(ref["sensors_csv"])
            ref_track = (t_ref, tracks[sensor], defl.get(sensor))
    for r in rows:
        if r["status"] != "ok":
            continue
        if ref_track is None:
            r["diagnosis"] = f"no error: the reference run {ref_index} failed"
            continue
        t, tracks, defl = read_sensors_csv(r["sensors_csv"])
        r.update(sensor_error(ref_track[0], ref_track[1], t, tracks[sensor], ref_track[2], defl.get(sensor)))
        if r.get("est_total_rel") is not None and r.get("max_defl_err_rel"):
            r["est_over_true"] = r["est_total_rel"] / r["max_defl_err_rel"]
    err_key = headline(rows)
    for r in rows:
        r["reference"] = r["run"] == ref_index
    mask = pareto_mask([r["total_s"] for r in rows],           # the reference is not a point of the front
                       [math.nan if r["reference"] else r.get(err_key, math.nan) for r in rows])
    for r, m in zip(rows, mask):
        r["pareto"] = bool(m)
    meets = None
    if target is not None:
        ok = [r for r in rows if not r["reference"] and r["status"] == "ok" and r.get(err_key, math.inf) <= target]
        meets = min(ok, key=lambda r: r["total_s"])["run"] if ok else None
    alone = knob_lines(rows, knobs, err_key)
    wall = time.perf_counter() - t_start
    ref_text = (f"finest grid point: run {ref_index} ({points[ref_index].label(knobs)})" if ref_index is not None
                else f"file {reference}")
    excursion = next((r["excursion_m"] for r in rows if "excursion_m" in r), math.nan)
    signal = next((r["deflection_signal_m"] for r in rows if "deflection_signal_m" in r), math.nan)
    meta = {"scene": str(scene_path), "about": {
        "grid": " x ".join(f"{k.key} ({', '.join(map(str, k.values))})" for k in knobs) + f" = {len(rows)} runs",
        "reference": ref_text,
        "error": (f"sensor `{sensor}` on common times: max_defl_err_rel, the elastic deflection's max distance to "
                  f"the reference's relative to its deflection signal max|d(t)| = {signal:.6g} m (the headline); "
                  if math.isfinite(signal) else f"sensor `{sensor}` on common times: ")
                 + f"max_err_m, the world position's distance to the reference (max, RMS over time, final), "
                 f"and *_err_rel, the same relative to the reference's excursion max|x(t) − x(0)| = {excursion:.6g} m",
        "cost": "each distinct FE model and ROM built once in its own process and charged in full to every run "
                "that uses it (the cost of the run alone from an empty cache); stage times inside the process, "
                "start-up and imports excluded; simulate after a 2-step warm-up (no JIT compilation counted), "
                f"the median of {REPEATS} runs",
        "study": f"{wall:.1f} s wall with {jobs} process(es) at a time on {_cores()} core(s); "
                 f"{sum(r['status'] != 'ok' for r in rows)} failed run(s); load average (1, 5, 15 min) at the start "
                 f"{' '.join(f'{v:.2f}' for v in load_start)}, at the end "
                 f"{' '.join(f'{v:.2f}' for v in os.getloadavg())} "
                 "(other work on the machine shows up in the times)"}}
    if target is not None:
        meta["about"]["target"] = (f"{err_key} <= {target:g}: " + (f"run {meets} is the cheapest that meets it"
                                   if meets is not None else "no run meets it"))
    outputs = {name: out_dir / name for name in ("study.csv", "study.md", "pareto.png")}
    with atomic_path(outputs["study.csv"]) as tmp:
        write_csv(tmp, rows, knobs)
    with atomic_path(outputs["study.md"]) as tmp:
        tmp.write_text(markdown(rows, knobs, meta, alone))
    with atomic_path(outputs["pareto.png"]) as tmp:
        plot_pareto(tmp, rows, knobs, f"{scene_path.name}: sensor {sensor}, reference {ref_text}", err_key)
    progress.say(f"study: {len(rows)} runs in {wall:.1f} s; wrote {', '.join(str(p) for p in outputs.values())}")
    clean = lambda v: None if isinstance(v, float) and not math.isfinite(v) else v  # noqa: E731
    return {"runs": len(rows), "failed": sum(r["status"] != "ok" for r in rows), "jobs": jobs, "sensor": sensor,
            "reference": ref_text, "target": None if target is None else {"target": target, "run": meets},
            "wall_s": wall, "outputs": {k: str(v) for k, v in outputs.items()},
            "rows": [{k: clean(v) for k, v in r.items()} for r in rows],
            "knobs_alone": [{k: clean(v) for k, v in t.items()} for t in alone]}


def _rows(points: list, tasks: dict, runs: list, sensor: str) -> list:
    """One row per run: its settings, status, stage costs (see the module docstring), diagnosis,
    and its error estimate at `sensor` where one was made."""
    rows = []
    for i, (p, run) in enumerate(zip(points, runs)):
        sim = tasks[run["simulate"]]
        used = [tasks[t] for t in run["build"]] + [sim]
        row = {"run": i, "settings": p.settings, "status": "ok" if sim.result["ok"] else "failed",
               "steps": sim.result.get("steps", ""), "diagnosis": "", "sensors_csv": sim.spec["out"]}
        for stage in STAGES:
            row[f"{stage}_s"] = sum(t.result.get("work_s", math.nan) for t in used if t.kind == stage)
        row["total_s"] = sum(row[f"{s}_s"] for s in STAGES) if sim.result["ok"] else math.nan
        row["peak_rss_mb"] = max(t.rss_mb for t in used if not math.isnan(t.rss_mb)) \
            if any(not math.isnan(t.rss_mb) for t in used) else math.nan
        if not sim.result["ok"]:
            row["diagnosis"] = f"{sim.result.get('stage', 'simulate')}: {sim.result['error']}"
        est = tasks[run["estimate"]].result if run.get("estimate") else {}
        if est.get("ok") and sensor in est["estimates"]:
            e = est["estimates"][sensor]
            row["estimate_s"] = est["work_s"]
            row["est_total_rel"] = e["total_rel"]
            for source in ESTIMATE_SOURCES:
                row[f"est_{source}_rel"] = e[source]["rel"]
        elif est and not est.get("ok") and sim.result["ok"]:
            row["diagnosis"] = f"estimate: {est['error']}"
        rows.append(row)
    return rows


# ---------------------------------------------------------------- the worker

def _work(spec: dict) -> dict:
    """Do one task in this (fresh) process; returns {"work_s": ..., ...}."""
    from contracts.scene import scene_from_dict

    kind = spec["kind"]
    scene = scene_from_dict(spec["scene"], spec["base_dir"], spec["source"])
    progress = Progress(enabled=True)
    if kind == "preprocess":
        from preprocess import preprocess_body
        t0 = time.perf_counter()
        s = preprocess_body(scene, spec["body"], spec["out"], progress=progress)
        return {"work_s": time.perf_counter() - t0, "dofs": s["dofs"]}
    if kind == "reduce":
        if scene.body(spec["body"])["model"] == "beam":
            from reduce.beam import reduce_beam
            t0 = time.perf_counter()
            s = reduce_beam(scene, spec["body"], spec["out"], spec["build_dir"], progress)
        else:
            from reduce import reduce_body        # imports dolfinx, PETSc, SLEPc: start-up, not counted
            t0 = time.perf_counter()
            s = reduce_body(scene, spec["body"], spec["out"], spec["build_dir"], progress=progress)
        return {"work_s": time.perf_counter() - t0, "modes": s["modes"], "frequencies_hz": s["frequencies_hz"]}
    from multibody.results import write_sensors_csv
    from multibody.simulate import simulate

    from .pipeline import body_roms, companions
    if kind == "estimate":                    # the run again, its companion models (built here), the estimate
        from multibody.accuracy import estimate_errors
        t0 = time.perf_counter()
        roms = body_roms(scene, spec["build_dir"], progress, build=False)
        history = simulate(scene, roms)
        models = companions(scene, spec["build_dir"], progress, roms=roms)
        estimates = estimate_errors(scene, roms, history, progress, models)
        return {"work_s": time.perf_counter() - t0, "estimates": {k: e.summary() for k, e in estimates.items()}}
    t0 = time.perf_counter()
    roms = body_roms(scene, spec["build_dir"], progress, build=False)
    load_s = time.perf_counter() - t0
    warm = dict(spec["scene"], scene=dict(spec["scene"]["scene"], t_end=2 * spec["scene"]["solver"]["dt"]))
    simulate(scene_from_dict(warm, spec["base_dir"], spec["source"]), roms)
    times = []
    for _ in range(REPEATS):                   # the median of REPEATS runs, so the front is not timing noise
        t0 = time.perf_counter()
        history = simulate(scene, roms, progress if not times else None)
        times.append(time.perf_counter() - t0)
    sim_s = statistics.median(times)
    with atomic_path(spec["out"]) as tmp:
        write_sensors_csv(tmp, history.t, history.sensors, history.deflections)
    return {"work_s": load_s + sim_s, "steps": int(len(history.t) - 1)}


def worker_main(task_file: str) -> int:
    import logging
    import traceback

    from contracts.errors import SimulationError

    logging.getLogger().setLevel(logging.WARNING)
    spec = json.loads(Path(task_file).read_text())
    t0 = time.perf_counter()
    try:
        result = dict(_work(spec), ok=True)
    except (InputError, SimulationError) as e:
        result = {"ok": False, "error": str(e), "stage": spec["kind"]}
    except Exception as e:  # noqa: BLE001 - a study reports a run's crash as its diagnosis
        traceback.print_exc()
        result = {"ok": False, "error": f"{type(e).__name__}: {e}", "stage": spec["kind"]}
    result.setdefault("work_s", time.perf_counter() - t0)
    with atomic_path(spec["result"]) as tmp:
        tmp.write_text(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(worker_main(sys.argv[1]))
