#!/usr/bin/env python3
"""Reduce scaling benchmark: a P2 steel box (1.0 x 0.1 x 0.1 m) at about 1e4, 1e5 and 1e6 DOFs,
10/20/50 modes, free-free and Craig-Bampton (the face x = -L/2 clamped), serial and under
`mpirun -n 2`, through the real API (`scene_from_dict` -> `reduce.reduce_body`), beside scipy's
shift-invert `eigsh` (Exudyn's FEMinterface approach) on the same matrices, and a P1/P2 accuracy
sweep of the first free-free bending frequency.

    .venv/bin/python bench/reduce_scaling.py --wait-idle 300 --json /tmp/reduce.json   # everything
    .venv/bin/python bench/reduce_scaling.py --dofs 1e4 1e5 --parts main               # quick

Every measured run is a fresh process (a fresh `mpirun` for the parallel ones), so its peak
resident memory (getrusage ru_maxrss) is its own; under mpirun it is given for rank 0 and summed
over the ranks. The FE model of each size is built once beforehand (`preprocess_body`, a fresh
process, timed and reported separately) into a temporary directory; each reduction gets its own
empty build directory with a link to that FE file under its build-cache name, so `reduce_body`
finds an up-to-date model and does not rebuild it. Per-stage wall times of rank 0:

- `read`: `read_fe_body` (once on a cache hit: format, content checksum, shape and physics checks, then the model)
- `distribute`: root's scipy matrices (and deflation / right-hand-side vectors) to PETSc; in one
  process the upper triangle of K − σM
- `eigensolve`: the solver's `factorise`, `solve`, `solve_shifted` and `solve_with_static`
  (reduce/eigensolver.py), the factorisation included (the factor's size is MUMPS's INFOG(29)
  or CHOLMOD's entries as PETSc reports them, the flops MUMPS's RINFOG(3); CHOLMOD reports
  none); in one process the block Lanczos solver also records its factorisation and block solve
  times (`solver` in --json)

Serial runs are repeated with each package of --serial-packages (CHOLMOD, reduce's choice in one
process, and MUMPS, its choice under mpirun), so their ratio comes from one invocation.
- `modes other`: the rest of the "modes" stage (rigid modes, Craig-Bampton condensation,
  Rayleigh-Ritz on the final basis, M-orthogonalisation)
- `invariants`: invariants, interface rows, nodal stress modes;  `output`: writing the ROM file
- `api`: the whole `reduce_body` call;  `process`: the whole process as the parent saw it.

`busy` is the average number of cores the rest of the machine kept busy during the run.
Markdown on stdout (the tables of bench/RESULTS.md), progress on stderr, raw data with --json.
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

from harness import (BOX, ROOT, STEEL, box_scene, command_line, emit, gib, loadavg, machine, maxrss, md_head,
                     md_row, mem_progress, mpi_command, pick_size, run_worker, say, timed_on_ranks,
                     wait_for_quiet)

sys.path.insert(0, str(ROOT))

VERSIONS = ("dolfinx", "gmsh", "petsc4py", "mpi4py", "h5py", "meshio")
TARGET = {"dofs": 1e6, "modes": 20, "seconds": 120.0, "bytes": 12 * 2**30}
STAGES = ["read", "distribute", "eigensolve", "modes other", "invariants", "output"]


def reduction_of(method: str, modes: int) -> dict:
    return {"method": method, "modes": modes, **({"frame": "root"} if method == "craig-bampton" else {})}


# --- workers -------------------------------------------------------------------------------

def worker_preprocess(args):
    from mpi4py import MPI
    from contracts.scene import scene_from_dict
    from preprocess import preprocess_body
    comm = MPI.COMM_WORLD
    scene = scene_from_dict(box_scene(args.size, args.order), base_dir=str(Path(args.fe).parent))
    s, api, rss = timed_on_ranks(comm, lambda: preprocess_body(scene, "box", args.fe, comm))
    if comm.rank == 0:
        Path(s["outputs"]["mesh_vtu"]).unlink(missing_ok=True)
        emit({"dofs": s["dofs"], "nodes": s["nodes"], "cells": s["cells"], "api_s": api, "stage_s": s["stage_s"],
              "rss_kib": rss})


def cholmod_memory(F) -> dict:
    """CHOLMOD's own account of its memory (bytes), from PETSc's info view of the factor: what the
    factor holds (memory_inuse: values with the supernodes' padding, and its integer structure)
    and the peak of the factorisation (memory_usage)."""
    import re

    from petsc4py import PETSc
    with tempfile.NamedTemporaryFile("r", suffix=".txt") as f:
        v = PETSc.Viewer().createASCII(f.name, comm=PETSc.COMM_SELF)
        v.pushFormat(PETSc.Viewer.Format.ASCII_INFO)
        F.view(v)
        v.destroy()
        text = f.read()
    out = {}
    for key, name in (("memory_inuse", "cholmod_inuse_bytes"), ("memory_usage", "cholmod_peak_bytes")):
        m = re.search(rf"Common\.{key}\s+([0-9.e+]+)", text)
        if m:
            out[name] = float(m.group(1))
    return out


def worker_reduce(args):
    """One reduce_body run, instrumented from outside (the reduce code is not changed)."""
    from mpi4py import MPI

    import reduce.eigensolver as es
    import reduce.run as run
    from contracts.scene import scene_from_dict

    comm = MPI.COMM_WORLD
    es.SERIAL_PACKAGE = args.package
    times: dict[str, float] = {}
    extra: dict = {"solver": []}

    def timed(name, fn):
        def wrapper(*a, **kw):
            t0 = time.perf_counter()
            try:
                return fn(*a, **kw)
            finally:
                times[name] = times.get(name, 0.0) + time.perf_counter() - t0
        return wrapper

    run.read_fe_body = timed("read", run.read_fe_body)
    es.petsc_matrix = timed("distribute", es.petsc_matrix)
    es.petsc_vectors = timed("distribute", es.petsc_vectors)
    es.BlockShiftInvert.__init__ = timed("distribute", es.BlockShiftInvert.__init__)   # the upper triangle

    depth = [0]

    def eigensolve(fn):
        """fn's time less the distribution inside it (Krylov–Schur's vectors to PETSc); the
        outermost of the solver's calls only (solve_with_static calls the others)."""
        def wrapper(*a, **kw):
            t0, d0 = time.perf_counter(), times.get("distribute", 0.0)
            depth[0] += 1
            try:
                return fn(*a, **kw)
            finally:
                depth[0] -= 1
                if not depth[0]:
                    times["eigensolve"] = times.get("eigensolve", 0.0) + time.perf_counter() - t0 \
                        - (times.get("distribute", 0.0) - d0)
        return wrapper

    def factor_info(F) -> dict:
        if F.getType() == "mumps":
            return {"factor_package": "mumps", "factor_entries": F.getMumpsInfog(29),
                    "factor_flops": F.getMumpsRinfog(3), "mumps_mem_mb_max": F.getMumpsInfog(21),
                    "mumps_mem_mb_sum": F.getMumpsInfog(22), "ordering": F.getMumpsInfog(7)}
        return {"factor_package": F.getType(), "factor_entries": int(F.getInfo()["nz_used"])}   # CHOLMOD: no flops

    factors = []                                    # Krylov–Schur's, recorded as it frees its factor

    def release_and_record(release):
        def wrapper(self):
            if self.factor is not None:
                factors.append(factor_info(self.factor.F))
            return release(self)
        return wrapper
    es.KrylovSchur.release_factor = release_and_record(es.KrylovSchur.release_factor)

    def recorder(destroy):
        def destroy_and_record(self):
            info = {}
            try:
                if isinstance(self, es.BlockShiftInvert):
                    info.update(self.stats, solver="block-lanczos", n=self.M.shape[0],
                                factor_package=getattr(self.factor, "package", es.SERIAL_PACKAGE))
                    if self.factor is not None and es.SERIAL_PACKAGE == "cholmod":
                        info.update(cholmod_memory(self.factor.F))
                else:
                    info.update(solver="krylov-schur", ncv=self.eps.getDimensions()[1],
                                restarts=self.eps.getIterationNumber(), n=self.K.getSize()[0])
            except Exception as e:  # noqa: BLE001 - record what is there
                info["info_error"] = str(e)
            out = destroy(self)                     # Krylov–Schur's factor recorded as it is freed
            if isinstance(self, es.KrylovSchur) and factors:
                info.update(factors.pop())
            extra["solver"].append(info)
            return out
        return destroy_and_record

    for cls in (es.BlockShiftInvert, es.KrylovSchur):
        for name in ("factorise", "solve", "solve_shifted", "solve_with_static"):
            setattr(cls, name, eigensolve(getattr(cls, name)))
        cls.destroy = recorder(cls.destroy)

    build = Path(args.build_dir)
    scene = scene_from_dict(box_scene(args.size, args.order, reduction=reduction_of(args.method, args.modes)), base_dir=str(build))
    progress = mem_progress()
    rss_start = maxrss()
    s, api, rss = timed_on_ranks(comm, lambda: run.reduce_body(scene, "box", build_dir=build, comm=comm, progress=progress))
    if comm.rank != 0:
        return
    t = dict(times)
    t["modes other"] = max(0.0, progress.times.get("modes", 0.0) - t.get("distribute", 0.0) - t.get("eigensolve", 0.0))
    t["invariants"] = progress.times.get("invariants", 0.0)
    t["output"] = progress.times.get("output", 0.0)
    rom_bytes = os.path.getsize(s["rom"])
    emit({
        "method": args.method, "modes": args.modes, "rom_modes": s["modes"], "ranks": comm.size, "dofs": s["dofs"],
        "package": extra["solver"][0].get("factor_package") if extra["solver"] else None,
        "times": t, "stage_s": progress.times, "api_s": api, "rss_kib": rss,
        "rss_start_kib": rss_start, "peak_after_stage_kib": progress.peak_after, "rom_bytes": rom_bytes,
        "frequencies_hz": s["frequencies_hz"], "solver": extra["solver"]})


