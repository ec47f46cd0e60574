#!/usr/bin/env python3
"""Preprocess scaling benchmark: a P2 steel box at about 1e4, 1e5 and 1e6 DOFs, serial and under
`mpirun -n 2`, through the real API (`scene_from_dict` -> `preprocess.preprocess_body`).

    .venv/bin/python bench/preprocess_scaling.py                 # the full benchmark (bench/RESULTS.md)
    .venv/bin/python bench/preprocess_scaling.py --dofs 1e4 1e5 --ranks 0   # quick, serial only

Every run is a fresh process (a fresh `mpirun` for the parallel ones), so the peak resident memory
(getrusage ru_maxrss) is that run's own; under mpirun it is reported for rank 0, as the max over
ranks and as the sum over ranks (an upper bound of the simultaneous total). Per-stage wall times
are `contracts.progress.Progress.times` of rank 0 (geometry, meshing, distribution, assembly, gather,
output, and whatever stages preprocess adds); `rest` is the part of the `preprocess_body` call
outside any stage (interface selection, input hash, summary, broadcasts). `api` is the wall time
of the `preprocess_body` call, `process` the wall time of the whole process as the parent saw it
(Python and dolfinx imports, mpirun start-up included). `busy` is the average number of cores the
rest of the machine (other users) kept busy during the run: timings are noisy when it is > 0.

The FE files go to a temporary directory that is deleted afterwards. A small serial warm-up run
first fills the FFCx JIT cache, so no timed run includes form compilation.

The script prints markdown (the tables of bench/RESULTS.md) on stdout, progress on stderr, and
with --json writes the raw measurements.
"""
from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

from harness import (BOX, ROOT, box_scene, command_line, emit, gib, loadavg, machine, maxrss, md_head, md_row,
                     mem_progress, mpi_command, pick_size, run_worker, say, size_for_dofs, timed_on_ranks,
                     wait_for_quiet)

sys.path.insert(0, str(ROOT))

STAGES = ["geometry", "meshing", "distribution", "assembly", "gather", "output"]
TARGET = {"dofs": 1e6, "seconds": 30.0, "bytes": 6 * 2**30}
VERSIONS = ("dolfinx", "gmsh", "petsc4py", "mpi4py", "h5py", "meshio")


# --- worker: one preprocess run (serial, or one rank of an mpirun) -----------------------------

def worker(args) -> None:
    from mpi4py import MPI

    from contracts.scene import scene_from_dict
    from preprocess import preprocess_body

    comm = MPI.COMM_WORLD
    out = Path(args.out_dir) / "box.fe.h5"
    scene = scene_from_dict(box_scene(args.size, args.order, algorithm=args.algorithm, tip=True), base_dir=args.out_dir)
    algorithm = scene.body("box")["mesh"].get("algorithm", "?")
    try:                                                      # what "auto" resolves to
        from preprocess import meshing
        algorithm = meshing.choose_algorithm(algorithm, math.prod(BOX), args.size)
    except (AttributeError, KeyError):
        pass
    progress = mem_progress()
    rss_start = maxrss()
    summary, api, rss = timed_on_ranks(comm, lambda: preprocess_body(scene, "box", out, comm, progress))
    if comm.rank != 0:
        return
    import h5py
    import numpy as np
    files = summary["outputs"]
    file_bytes = {k: os.path.getsize(v) for k, v in files.items()}
    with h5py.File(files["fe_model"], "r") as f:          # vertex count, for the P1 constant
        vertices = int(np.unique(f["cells"][:, :4]).size)
        nnz = {m: int(f[m]["data"].shape[0]) for m in ("M_s", "K")}
    for p in files.values():
        os.unlink(p)
    emit({
        "size": args.size, "order": args.order, "ranks": comm.size, "algorithm": algorithm,
        "dofs": summary["dofs"], "nodes": summary["nodes"], "cells": summary["cells"], "vertices": vertices,
        "nnz": nnz, "mass": summary["mass"], "volume": summary["volume"],
        "interfaces": summary["interfaces"], "quality": summary["quality"],
        "times": dict(progress.times), "api_s": api, "wall_s": summary["wall_s"],
        "rss_kib": rss, "rss_start_kib": rss_start, "peak_after_stage_kib": progress.peak_after,
        "file_bytes": file_bytes,
    })


# --- parent: launch the runs, measure, print ---------------------------------------------------

