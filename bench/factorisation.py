#!/usr/bin/env python3
"""Sparse Cholesky packages on one FE model: what a shift-and-invert eigensolve pays for.

For the shifted stiffness A = K − σM of an FE file (σ the free–free shift of reduce/free_free.py),
each package in a fresh serial process: analysis + numeric factorisation time, factor entries,
one solve, and solves with 8 and 32 right-hand sides at once (time per vector), the relative
residual, and the process's peak RSS. Packages: PETSc's MUMPS (PORD, the only ordering in
Debian's libmumps) and CHOLMOD (METIS/AMD), and, with --mkl PATH/TO/libmkl_rt.so.2, Intel MKL's
PARDISO through ctypes (not a dependency of ffrf: a side measurement of the best shared-memory
solver at hand). And the dense matrix product rate (dgemm) both BLAS libraries reach here, the
ceiling of any supernodal or multifrontal factorisation.

    .venv/bin/python bench/factorisation.py --size 0.00563 --mkl /path/libmkl_rt.so.2   # 1e6 P2 DOFs

The FE model is the box of bench/reduce_scaling.py at --size (P2), built once into a temporary
directory (or --fe FILE). Markdown on stdout, progress on stderr.
"""
from __future__ import annotations

import argparse
import ctypes
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from harness import ROOT, command_line, emit, gib, loadavg, machine, maxrss, md_head, md_row, run_worker, say

sys.path.insert(0, str(ROOT))

BLOCKS = (1, 8, 32)


def shifted(fe_file):
    from preprocess import read_fe_body
    fe = read_fe_body(fe_file)
    K, M = fe.K, fe.M
    sigma = -1e-7 * float(K.diagonal().mean() / M.diagonal().mean())
    return (K - sigma * M).tocsr()


def petsc_package(A, package):
    """(factor s, entries, solve(B) -> X) with PETSc's Cholesky through `package`, on the SBAIJ
    matrix reduce gives it (reduce.eigensolver.petsc_matrix)."""
    import numpy as np
    from mpi4py import MPI
    from petsc4py import PETSc

    from reduce.eigensolver import petsc_matrix
    n = A.shape[0]
    P = petsc_matrix(MPI.COMM_SELF, A, n)
    ksp = PETSc.KSP().create(PETSc.COMM_SELF)
    ksp.setOperators(P)
    ksp.setType("preonly")
    pc = ksp.getPC()
    pc.setType("cholesky")
    pc.setFactorSolverType(package)
    t0 = time.perf_counter()
    ksp.setUp()
    t = time.perf_counter() - t0
    F = pc.getFactorMatrix()
    entries = F.getMumpsInfog(29) if package == "mumps" else int(F.getInfo()["nz_used"])

    def solve(B):
        k = B.shape[1]
        Bm = PETSc.Mat().createDense((n, k), comm=PETSc.COMM_SELF)
        Bm.setUp()
        Bm.getDenseArray()[:] = B
        Bm.assemble()
        Xm = PETSc.Mat().createDense((n, k), comm=PETSc.COMM_SELF)
        Xm.setUp()
        Xm.assemble()
        F.matSolve(Bm, Xm)
        return np.array(Xm.getDenseArray())
    return t, entries, None, solve


def pardiso_package(A, lib_path):
    """The same with MKL PARDISO (mtype 2: real SPD, upper triangle, METIS nested dissection,
    two-level parallel factorisation, zero-based indices)."""
    import numpy as np

    from preprocess.csr import upper_principal
    lib = ctypes.CDLL(lib_path)
    U = upper_principal(A)
    n = U.shape[0]
    ia, ja, a = U.indptr.astype(np.int32), U.indices.astype(np.int32), U.data
    pt = np.zeros(64, dtype=np.int64)
    iparm = np.zeros(64, dtype=np.int32)
    iparm[[0, 1, 9, 17, 18, 23, 34]] = [1, 2, 13, -1, -1, 1, 1]
    err = ctypes.c_int32(0)

    def i32(v):
        return ctypes.byref(ctypes.c_int32(v))

    def ptr(x):
        return x.ctypes.data_as(ctypes.c_void_p)

    def call(phase, B=None, X=None):
        dummy = np.zeros(1)
        k = 1 if B is None else B.shape[1]
        lib.pardiso(ptr(pt), i32(1), i32(1), i32(2), i32(phase), i32(n), ptr(a), ptr(ia), ptr(ja), None, i32(k),
                    ptr(iparm), i32(0), ptr(B if B is not None else dummy), ptr(X if X is not None else dummy),
                    ctypes.byref(err))
        if err.value:
            raise RuntimeError(f"PARDISO phase {phase}: error {err.value}")
    t0 = time.perf_counter()
    call(11)
    t_an = time.perf_counter() - t0
    call(22)
    t = time.perf_counter() - t0

    def solve(B):
        B = np.asfortranarray(B)
        X = np.zeros_like(B, order="F")
        call(33, B, X)
        return X
    return t, int(iparm[17]), t_an, solve


