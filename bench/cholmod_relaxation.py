#!/usr/bin/env python3
"""CHOLMOD's memory against its factor's entries, by supernodal relaxation.

reduce's memory target counts the factor as its entries × 8 B (CHOLMOD's `lnz`, what PETSc reports
as nz_used). CHOLMOD holds more than that (its supernodes' explicit zeros from relaxed amalgamation,
and the supernodes' integer structure) and peaks higher still during the factorisation (the update
matrices). How much of that do its relaxation parameters (CHOLMOD user guide: Common->nrelax,
zrelax; PETSc's -mat_cholmod_nrelax, -mat_cholmod_zrelax) decide? Each setting factorises the
interior stiffness K_ii of the Craig–Bampton box (bench/reduce_scaling.py: its interface `root`,
the face x = -L/2, clamped) in a fresh process, and reports CHOLMOD's own account (memory_inuse after, memory_usage
the peak), the factorisation's time and the process's peak RSS.

    .venv/bin/python bench/cholmod_relaxation.py --fe FE.h5     # e.g. bench/reduce_scaling.py's 1e6 box

Markdown on stdout, progress on stderr.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

from harness import ROOT, command_line, emit, gib, loadavg, maxrss, md_head, md_row, run_worker, say

sys.path.insert(0, str(ROOT))

SETTINGS = {                       # name -> PETSc options (CHOLMOD's defaults: nrelax 4,16,48, zrelax 0.8,0.1,0.05)
    "CHOLMOD's default": {},
    "no relaxation": {"mat_cholmod_nrelax": "1,1,1", "mat_cholmod_zrelax": "0,0,0"},
    "twice the default": {"mat_cholmod_nrelax": "8,32,96", "mat_cholmod_zrelax": "1.6,0.2,0.1"},
}


def worker(args):
    import numpy as np
    import scipy.sparse as sp
    from petsc4py import PETSc

    for k, v in json.loads(args.options).items():
        PETSc.Options().setValue(k, v)
    from preprocess.fe_file import read_fe_body
    from reduce.coupling import interface_dofs
    from reduce.eigensolver import petsc_matrix
    from reduce.factor_memory import Factorisation
    from reduce_scaling import cholmod_memory

    fe = read_fe_body(args.fe)
    free = np.setdiff1d(np.arange(fe.K.shape[0]), interface_dofs(fe.interfaces["root"].nodes))
    K = sp.triu(fe.K.tocsr()[free][:, free]).tocsr()
    del fe
    A = petsc_matrix(PETSc.COMM_SELF, K, K.shape[0])
    del K
    f = Factorisation(A, "cholmod")
    t0 = time.perf_counter()
    f.analyse()
    t1 = time.perf_counter()
    entries = f.estimate()["entries"]
    f.factorise()
    t2 = time.perf_counter()
    emit({"dofs": len(free), "entries": entries, "analysis_s": t1 - t0, "factorisation_s": t2 - t1,
          **cholmod_memory(f.F), "rss_kib": maxrss()})


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--fe", required=True, help="an FE file of the box (bench/reduce_scaling.py --worker preprocess)")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--options", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.worker:
        return worker(args)
    print(f"`{command_line(__file__)}`; load average at the start {loadavg()}\n")
    print("\n".join(md_head(["relaxation", "PETSc options", "DOFs", "factor entries", "analysis s", "factorisation s",
                             "CHOLMOD in use GiB (/ entries x 8 B)", "CHOLMOD peak GiB (/ entries x 8 B)",
                             "process peak RSS GiB"])))
    for name, options in SETTINGS.items():
        say(f"{name} ...")
        r = run_worker([sys.executable, __file__, "--worker", "--fe", args.fe, "--options", json.dumps(options)])
        if r.get("failed"):
            raise SystemExit(f"{name}: {r['stderr'][-800:]}")
        size = 8 * r["entries"]
        print(md_row([name, " ".join(f"-{k} {v}" for k, v in options.items()) or "none", f"{r['dofs']:,}",
                      f"{r['entries']:.4g}", f"{r['analysis_s']:.1f}", f"{r['factorisation_s']:.1f}",
                      f"{gib(r['cholmod_inuse_bytes'] / 1024):.2f} ({r['cholmod_inuse_bytes'] / size:.3f})",
                      f"{gib(r['cholmod_peak_bytes'] / 1024):.2f} ({r['cholmod_peak_bytes'] / size:.3f})",
                      f"{gib(r['rss_kib']):.2f}"]), flush=True)
    print(f"\nload average at the end {loadavg()}")


if __name__ == "__main__":
    main()