def launch(size: float, ranks: int, args, tmp: Path) -> dict:
    """Run one preprocess in a fresh process (ranks = 1: plain python, else mpirun -n ranks)."""
    out_dir = Path(tempfile.mkdtemp(prefix=f"run-{ranks}-", dir=tmp))
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--size", repr(size),
           "--order", str(args.order), "--out-dir", str(out_dir), *(["--algorithm", args.algorithm] if args.algorithm else [])]
    cmd, env = mpi_command(cmd, ranks, args.mpirun_args)
    r = run_worker(cmd, env=env, cwd=out_dir, timeout=args.timeout)
    shutil.rmtree(out_dir, ignore_errors=True)
    if r.get("failed"):
        raise SystemExit(f"run failed (exit {r['returncode']}): {r['cmd']}\n{r['stderr']}")
    return r


def _stages(runs: list[dict]) -> list[str]:
    """Stage names in execution order (Progress.times keeps it), known ones first when unordered."""
    seen: list[str] = []
    for r in sorted(runs, key=lambda r: -len(r["times"])):
        for name in r["times"]:
            if name not in seen:
                seen.append(name)
    return seen or list(STAGES)


def _rest(r: dict) -> float:
    return max(0.0, r["api_s"] - sum(r["times"].values()))


def _fmt_ratio(a: float, b: float) -> str:
    return f"{a / b:.2f}" if b > 0.005 else "–"


def calibrate(runs: list[dict]) -> dict:
    """Constants for preprocess/meshing.py from the measured runs: tets per volume/h^3 and nodes
    per tet of the largest mesh (the constants serve large meshes: the memory check and the
    HXT threshold), P2 nodes per tet from P2 runs only, and a per-DOF memory bound."""
    volume = math.prod(BOX)
    per = []
    for r in runs:
        per.append({"dofs": r["dofs"], "ranks": r["ranks"], "order": r["order"], "cells": r["cells"],
                    "tets_per_h3": r["cells"] * r["size"] ** 3 / volume,
                    "p2_nodes_per_tet": r["nodes"] / r["cells"] if r["order"] == 2 else None,
                    "p1_nodes_per_tet": r["vertices"] / r["cells"],
                    "bytes_per_dof": sum(r["rss_kib"]) * 1024 / r["dofs"]})
    pool = [p for p in per if p["order"] == 2] or per
    big_cells = max(p["cells"] for p in pool)
    big = [p for p in pool if p["cells"] >= 0.98 * big_cells]
    avg = lambda key: sum(p[key] for p in big) / len(big)  # noqa: E731
    # Memory: a per-DOF bound only matters for large meshes (the check refuses multi-million-DOF
    # meshes); small runs are dominated by the fixed ~0.2 GiB/rank of Python + dolfinx. Take the
    # worst (sum over ranks) of the runs with >= half the largest DOF count, plus 25 %.
    top = max(p["dofs"] for p in per)
    worst = max(p["bytes_per_dof"] for p in per if p["dofs"] >= 0.5 * top)
    return {
        "per_run": per,
        "TETS_PER_H3": round(avg("tets_per_h3"), 2),
        "P2_NODES_PER_TET": round(avg("p2_nodes_per_tet"), 3) if big[0]["order"] == 2 else None,
        "P1_NODES_PER_TET": round(avg("p1_nodes_per_tet"), 3),
        "BYTES_PER_DOF": float(math.ceil(1.25 * worst / 100) * 100),
        "worst_bytes_per_dof": worst,
    }


