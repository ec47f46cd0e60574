#!/usr/bin/env python3
"""What `--accuracy X` costs against the cheapest grid point that meets X, both ways a user can
run that point: built and run alone (bench/accuracy_target.py's cost, the accuracy issue's ratio),
and as `ffrf simulate` runs it by default, stating its own error (its estimate's companions
built and run too). Alternated round by round, each from an empty build cache, after one
warm-up of each (numba's kernels and the meshing process as every run finds them).

    .venv/bin/python bench/accuracy_cost.py                          # every case, 3 rounds
    .venv/bin/python bench/accuracy_cost.py pendulum:0.1 --rounds 5

The cheapest grid points are those of bench/RESULTS.md "Accuracy targets against study grids"
and "The loop's cost again, and its floor" (stiffened, as the grid's points are). Prints a
Markdown table for bench/RESULTS.md: per round, the seconds of each and the two ratios.
"""
from __future__ import annotations

import argparse
import copy
import sys
import tempfile
import time

from harness import ROOT, command_line, loadavg, md_head, md_row

sys.path.insert(0, str(ROOT))

from accuracy_target import CASES, cold_run, model  # noqa: E402
from contracts.progress import Progress  # noqa: E402
from contracts.scene import load_scene, scene_from_dict  # noqa: E402
from ffrf.accuracy_target import meet_target  # noqa: E402
from ffrf.pipeline import run_scene  # noqa: E402

# case:target -> the cheapest grid point that meets it in truth: (dt, modes, mesh refinement f)
POINTS = {
    "spin-up-stiffened:0.1": (0.032, 8, 0.5),
    "slider-crank-beam:0.1": (8e-5, 1, 0.5),
    "slider-crank-beam:0.02": (8e-5, 1, 0.5),
    "slider-crank:0.1": (4e-5, 4, 1.0),
    "slider-crank:0.02": (4e-5, 4, 1.0),
    "pendulum:0.1": (6.25e-5, 16, 1.0),
    "pendulum:0.02": (3.125e-5, 16, 1.0),
}


def timed(call) -> tuple:
    """(seconds, result) of call(build dir) in a fresh build cache."""
    with tempfile.TemporaryDirectory(prefix="ffrf-cost-") as build:
        t0 = time.perf_counter()
        out = call(build)
        return time.perf_counter() - t0, out


def measure(key: str, rounds: int) -> list:
    name, target = key.split(":")
    case = CASES[name]
    base = load_scene(ROOT / "scenes" / case.scene)
    data = copy.deepcopy(base.data)
    data["accuracy"].update(target=float(target))
    scene = scene_from_dict(data, base.base_dir, base.source)
    point = model(base, case, *POINTS[key])                   # its estimate off: built and run alone
    stated = copy.deepcopy(point.data)
    stated["accuracy"]["estimate"] = True
    stated = scene_from_dict(stated, base.base_dir, base.source)

    def loop(build):
        return meet_target(scene, build, Progress(enabled=False))[1]

    def with_estimate(build):
        e = run_scene(stated, build, Progress(enabled=False)).estimates[case.sensor]
        return e.relative(e.total_m)
    timed(loop), cold_run(point), timed(with_estimate)      # warm-up
    rows = []
    for r in range(rounds):
        t_loop, report = timed(loop)
        t_point = cold_run(point)[1]
        t_stated, rel = timed(with_estimate)
        rows.append([key, r + 1, f"{t_loop:.3f} ({len(report['models'])})", f"{100 * report['models'][-1]['total_rel']:.3g} %",
                     f"{t_point:.3f}", f"{t_stated:.3f}", f"{100 * rel:.3g} %", f"**{t_loop / t_point:.2f}**",
                     f"**{t_loop / t_stated:.2f}**"])
        print(md_row(rows[-1]), flush=True)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("cases", nargs="*", default=list(POINTS), metavar="CASE:TARGET", help=", ".join(POINTS))
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args(argv)
    for key in args.cases:
        if key not in POINTS:
            ap.error(f"unknown case {key!r}; allowed: {', '.join(POINTS)}")
    print(f"`{command_line('bench/accuracy_cost.py', argv)}`; load average at the start {loadavg()}\n")
    print("\n".join(md_head(["case:target", "round", "loop s (models)", "its estimate", "grid point alone s",
                             "grid point with its estimate s", "that estimate", "loop / alone",
                             "loop / with its estimate"])), flush=True)
    t0 = time.perf_counter()
    for key in args.cases:
        measure(key, args.rounds)
    print(f"\n{time.perf_counter() - t0:.0f} s; load average at the end {loadavg()}")


if __name__ == "__main__":
    main()
