"""A = L Lᵀ with CHOLMOD (supernodal, METIS ordering; one process) or MUMPS (one process or
distributed over A's ranks) through PETSc, and solves with many right-hand sides at once (one pass
over the factor for a whole block).

The matrix goes in as a PETSc SBAIJ matrix (its upper triangle, no copy inside CHOLMOD). The
C heap's free pages go back to the system before the analysis and again between the analysis and
the numbers: the factor is allocated as one block that cannot reuse them, and reading a 1e6-DOF FE
file leaves 2.1 GiB of them resident, the analysis 0.4–0.8 GiB more per rank under mpirun
(bench/RESULTS.md, 2026-12-24). So do the factor's own once it is destroyed: the stages after it
(and a simulation in the same process) allocate their large arrays as new mappings, beside 12 GiB
of free heap at 1e6 DOFs.
"""
from __future__ import annotations

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from contracts.errors import InputError
from contracts.process import release_free_heap

from .factor_memory import Factorisation, OutOfCore, free_memory, mumps_count, out_of_core_note

ZERO_PIVOT = (71, 81)        # PETSc's error codes for a zero pivot in LU / Cholesky
LIBRARY_ERROR = 76           # PETSc's error code for an error inside an external package


class Cholesky:
    """The factor of the symmetric positive definite A, an SBAIJ matrix
    (reduce.eigensolver.petsc_matrix) on one rank or several, which the caller keeps and destroys;
    `singular` is the InputError (field, value, allowed) raised at a zero pivot. CHOLMOD (one
    rank), or MUMPS (its null pivots counted, INFOG(28), rather than divided by) when asked for or
    when CHOLMOD's analysis says its factorisation would not fit in the free memory or cannot hold
    the factor: in core if MUMPS's analysis says that fits, else out of core (its factor on disk,
    reduce/factor_memory.py), said on stderr in one line (`progress.warn`, root's). `comm`: A's
    ranks, as the caller made it (A's own communicator goes with A)."""

    def __init__(self, A: PETSc.Mat, singular: tuple, package: str = "cholmod", progress=None, comm=MPI.COMM_SELF):
        self.comm = comm
        self.out_of_core, self.F, f = None, None, None
        release_free_heap()
        try:
            free = self.comm.bcast(free_memory() if self.comm.rank == 0 else None, root=0)   # one machine's
            f = self._analysed(A, package, tolerate_too_large=package != "mumps")
            if f is None or (f.package != "mumps" and f.estimate()["in_core_bytes"] > free):
                if f is not None:
                    f.destroy()
                f = self._analysed(A, "mumps")
            if f.package == "mumps" and f.estimate()["in_core_bytes"] > free:
                f.F.setMumpsIcntl(22, 1)
                self.out_of_core = OutOfCore(self.comm)
                if progress is not None and self.comm.rank == 0:
                    progress.warn(out_of_core_note(f.estimate(), free, "MUMPS"))
            self.F = f.F
            release_free_heap()                      # the analysis' workspace
            f.factorise()
        except PETSc.Error as e:
            if f is not None:
                f.destroy()
            self.F = None
            self.destroy()
            if e.ierr not in ZERO_PIVOT:
                raise
            raise InputError(*singular) from None
        self.n = A.getSize()[0]
        mumps = f.package == "mumps"
        self.package = f.package
        self.entries = mumps_count(self.F.getMumpsInfog(29)) if mumps else int(self.F.getInfo()["nz_used"])
        if mumps and self.F.getMumpsInfog(28) > 0:
            self.destroy()
            raise InputError(*singular)

    def _analysed(self, A: PETSc.Mat, package: str, tolerate_too_large: bool = False) -> Factorisation | None:
        """The analysed factorisation; with `tolerate_too_large`, None where the package's analysis
        fails in its library: CHOLMOD's "problem too large" (its 32-bit indices hold no factor of
        2**31 entries or more, e.g. a 2e6-DOF P2 body's 3.5e9)."""
        f = Factorisation(A, package)
        if package == "mumps":
            f.F.setMumpsIcntl(24, 1)             # null pivots counted: the factor's own matrix, not an option
        try:
            f.analyse()
        except PETSc.Error as e:
            f.destroy()
            if not (tolerate_too_large and e.ierr == LIBRARY_ERROR):
                raise
            return None
        return f

    def solve(self, B: np.ndarray) -> np.ndarray:
        """A⁻¹ B for B (n x k), one rank: one block solve."""
        B = np.asfortranarray(B, dtype=float)
        k = B.shape[1]
        X = np.zeros_like(B, order="F")
        if k == 1:
            b, x = (PETSc.Vec().createWithArray(v[:, 0], comm=PETSc.COMM_SELF) for v in (B, X))
            self.F.solve(b, x)
            return X
        Bm, Xm = (PETSc.Mat().createDense((self.n, k), array=v, comm=PETSc.COMM_SELF) for v in (B, X))
        self.F.matSolve(Bm, Xm)
        for m in (Bm, Xm):
            m.destroy()
        return X

    def destroy(self):
        if self.F is not None:
            self.F.destroy()
            self.F = None
        PETSc.garbage_cleanup(self.comm)            # objects petsc4py deferred, now, not at exit
        release_free_heap()                         # the factor's pages, else resident to the end
        if self.out_of_core is not None:
            self.out_of_core.close()
            self.out_of_core = None


