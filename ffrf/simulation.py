"""`ffrf simulate`: a scene's run (ffrf/pipeline.py), or with `[accuracy] target` the model that
meets it (ffrf/accuracy_target.py), and its results folder: the output's size checked before
the integration, the outputs derived after it, the folder written atomically
(multibody/results.py) with a manifest naming what ran."""
from __future__ import annotations

import hashlib
import json
import math
import time
from pathlib import Path

import numpy as np

from contracts.errors import InputError
from contracts.files import free_bytes
from contracts.progress import Progress
from contracts.scene import Scene

from .accuracy_target import meet_target
from .pipeline import run_scene


def _run_info(scene: Scene) -> dict:
    """What ran, for the results' manifest: the scene file and a hash of the validated scene
    (every key, defaults filled), and ffrf's version."""
    from . import __version__
    digest = hashlib.sha256(json.dumps(scene.data, sort_keys=True, default=str).encode()).hexdigest()
    return {"scene": str(scene.source), "scene_data_sha256": digest, "ffrf_version": __version__}


def animation_frames(scene: Scene) -> dict:
    """The write_results arguments of the scene's [output] table: max_frames, frame_interval."""
    from multibody.results import DEFAULT_FRAMES
    out = scene.data["output"]
    return {"max_frames": out.get("frames", DEFAULT_FRAMES), "frame_interval": out.get("frame_interval")}


def check_output_space(scene: Scene, roms: dict, out_dir):
    """Refuse, before the integration, a run whose results folder (at most results_size's
    bound) does not fit the free space of `out_dir`'s file system; the error names the knob."""
    from multibody.results import frame_count
    from multibody.results_size import results_bytes
    from multibody.sensor_signals import components
    from multibody.shapes import scene_shapes

    t_end, dt = scene.data["scene"]["t_end"], scene.data["solver"]["dt"]
    steps = math.ceil(t_end / dt * (1 - 1e-12)) + 1        # adaptive: dt is the first step, the steps grow
    frames = animation_frames(scene)
    n_frames = frame_count(steps, frames["max_frames"], t_end, frames["frame_interval"])
    modes = {name: rom.n_modes for name, rom in roms.items()}
    coordinates = sum(7 + m for m in modes.values())
    signals = sum(len(components(s["kind"], modes[s["body"]])) for s in scene.data["sensors"])
    need = results_bytes(scene_shapes(scene, roms), n_frames, steps, coordinates, coordinates,
                         len(scene.data["sensors"]), modes, len(scene.data["joints"]), signals)
    free = free_bytes(out_dir)
    if need > free:
        knob = "output.frame_interval" if frames["frame_interval"] is not None else "output.frames"
        value = frames["frame_interval"] if frames["frame_interval"] is not None else frames["max_frames"]
        fewer = ("fewer frames (output.frames, ffrf simulate --frames), " if n_frames > 2 else
                 f"fewer steps (scene.t_end, solver.dt: {steps} steps are recorded whatever the frames), ")
        raise InputError(knob, value, f"{n_frames} frames make results of up to {need / 1e6:.3g} MB and "
                         f"{out_dir} has {free / 1e6:.3g} MB free; allowed: {fewer}or an --out with room")


def simulate_scene(scene: Scene, out_dir, build_dir="build", progress: Progress | None = None) -> dict:
    """Build what is missing, integrate (with `[accuracy] target`: refine the model until its
    estimate meets the target, ffrf/accuracy_target.py), write DIR/sensors.csv, results.h5, plots
    and the ParaView animation; return the summary of docs/design.md section 3."""
    from multibody.results import write_results
    from multibody.shapes import scene_shapes

    progress = progress or Progress(enabled=False)
    t0 = time.perf_counter()
    target = None
    if scene.data["accuracy"].get("target") is not None:
        run, target = meet_target(scene, build_dir, progress)
        check_output_space(run.scene, run.roms, out_dir)
    else:
        run = run_scene(scene, build_dir, progress, check=lambda roms: check_output_space(scene, roms, out_dir))
    from multibody.outputs import with_outputs
    with progress.stage("outputs", "joint reactions, drive power, sensor signals"):
        history = with_outputs(run.scene, run.roms, run.history)
    shapes = scene_shapes(run.scene, {b.name: b.rom for b in history.bodies})
    with progress.stage("results", f"writing results to {out_dir}"):
        outputs = write_results(Path(out_dir), history, estimates=run.estimates, run_info=_run_info(scene),
                                shapes=shapes, **animation_frames(scene))
    E = history.energy["total"]
    out = {"steps": int(len(history.t) - 1), "wall_s": time.perf_counter() - t0, "simulate_s": run.simulate_s,
           "integrate_s": run.integrate_s, "estimate_s": run.estimate_s, "energy": {"initial": float(E[0]), "final": float(E[-1])},
           "max_constraint_violation": float(np.max(history.constraint_residual)),
           "accuracy": {name: e.summary() for name, e in run.estimates.items()},
           "outputs": {k: str(v) for k, v in outputs.items()}}
    if run.scene.data["solver"]["adaptive"]:
        h = np.diff(history.t)
        out["step_control"] = {"rejected": history.rejected_steps, "h_min": float(h.min()), "h_max": float(h.max())}
    if target is not None:
        out["accuracy_target"] = target
    return out