def worker_eig(args):
    """The bare eigenproblem on the FE file's matrices, free-free: k = modes + 6 eigenpairs nearest
    the shift σ = -1e-7 mean(diag K)/mean(diag M) (reduce/free_free.py's shift), rigid modes
    included, no deflation: reduce's shift_invert_solver (block Lanczos in one process, SLEPc's
    Krylov–Schur under mpirun), or scipy's eigsh."""
    import numpy as np
    from mpi4py import MPI
    from preprocess import read_fe_body
    comm = MPI.COMM_WORLD
    fe = read_fe_body(args.fe)
    K, M = fe.K, fe.M
    del fe
    n = K.shape[0]
    sigma = -1e-7 * float(K.diagonal().mean() / M.diagonal().mean())
    k = args.modes + 6
    rss_before = maxrss()
    t0 = time.perf_counter()
    if args.solver == "scipy":
        from scipy.sparse.linalg import eigsh
        lam = eigsh(K, k=k, M=M, sigma=sigma, which="LM", return_eigenvectors=True)[0]
        info = {}
    else:
        from reduce.eigensolver import shift_invert_solver
        s = shift_invert_solver(comm, K, M, n, sigma)
        lam = s.solve(k)[0]
        info = dict(getattr(s, "stats", {}))
        s.destroy()
    wall = time.perf_counter() - t0
    lam = np.sort(np.asarray(lam).real)
    emit({"solver": args.solver, "dofs": n, "k": k, "sigma": sigma, "wall_s": wall, "rss_kib": [maxrss()],
          "rss_before_kib": rss_before, "lambda": lam.tolist(), "info": info})


