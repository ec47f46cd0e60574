#!/usr/bin/env python3
"""Cold compile of the solver kernels: the first simulate() of a scene with an empty numba cache,
against the same call with the cache filled by that first run (a new process each).

    .venv/bin/python bench/compile_time.py                            # this checkout
    .venv/bin/python bench/compile_time.py --before /tmp/old          # + the multibody package in
                                                                      #   /tmp/old/multibody (e.g. git archive)
    .venv/bin/python bench/compile_time.py --scenes scenes/slider_crank.toml --rounds 2

Each scene runs with t_end cut to --steps steps (the compile does not depend on the run's
length). Its ROMs are built (or taken from build/) once beforehand, outside the timing. A
round runs every code version once cold (fresh NUMBA_CACHE_DIR) and once warm (same cache
dir, new process), the versions alternating so that both see the same machine load; the load
average is printed before and after. compile = cold − warm.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from harness import ROOT, emit, loadavg, run_worker

SCENES = ("scenes/flexible_pendulum.toml", "scenes/slider_crank.toml")


def worker(args):
    sys.path.insert(0, args.code)
    os.chdir(ROOT)
    t0 = time.perf_counter()
    import multibody
    from ffrf.pipeline import body_roms
    from contracts.scene import load_scene
    from multibody.simulate import simulate
    assert Path(multibody.__file__).resolve().parent == (Path(args.code) / "multibody").resolve(), multibody.__file__
    t_import = time.perf_counter() - t0
    scene = load_scene(args.scene)
    roms = body_roms(scene, build_dir=str(ROOT / "build"))
    scene.data["scene"]["t_end"] = args.steps * scene.data["solver"]["dt"]
    t0 = time.perf_counter()
    simulate(scene, roms)
    emit({"simulate": time.perf_counter() - t0, "import": t_import})


def first_simulate(code: str, scene: str, steps: int, cache: str) -> dict:
    """The worker's timings with numba's cache in `cache` (empty: a cold compile)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": code}
    out = run_worker([sys.executable, __file__, "--worker", "--code", code, "--scene", scene, "--steps", str(steps)],
                     env=env, cwd=ROOT)
    if out.get("failed"):
        sys.exit(f"worker failed ({code}, {scene}):\n{out['stderr']}")
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--before", help="directory holding an older multibody package, to compare with")
    ap.add_argument("--before-label", default="before")
    ap.add_argument("--scenes", nargs="+", default=list(SCENES))
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--code", help=argparse.SUPPRESS)
    ap.add_argument("--scene", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        return worker(args)
    versions = [("this checkout", str(ROOT))] + ([(args.before_label, str(Path(args.before).resolve()))]
                                                  if args.before else [])
    sys.path.insert(0, str(ROOT))
    from ffrf.pipeline import body_roms
    from contracts.scene import load_scene
    for scene in args.scenes:                          # ROMs outside the timing
        body_roms(load_scene(str(ROOT / scene)), build_dir=str(ROOT / "build"))
    print(f"load average before: {loadavg()}", flush=True)
    rows = []
    for r in range(args.rounds):
        for scene in args.scenes:
            for label, code in versions:
                with tempfile.TemporaryDirectory() as cache:
                    cold = first_simulate(code, scene, args.steps, cache)
                    warm = first_simulate(code, scene, args.steps, cache)
                row = (scene, label, cold["simulate"], warm["simulate"], cold["simulate"] - warm["simulate"])
                rows.append(row)
                print(f"round {r + 1}: {scene} [{label}]: first simulate() {row[2]:.1f} s cold, "
                      f"{row[3]:.2f} s from the cache, compile {row[4]:.1f} s  (load {loadavg()})", flush=True)
    print(f"load average after: {loadavg()}\n")
    print("| scene | code | simulate() cold s | from the cache s | compile s |\n|---|---|---|---|---|")
    for scene, label, c, w, d in rows:
        print(f"| {Path(scene).stem} | {label} | {c:.1f} | {w:.2f} | {d:.1f} |")


if __name__ == "__main__":
    main()