def worker(args):
    import numpy as np
    A = shifted(args.fe)
    n = A.shape[0]
    if args.package == "pardiso":
        t, entries, t_an, solve = pardiso_package(A, args.mkl)
    else:
        t, entries, t_an, solve = petsc_package(A, args.package)
    rng = np.random.default_rng(0)
    solve(rng.standard_normal((n, 1)))                 # warm-up: first touch of the solve's buffers
    per_vector, res = {}, 0.0
    for k in BLOCKS:
        B = rng.standard_normal((n, k))
        t0 = time.perf_counter()
        X = solve(B)
        per_vector[k] = (time.perf_counter() - t0) / k
        res = max(res, float(np.linalg.norm(A @ X - B) / np.linalg.norm(B)))
    emit({"package": args.package, "n": n, "nnz_A": int(A.nnz), "factor_s": t, "analysis_s": t_an,
          "entries": entries, "per_vector_s": per_vector, "residual": res, "rss_kib": maxrss()})


def gemm_rate(lib_path=None, n=4000):
    """Best of three n x n dgemm, Gflop/s: numpy's BLAS (OpenBLAS here) or MKL's cblas_dgemm."""
    import numpy as np
    a, b, c = np.random.rand(n, n), np.random.rand(n, n), np.zeros((n, n))
    best = 0.0
    for _ in range(3):
        t0 = time.perf_counter()
        if lib_path:
            lib = ctypes.CDLL(lib_path)
            one, zero = ctypes.c_double(1.0), ctypes.c_double(0.0)
            p = [x.ctypes.data_as(ctypes.c_void_p) for x in (a, b, c)]
            lib.cblas_dgemm(101, 111, 111, n, n, n, one, p[0], n, p[1], n, zero, p[2], n)
        else:
            a @ b
        best = max(best, 2 * n**3 / (time.perf_counter() - t0) / 1e9)
    return best


def build_fe(size, tmp):
    fe = Path(tmp) / "box.fe.h5"
    cmd = [sys.executable, str(ROOT / "bench" / "reduce_scaling.py"), "--worker", "preprocess", "--size", repr(size),
           "--order", "2", "--fe", str(fe)]
    subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=tmp)
    return fe


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", type=float, default=0.01325, help="P2 mesh size of the box, m (0.00563: 1e6 DOFs)")
    p.add_argument("--fe", help="an existing FE file instead of building the box")
    p.add_argument("--mkl", help="path to MKL's libmkl_rt.so.2: also measure PARDISO")
    p.add_argument("--packages", nargs="+", default=["mumps", "cholmod", "pardiso"])
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--package", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.worker:
        return worker(args)
    packages = [k for k in args.packages if k != "pardiso" or args.mkl]
    with tempfile.TemporaryDirectory(prefix="ffrf-factor-bench-") as tmp:
        fe = args.fe or build_fe(args.size, tmp)
        rows = []
        for package in packages:
            say(f"{package} ...")
            r = run_worker([sys.executable, __file__, "--worker", "--fe", str(fe), "--package", package]
                           + (["--mkl", args.mkl] if args.mkl else []))
            if r.get("failed"):
                say(f"{package} failed: {r['stderr'][-500:]}")
                continue
            rows.append(r)
    blas = {"OpenBLAS (numpy)": gemm_rate()}
    if args.mkl:
        blas["MKL"] = gemm_rate(args.mkl)
    m = machine()
    out = ["### Cholesky packages on K − σM", "",
           f"- machine: {m['nproc']} cores, {m['model']}; load average after: {loadavg()}",
           f"- command: `{command_line(__file__, argv)}`",
           "- dgemm (4000², best of 3, 2 threads): " + ", ".join(f"{k} {v:.0f} Gflop/s" for k, v in blas.items()), "",
           *md_head(["package", "DOFs", "analysis + factorisation s", "of which analysis s", "factor entries",
                     "factor GB", "1 solve s", "per vector, 8 at once s", "per vector, 32 at once s", "residual",
                     "peak RSS GiB"])]
    for r in rows:
        pv = {int(k): v for k, v in r["per_vector_s"].items()}
        analysis = "" if r["analysis_s"] is None else f"{r['analysis_s']:.1f}"
        out.append(md_row([r["package"], f"{r['n']:,}", f"**{r['factor_s']:.1f}**", analysis, f"{r['entries']:.3e}",
                           f"{r['entries'] * 8 / 1e9:.2f}", f"{pv[1]:.3f}", f"{pv[8]:.3f}", f"{pv[32]:.3f}",
                           f"{r['residual']:.1e}", f"{gib(r['rss_kib']):.2f}"]))
    print("\n".join(out))


if __name__ == "__main__":
    main()