# --- parent --------------------------------------------------------------------------------

def launch(kind: str, extra: list[str], ranks: int, args, cwd: Path) -> dict:
    cmd, env = mpi_command([sys.executable, str(Path(__file__).resolve()), "--worker", kind, *extra], ranks,
                           args.mpirun_args)
    return run_worker(cmd, env=env, cwd=cwd, timeout=args.timeout)


def _idle(args):
    """With --wait-idle: wait for other bench/ jobs to end and for an idle machine."""
    if args.wait_idle > 0:
        wait_for_quiet(args.wait_idle)


def build_fe(target: float, order: int, args, tmp: Path, size: float | None = None) -> dict:
    size = size or pick_size(target * args.overshoot, order, None)
    fe = tmp / f"fe-p{order}-{size:.5f}" / "box.fe.h5"
    fe.parent.mkdir(parents=True, exist_ok=True)
    if target >= args.idle_above:
        _idle(args)
    r = launch("preprocess", ["--size", repr(size), "--order", str(order), "--fe", str(fe)], 1, args, fe.parent)
    if r.get("failed"):
        raise SystemExit(f"preprocess failed: {r['stderr']}")
    r.update(target=target, size=size, order=order, fe=str(fe), fe_bytes=fe.stat().st_size)
    say(f"FE model P{order} h = {size * 1e3:.2f} mm: {r['dofs']:,} DOFs, preprocess {r['api_s']:.1f} s")
    return r