def report(runs: list[dict], info: dict, cal: dict, command: str) -> str:
    stages = _stages(runs)
    out = ["## Preprocess scaling", ""]
    m = info["machine"]
    out += [f"- date: {info['date']}", f"- machine: {m['nproc']} cores, {m['model']}, {m['mem_gib']:.0f} GiB, "
            f"Linux {m['kernel']}, Python {m['python']}",
            "- " + ", ".join(f"{k} {v}" for k, v in m["versions"].items()) + f"; repo at `{m['commit']}`",
            f"- command: `{command}`",
            f"- body: steel box {BOX[0]} x {BOX[1]} x {BOX[2]} m, P{runs[0]['order']} tetrahedra "
            f"(gmsh 3-D algorithm: {', '.join(sorted({r['algorithm'] for r in runs}))}, scene default unless "
            "--algorithm; h picked by a gmsh-only pre-pass for target x "
            f"{info['overshoot']} DOFs within 3 %), interfaces `root` (plane) and `tip` (ball); "
            "FE file + VTU written to a temporary directory and deleted",
            f"- load average before / after: {info['load_before']} / {info['load_after']}; benchmark wall "
            f"{info['bench_s']:.0f} s (warm-up included)", ""]
    head = ["target", "ranks", "DOFs", "cells", "h mm", "mesher", *stages, "rest", "api s", "process s",
            "RSS r0 GiB", "RSS max GiB", "RSS sum GiB", "busy"]
    out += md_head(head)
    for r in runs:
        rss = r["rss_kib"]
        row = [f"{r['target']:.0e}", str(r["ranks"]), f"{r['dofs']:,}", f"{r['cells']:,}", f"{r['size'] * 1e3:.2f}",
               r["algorithm"], *(f"{r['times'].get(s, 0.0):.2f}" for s in stages), f"{_rest(r):.2f}", f"**{r['api_s']:.2f}**",
               f"{r['process_s']:.2f}", f"{gib(rss[0]):.2f}", f"{gib(max(rss)):.2f}", f"**{gib(sum(rss)):.2f}**",
               f"{r['others_busy_cores']:.2f}"]
        out.append(md_row(row))
    out.append("")

    ranks = sorted({r["ranks"] for r in runs})
    if len(ranks) > 1:
        n = ranks[-1]
        out += [f"### mpirun -n {n} / serial (same invocation, same mesh size; < 1 is faster under mpirun)", ""]
        head = ["target", *stages, "rest", "api", "process", "RSS r0", "RSS sum"]
        out += md_head(head)
        for tgt in sorted({r["target"] for r in runs}):
            s = next((r for r in runs if r["target"] == tgt and r["ranks"] == 1), None)
            p = next((r for r in runs if r["target"] == tgt and r["ranks"] == n), None)
            if not (s and p):
                continue
            row = [f"{tgt:.0e}", *(_fmt_ratio(p["times"].get(k, 0.0), s["times"].get(k, 0.0)) for k in stages),
                   _fmt_ratio(_rest(p), _rest(s)), f"**{_fmt_ratio(p['api_s'], s['api_s'])}**",
                   _fmt_ratio(p["process_s"], s["process_s"]),
                   _fmt_ratio(p["rss_kib"][0], s["rss_kib"][0]), _fmt_ratio(sum(p["rss_kib"]), sum(s["rss_kib"]))]
            out.append(md_row(row))
        out.append("")

    out += ["### Peak RSS of rank 0 reached by the end of each stage (GiB)", ""]
    head = ["target", "ranks", "start", *stages, "end"]
    out += md_head(head)
    for r in runs:
        pa = r["peak_after_stage_kib"]
        out.append(md_row([f"{r['target']:.0e}", r["ranks"], f"{gib(r['rss_start_kib']):.2f}",
                           *(f"{gib(pa[s]):.2f}" if s in pa else "–" for s in stages), f"{gib(r['rss_kib'][0]):.2f}"]))
    out.append("")

    out += ["### Sizes", ""]
    head = ["target", "ranks", "nodes", "nnz M_s", "nnz K", "FE file MB", "VTU MB", "mass kg", "quality min/mean",
            "interface nodes"]
    out += md_head(head)
    for r in runs:
        fb = r["file_bytes"]
        out.append(md_row([
            f"{r['target']:.0e}", r["ranks"], f"{r['nodes']:,}", f"{r['nnz']['M_s']:,}", f"{r['nnz']['K']:,}",
            f"{fb['fe_model'] / 1e6:.1f}", f"{fb['mesh_vtu'] / 1e6:.1f}", f"{r['mass']:.6g}",
            f"{r['quality']['min']:.3f} / {r['quality']['mean']:.3f}",
            ", ".join(f"{k} {v}" for k, v in r["interfaces"].items())]))
    out.append("")

    out += ["### Target: 1e6 P2 DOFs in < 30 s and < 6 GiB", ""]
    for r in runs:
        if r["target"] != TARGET["dofs"]:
            continue
        mem = sum(r["rss_kib"]) * 1024
        ok_t, ok_m = r["api_s"] < TARGET["seconds"], mem < TARGET["bytes"]
        ok_d = r["dofs"] >= 0.95 * TARGET["dofs"]
        verdict = "PASS" if ok_t and ok_m and ok_d else "FAIL"
        how = "serial" if r["ranks"] == 1 else f"mpirun -n {r['ranks']}"
        why = [w for w, ok in (("too few DOFs", ok_d), ("too slow", ok_t), ("too much memory", ok_m)) if not ok]
        out.append(f"- {how}: {r['dofs']:,} DOFs ({'>=' if ok_d else '<'} 0.95e6), preprocess_body {r['api_s']:.1f} s "
                   f"({'<' if ok_t else '>='} 30 s; whole process {r['process_s']:.1f} s), peak RSS "
                   f"{mem / 2**30:.2f} GiB{' (sum over ranks)' if r['ranks'] > 1 else ''} ({'<' if ok_m else '>='} 6 GiB): "
                   f"**{verdict}**{' (' + ', '.join(why) + ')' if why else ''}")
    out.append("")

    out += ["### Calibration (preprocess/meshing.py)", ""]
    head = ["order", "DOFs", "ranks", "cells", "tets / (V/h³)", "P2 nodes / tet", "P1 nodes / tet",
            "peak bytes / DOF (sum of ranks)"]
    out += md_head(head)
    for p in cal["per_run"]:
        p2 = f"{p['p2_nodes_per_tet']:.3f}" if p["p2_nodes_per_tet"] is not None else "–"
        out.append(f"| P{p['order']} | {p['dofs']:,} | {p['ranks']} | {p['cells']:,} | {p['tets_per_h3']:.3f} | {p2} | "
                   f"{p['p1_nodes_per_tet']:.3f} | {p['bytes_per_dof']:.0f} |")
    from preprocess import meshing
    out += ["", "Suggested constants (mesh-shape constants from the largest mesh; BYTES_PER_DOF = 1.25 x the worst "
            "peak bytes/DOF, summed over ranks, of the runs with at least half the largest DOF count, rounded up "
            "to 100):", "", "```python"]
    for name in ("TETS_PER_H3", "P2_NODES_PER_TET", "P1_NODES_PER_TET", "BYTES_PER_DOF"):
        if cal[name] is not None:
            out.append(f"{name} = {cal[name]}".ljust(32) + f"# now {getattr(meshing, name)}")
    out += ["```", ""]
    return "\n".join(out)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--dofs", type=float, nargs="+", default=[1e4, 1e5, 1e6], help="target DOF counts (default 1e4 1e5 1e6)")
    p.add_argument("--ranks", type=int, default=2, help="mpirun -n RANKS beside each serial run; 0 or 1: serial only")
    p.add_argument("--mpirun-args", default="", help="extra mpirun arguments, e.g. '--bind-to none'")
    p.add_argument("--order", type=int, default=2, choices=(1, 2))
    p.add_argument("--algorithm", help="gmsh 3-D algorithm (default: the scene default)")
    p.add_argument("--overshoot", type=float, default=1.02,
                   help="aim at target x this, so that meshing noise stays at or above the target (default 1.02)")
    p.add_argument("--no-warmup", action="store_true", help="skip the JIT warm-up run")
    p.add_argument("--wait-idle", type=float, default=0.0, metavar="S",
                   help="before each run wait up to S seconds for other bench/ jobs to end and the machine to be "
                        "idle (< 0.3 busy cores)")
    p.add_argument("--timeout", type=float, default=1800.0, help="seconds per run")
    p.add_argument("--json", help="also write the raw measurements here")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--size", type=float, help=argparse.SUPPRESS)
    p.add_argument("--out-dir", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.worker:
        return worker(args)

    command = command_line(__file__, argv)
    info = {"date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"), "machine": machine(VERSIONS),
            "algorithm": args.algorithm, "overshoot": args.overshoot, "load_before": loadavg()}
    rank_list = [1] + ([args.ranks] if args.ranks > 1 else [])
    runs = []
    t_bench = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="ffrf-bench-") as tmp:
        tmp = Path(tmp)
        if not args.no_warmup:
            say("warm-up (JIT cache) ...")
            launch(size_for_dofs(min(args.dofs) / 4, args.order), 1, args, tmp)
        for target in args.dofs:
            size = pick_size(target * args.overshoot, args.order, args.algorithm)
            for ranks in rank_list:
                if args.wait_idle > 0:
                    say(f"machine busy {wait_for_quiet(args.wait_idle):.2f} cores before the run")
                say(f"{target:.0e} DOFs (h = {size * 1e3:.3f} mm), {ranks} rank(s) ...")
                r = launch(size, ranks, args, tmp)
                r["target"] = target
                runs.append(r)
                say(f"  {r['dofs']:,} DOFs, {r['cells']:,} cells, api {r['api_s']:.2f} s, "
                    f"process {r['process_s']:.2f} s, RSS sum {gib(sum(r['rss_kib'])):.2f} GiB, "
                    f"stages {json.dumps({k: round(v, 2) for k, v in r['times'].items()})}")
    info["load_after"] = loadavg()
    info["bench_s"] = time.perf_counter() - t_bench
    cal = calibrate(runs)
    print(report(runs, info, cal, command))
    if args.json:
        Path(args.json).write_text(json.dumps({"info": info, "runs": runs, "calibration": cal}, indent=1))


if __name__ == "__main__":
    main()