def run_reduce(fe: dict, method: str, modes: int, ranks: int, args, tmp: Path, package: str = "cholmod") -> dict:
    from contracts.cache import cache_path
    from preprocess.fe_file import stored_input_hash

    build = Path(tempfile.mkdtemp(prefix="reduce-", dir=tmp))
    os.symlink(fe["fe"], cache_path(build, "box", stored_input_hash(fe["fe"]), "fe"))
    if fe["dofs"] >= args.idle_above:
        _idle(args)
    say(f"reduce {fe['dofs']:,} DOFs P{fe['order']}, {method}, {modes} modes, {ranks} rank(s), "
        f"{package if ranks == 1 else 'mumps'} ...")
    r = launch("reduce", ["--size", repr(fe["size"]), "--order", str(fe["order"]), "--build-dir", str(build),
                          "--method", method, "--modes", str(modes), "--package", package], ranks, args, build)
    shutil.rmtree(build, ignore_errors=True)
    r.update(target=fe["target"], size=fe["size"], order=fe["order"], method=method, modes=modes, ranks=ranks,
             preprocess_s=fe["api_s"])
    if r.get("failed"):
        say(f"  FAILED (exit {r['returncode']}): {r['stderr'][-800:]}")
    else:
        say(f"  api {r['api_s']:.1f} s, RSS sum {gib(sum(r['rss_kib'])):.2f} GiB, "
            f"{json.dumps({k: round(v, 1) for k, v in r['times'].items()})}")
    return r


def run_eig(fe: dict, solver: str, modes: int, args, tmp: Path) -> dict:
    if fe["dofs"] >= args.idle_above:
        _idle(args)
    say(f"eigenproblem {fe['dofs']:,} DOFs, {solver}, {modes} + 6 modes ...")
    r = launch("eig", ["--fe", fe["fe"], "--solver", solver, "--modes", str(modes)], 1, args, tmp)
    r.update(target=fe["target"], solver=solver, modes=modes, dofs=fe["dofs"])
    if r.get("failed"):
        say(f"  FAILED (exit {r['returncode']}): {r['stderr'][-800:]}")
    else:
        say(f"  {r['wall_s']:.1f} s, RSS {gib(r['rss_kib'][0]):.2f} GiB")
    return r


# --- report ----------------------------------------------------------------------------------

def _rel(a, b):
    import numpy as np
    a, b = np.asarray(a, float), np.asarray(b, float)
    m = min(len(a), len(b))
    return float(np.max(np.abs(a[:m] / b[:m] - 1))) if m else float("nan")


def report(data: dict, command: str) -> str:
    info, fes, runs = data["info"], data["fe"], data["runs"]
    m = info["machine"]
    out = ["## Reduce scaling", "",
           f"- date: {info['date']}", f"- machine: {m['nproc']} cores, {m['model']}, {m['mem_gib']:.0f} GiB, "
           f"Linux {m['kernel']}, Python {m['python']}",
           "- " + ", ".join(f"{k} {v}" for k, v in m["versions"].items()) + f"; slepc4py {info['slepc']}, "
           "CHOLMOD (SuiteSparse 5.12, METIS), MUMPS 5.5.1 "
           f"(Debian: PORD ordering only), scipy {info['scipy']}; repo at `{m['commit']}`",
           f"- command: `{command}`",
           f"- body: steel box {BOX[0]} x {BOX[1]} x {BOX[2]} m (E 210 GPa, nu 0.3, rho 7850), tetrahedra, one "
           "interface `root` (the face x = -0.5 m, rigid coupling); free-free: mean-axis frame, 6 rigid modes "
           "deflated; Craig-Bampton: `root` is the frame, clamped (no other interface, so no constraint modes)",
           "- serial runs: one process, OpenBLAS threads at its default (2); `mpirun -n 2` with OPENBLAS_NUM_THREADS=1",
           f"- load average before / after: {info['load_before']} / {info['load_after']}; benchmark wall "
           f"{info['bench_s'] / 60:.0f} min", ""]

    out += ["### FE models (preprocess, built once per size, serial; not part of the reduce times)", ""]
    out += md_head(["P", "target", "h mm", "DOFs", "cells", "preprocess s", "RSS GiB", "FE file MB"])
    for f in fes:
        out.append(md_row([f["order"], f"{f['target']:.0e}" if f["target"] else "(sweep)", f"{f['size'] * 1e3:.2f}", f"{f['dofs']:,}", f"{f['cells']:,}",
                         f"{f['api_s']:.2f}", f"{gib(f['rss_kib'][0]):.2f}", f"{f['fe_bytes'] / 1e6:.0f}"]))
    out.append("")

    main = [r for r in runs if r.get("part") == "main" and not r.get("failed")]
    out += ["### reduce_body: time per stage (s, rank 0) and peak memory", ""]
    out += md_head(["DOFs", "method", "modes", "ranks", "package", *STAGES, "api s", "process s", "cpu / wall",
                  "RSS r0 GiB", "RSS sum GiB", "factor GB", "CHOLMOD in use / peak GiB", "factor Tflop", "factorisation s",
                  "solves s / vectors", "ncv / restarts", "busy"])
    for r in main:
        t = r["times"]
        sv = r["solver"][0] if r["solver"] else {}
        out.append(md_row([f"{r['dofs']:,}", r["method"], r["modes"], r["ranks"], r.get("package"),
                         *(f"{t.get(s, 0.0):.2f}" for s in STAGES),
                         f"**{r['api_s']:.1f}**", f"{r['process_s']:.1f}", f"{r['cpu_s'] / r['process_s']:.2f}",
                         f"{gib(r['rss_kib'][0]):.2f}", f"**{gib(sum(r['rss_kib'])):.2f}**",
                         f"{sv.get('factor_entries', 0) * 8 / 1e9:.2f}",
                         f"{gib(sv['cholmod_inuse_bytes'] / 1024):.2f} / {gib(sv['cholmod_peak_bytes'] / 1024):.2f}"
                         if "cholmod_inuse_bytes" in sv else "–",
                         f"{sv['factor_flops'] / 1e12:.2f}" if "factor_flops" in sv else "–",
                         f"{sv['factor_s']:.1f}" if "factor_s" in sv else "–",
                         f"{sv['solve_s']:.1f} / {sv['vectors']}" if "solve_s" in sv else "–",
                         f"{sv.get('ncv')} / {sv.get('restarts')}" if "ncv" in sv else "–",
                         f"{r['others_busy_cores']:.2f}"]))
    for r in runs:
        if r.get("failed") and r.get("part") == "main":
            out.append(md_row([f"{r['target']:.0e}", r["method"], r["modes"], r["ranks"], r.get("package"), "FAILED: " +
                             r["stderr"].strip().splitlines()[-1][:80] if r["stderr"].strip() else "FAILED",
                             *([""] * 17)]))
    out.append("")

    def ratio_table(title, rss_head, pick, base_of, rss):
        """Rows r (pick(r)) against the serial run base_of(r) of the same case: time and memory."""
        duos = []
        for r in main:
            if pick(r):
                b = next((x for x in main if x["ranks"] == 1 and x["target"] == r["target"] and x["method"] == r["method"]
                          and x["modes"] == r["modes"] and base_of(x)), None)
                if b:
                    duos.append((r, b))
        if not duos:
            return []
        rows = [f"### {title}", "", *md_head(["DOFs", "method", "modes", "eigensolve", "api", rss_head,
                                              "max rel. freq. difference"])]
        for r, b in duos:
            rows.append(md_row([f"{b['dofs']:,}", b["method"], b["modes"],
                              f"{r['times']['eigensolve'] / b['times']['eigensolve']:.2f}",
                              f"**{r['api_s'] / b['api_s']:.2f}**", f"{rss(r) / rss(b):.2f}",
                              f"{_rel(r['frequencies_hz'], b['frequencies_hz']):.1e}"]))
        return rows + [""]

    out += ratio_table("serial: CHOLMOD / MUMPS (same FE file, one invocation; < 1 is faster with CHOLMOD)", "RSS",
                       lambda r: r["ranks"] == 1 and r.get("package") == "cholmod",
                       lambda x: x.get("package") == "mumps", lambda r: r["rss_kib"][0])
    out += ratio_table("mpirun -n 2 / serial (same FE file, same settings; < 1 is faster under mpirun)", "RSS sum",
                       lambda r: r["ranks"] > 1, lambda x: x.get("package") != "mumps", lambda r: sum(r["rss_kib"]))

    # scipy vs slepc
    eig = [r for r in runs if r.get("part") == "eig"]
    if eig:
        out += ["### Bare eigenproblem, same matrices: reduce's shift_invert_solver against scipy "
                "`eigsh(K, M=M, sigma=σ, which='LM')`", "",
                "Free-free, k = modes + 6 eigenpairs nearest σ = -1e-7 mean(diag K)/mean(diag M) (rigid modes included, "
                "no deflation, as Exudyn's FEMinterface does it); wall time from the scipy matrices in memory to the "
                "eigenvalues (PETSc copies and the factorisation included); RSS: peak of the process, and its rise "
                "over the RSS after reading the FE file.", ""]
        out += md_head(["DOFs", "k", "solver", "wall s", "peak RSS GiB", "RSS rise GiB", "scipy / SLEPc time",
                      "scipy / SLEPc RSS rise", "max rel. diff. of the elastic eigenvalues"])
        for tgt in sorted({r["target"] for r in eig}):
            sl = next((r for r in eig if r["target"] == tgt and r["solver"] == "slepc" and not r.get("failed")), None)
            if sl is None:
                out.append(md_row([f"{next(r for r in eig if r['target'] == tgt).get('dofs', 0):,}", args_modes_k(eig),
                                 "scipy", "skipped", "see the reading", "", "", "", ""]))
                continue
            sc = next((r for r in eig if r["target"] == tgt and r["solver"] == "scipy"), None)
            for r in (sl, sc):
                if r is None:
                    continue
                if r.get("failed") or r.get("skipped"):
                    out.append(md_row([f"{r.get('dofs', 0):,}", r.get("modes", 0) + 6, r["solver"],
                                     "skipped" if r.get("skipped") else "FAILED", r.get("note", ""), "", "", "", ""]))
                    continue
                rise = r["rss_kib"][0] - r["rss_before_kib"]
                ratio_t = ratio_m = diff = ""
                if r is sc and sl:
                    ratio_t = f"**{sc['wall_s'] / sl['wall_s']:.1f}**"
                    ratio_m = f"{rise / max(1, sl['rss_kib'][0] - sl['rss_before_kib']):.1f}"
                    diff = f"{_rel(sc['lambda'][6:], sl['lambda'][6:]):.1e}"
                out.append(md_row([f"{r['dofs']:,}", r["k"], r["solver"], f"{r['wall_s']:.2f}", f"{gib(r['rss_kib'][0]):.2f}",
                                 f"{gib(rise):.2f}", ratio_t, ratio_m, diff]))
        out.append("")

    # accuracy
    acc = [r for r in runs if r.get("part") in ("accuracy", "main") and not r.get("failed") and r["method"] == "free-free"]
    acc = [r for r in acc if r.get("part") == "accuracy" or r["modes"] == min(x["modes"] for x in acc)] if acc else []
    if acc:
        p2 = [r for r in acc if r["order"] == 2 and r["ranks"] == 1]
        ref = max(p2, key=lambda r: r["dofs"]) if p2 else None
        out += ["### Accuracy against cost: first free-free bending frequency", "",
                f"Reference: the finest P2 model ({ref['dofs']:,} DOFs): f1 = {ref['frequencies_hz'][0]:.6f} Hz "
                f"(Euler-Bernoulli: {eb_free_free():.2f} Hz; the 3-D solid is lower by shear and rotary inertia). "
                "Cost = preprocess_body + reduce_body wall time, each a fresh serial process.", ""]
        out += md_head(["P", "h mm", "DOFs", "f1 Hz", "rel. error", "preprocess s", "reduce s", "total s", "reduce RSS GiB"])
        seen = set()
        for r in sorted(acc, key=lambda r: (r["order"], -r["size"])):
            key = (r["order"], round(r["size"], 6))
            if key in seen or r["ranks"] != 1:
                continue
            seen.add(key)
            f1 = r["frequencies_hz"][0]
            out.append(md_row([r["order"], f"{r['size'] * 1e3:.2f}", f"{r['dofs']:,}", f"{f1:.4f}",
                             f"{f1 / ref['frequencies_hz'][0] - 1:.2e}" if r is not ref else "(reference)",
                             f"{r['preprocess_s']:.2f}", f"{r['api_s']:.2f}", f"{r['preprocess_s'] + r['api_s']:.2f}",
                             f"{gib(r['rss_kib'][0]):.2f}"]))
        out.append("")

    # target
    out += [f"### Target: 1e6 P2 DOFs, {TARGET['modes']} modes, reduce_body < 120 s and < 12 GiB", ""]
    for r in main:
        if r["target"] != TARGET["dofs"] or r["modes"] != TARGET["modes"]:
            continue
        mem = sum(r["rss_kib"]) * 1024
        ok_t, ok_m, ok_d = r["api_s"] < TARGET["seconds"], mem < TARGET["bytes"], r["dofs"] >= 0.95e6
        how = "serial" if r["ranks"] == 1 else f"mpirun -n {r['ranks']}"
        why = [w for w, ok in (("too few DOFs", ok_d), ("too slow", ok_t), ("too much memory", ok_m)) if not ok]
        out.append(f"- {r['method']}, {how}: {r['dofs']:,} DOFs, reduce_body {r['api_s']:.1f} s (process {r['process_s']:.1f} s), "
                   f"peak RSS {mem / 2**30:.2f} GiB{' (sum over ranks)' if r['ranks'] > 1 else ''}: "
                   f"**{'PASS' if not why else 'FAIL'}**{' (' + ', '.join(why) + ')' if why else ''}")
    out.append("")
    return "\n".join(out)


def args_modes_k(eig) -> int:
    return next((r["k"] for r in eig if "k" in r), 0)


def eb_free_free() -> float:
    lx, ly, lz = BOX
    EI, rhoA = STEEL["E"] * ly * lz**3 / 12, STEEL["rho"] * ly * lz
    return 4.7300**2 / (2 * math.pi * lx**2) * math.sqrt(EI / rhoA)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--dofs", type=float, nargs="+", default=[1e4, 1e5, 1e6])
    p.add_argument("--modes", type=int, nargs="+", default=[10, 20, 50])
    p.add_argument("--methods", nargs="+", default=["free-free", "craig-bampton"])
    p.add_argument("--ranks", type=int, default=2, help="mpirun -n RANKS beside serial, for --mpi-modes (0/1: none)")
    p.add_argument("--mpi-modes", type=int, nargs="+", default=[20])
    p.add_argument("--mpirun-args", default="")
    p.add_argument("--large-cases", nargs="+", default=["free-free:10", "free-free:20", "craig-bampton:20", "free-free:50"],
                   help="method:modes cases at the largest DOF target (each is minutes there), in this order")
    p.add_argument("--parts", nargs="+", default=["main", "eig", "accuracy"],
                   help="main: the reduce table; eig: SLEPc against scipy; accuracy: the P1/P2 sweep")
    p.add_argument("--scipy-dofs", type=float, nargs="+", default=[1e4, 1e5], help="sizes for scipy's eigsh")
    p.add_argument("--eig-modes", type=int, default=20)
    p.add_argument("--p2-sizes", type=float, nargs="+", default=[0.05, 0.02, 0.0075],
                   help="extra P2 mesh sizes (m) for the accuracy sweep, beside the main sizes")
    p.add_argument("--p1-sizes", type=float, nargs="+", default=[0.05, 0.0336, 0.02, 0.0132, 0.0075, 0.005, 0.004])
    p.add_argument("--overshoot", type=float, default=1.02)
    p.add_argument("--wait-idle", type=float, default=0.0, metavar="S")
    p.add_argument("--idle-above", type=float, default=5e4,
                   help="wait for an idle machine (--wait-idle) only before runs of at least this many DOFs")
    p.add_argument("--timeout", type=float, default=3600.0)
    p.add_argument("--json")
    p.add_argument("--report-from", metavar="JSON", help="print the report of an earlier --json file (runs nothing)")
    p.add_argument("--worker", choices=["preprocess", "reduce", "eig"], help=argparse.SUPPRESS)
    p.add_argument("--size", type=float, help=argparse.SUPPRESS)
    p.add_argument("--order", type=int, default=2, help=argparse.SUPPRESS)
    p.add_argument("--fe", help=argparse.SUPPRESS)
    p.add_argument("--build-dir", help=argparse.SUPPRESS)
    p.add_argument("--method", help=argparse.SUPPRESS)
    p.add_argument("--package", default="cholmod", help=argparse.SUPPRESS)
    p.add_argument("--serial-packages", nargs="+", default=["cholmod", "mumps"],
                   help="factorisation packages of the serial runs, side by side (mpirun runs use MUMPS)")
    p.add_argument("--solver", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.worker:
        if args.modes and len(args.modes) == 1:
            args.modes = args.modes[0]
        return {"preprocess": worker_preprocess, "reduce": worker_reduce, "eig": worker_eig}[args.worker](args)

    if args.report_from:
        data = json.loads(Path(args.report_from).read_text())
        data["info"].setdefault("load_after", "?")
        data["info"].setdefault("bench_s", float("nan"))
        print(report(data, data["info"].get("command", "?")))
        return
    import scipy
    import slepc4py
    command = command_line(__file__, argv)
    info = {"date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"), "machine": machine(VERSIONS),
            "slepc": slepc4py.__version__, "scipy": scipy.__version__, "load_before": loadavg()}
    info["command"] = command
    data = {"info": info, "fe": [], "runs": []}
    t_bench = time.perf_counter()

    def save():
        if args.json:
            Path(args.json).write_text(json.dumps(data, indent=1))

    with tempfile.TemporaryDirectory(prefix="ffrf-reduce-bench-") as tmp:
        tmp = Path(tmp)
        say("warm-up (JIT cache) ...")
        warm = build_fe(3e3, 2, argparse.Namespace(**{**vars(args), "wait_idle": 0}), tmp, size=0.06)
        run_reduce(warm, "free-free", 4, 1, argparse.Namespace(**{**vars(args), "wait_idle": 0}), tmp)
        fes = {}
        for tgt in sorted(args.dofs):
            fes[tgt] = build_fe(tgt, 2, args, tmp)
            data["fe"].append(fes[tgt])
        for tgt in sorted(args.dofs):
            if "main" in args.parts:
                cases = [(m, n) for m in args.methods for n in args.modes]
                if tgt == max(args.dofs) and len(args.dofs) > 1:
                    cases = [(c.split(":")[0], int(c.split(":")[1])) for c in args.large_cases]
                for method, modes in cases:
                    for package in args.serial_packages:
                        r = run_reduce(fes[tgt], method, modes, 1, args, tmp, package)
                        r["part"] = "main"
                        data["runs"].append(r)
                        save()
                    if args.ranks > 1 and modes in args.mpi_modes:
                        r = run_reduce(fes[tgt], method, modes, args.ranks, args, tmp)
                        r["part"] = "main"
                        data["runs"].append(r)
                        save()
            if "eig" in args.parts:
                if any(abs(tgt / s - 1) < 0.01 for s in args.scipy_dofs):
                    data["runs"].append({**run_eig(fes[tgt], "slepc", args.eig_modes, args, tmp), "part": "eig"})
                    data["runs"].append({**run_eig(fes[tgt], "scipy", args.eig_modes, args, tmp), "part": "eig"})
                else:
                    data["runs"].append({"part": "eig", "target": tgt, "solver": "scipy", "skipped": True,
                                         "dofs": fes[tgt]["dofs"], "modes": args.eig_modes,
                                         "note": "not run: see the reading"})
                save()
        if "accuracy" in args.parts:
            for order, sizes in ((2, args.p2_sizes), (1, args.p1_sizes)):
                for h in sizes:
                    fe = build_fe(0, order, args, tmp, size=h)
                    data["fe"].append(fe)
                    r = run_reduce(fe, "free-free", 10, 1, args, tmp)
                    r["part"] = "accuracy"
                    data["runs"].append(r)
                    save()
                    Path(fe["fe"]).unlink(missing_ok=True)
    info["load_after"] = loadavg()
    info["bench_s"] = time.perf_counter() - t_bench
    save()
    print(report(data, command))


if __name__ == "__main__":
    main()
