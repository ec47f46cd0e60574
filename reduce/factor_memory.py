"""Will the factorisation of K − σM fit in memory? The factorisation's analysis (its symbolic
phase) says how large the factor will be before any of it is allocated; reduce compares that with
the memory that is free and, when it does not fit, factorises out of core with MUMPS (its factor
written to disk, ICNTL(22) = 1) in a temporary folder, removed after.

The estimates: MUMPS's (user's guide 5.5, section 6) INFOG(17), the memory of an in-core
factorisation summed over the ranks, and INFOG(27), of an out-of-core one, in millions of bytes;
INFOG(20) the factor's entries (negative: millions of them). CHOLMOD's analysis gives its factor's
entries; its factorisation peaks at 1.29–1.31× their 8 bytes at 1e6 DOFs, 1.34× at 3e5
(bench/RESULTS.md, "Reduce at 1e6 P2 DOFs: block Lanczos" and "CHOLMOD's memory against its
factor's entries"). petsc4py wraps neither phase alone: they are PETSc's C calls here.

`FFRF_REDUCE_MEMORY` (bytes) overrides what counts as free: MemAvailable of /proc/meminfo, which
every rank of one machine shares.
"""
from __future__ import annotations

import ctypes
import os
import shutil
import tempfile

from petsc4py import PETSc

MEMORY_ENV = "FFRF_REDUCE_MEMORY"
OOC_DIR_ENV = "MUMPS_OOC_TMPDIR"     # where MUMPS writes its factor when ICNTL(22) = 1 and no OOC_TMPDIR is set
FACTOR_INFO_DOUBLES = 32             # PETSc's MatFactorInfo: 11 PetscReals in 3.18; room to spare
CHOLMOD_PEAK = 1.31                  # CHOLMOD's factorisation peak over its factor's entries × 8 B


def free_memory() -> int:
    """Bytes the factorisation may take: FFRF_REDUCE_MEMORY if set, else MemAvailable."""
    forced = os.environ.get(MEMORY_ENV)
    if forced:
        return int(float(forced))
    with open("/proc/meminfo") as f:
        for line in f:
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    return 1 << 62                   # unknown: assume it fits


def _petsc_library():
    """libpetsc as this process loaded it."""
    with open("/proc/self/maps") as f:
        path = next((line.split()[-1] for line in f if "/libpetsc" in line and ".so" in line), None)
    if path is None:
        raise RuntimeError("libpetsc is not loaded in this process")
    lib = ctypes.CDLL(path)
    lib.MatFactorInfoInitialize.argtypes = [ctypes.c_void_p]
    lib.MatCholeskyFactorSymbolic.argtypes = [ctypes.c_void_p] * 4
    lib.MatCholeskyFactorNumeric.argtypes = [ctypes.c_void_p] * 3
    return lib


def mumps_count(v: int) -> int:
    """A MUMPS integer count that may be given in millions (negative) beyond 2**31."""
    return v if v >= 0 else -v * 1_000_000


class Factorisation:
    """A = L Lᵀ of the SBAIJ matrix A in two steps, its analysis (`analyse`, then `estimate`) and
    its numbers (`factorise`), on a factor matrix of `package` made by a Cholesky PC; collective
    over A's ranks. `F` is the factor, set up through its own calls (e.g. `F.setMumpsIcntl`
    before `analyse`: the factor reads no options database); the PC and KSP that made it are
    destroyed."""

    def __init__(self, A: PETSc.Mat, package: str):
        ksp = PETSc.KSP().create(A.getComm())
        ksp.setOperators(A)
        ksp.setType(PETSc.KSP.Type.PREONLY)
        pc = ksp.getPC()
        pc.setType(PETSc.PC.Type.CHOLESKY)
        pc.setFactorSolverType(package)
        pc.setFactorSetUpSolverType()
        self.F, self.A, self.package = pc.getFactorMatrix(), A, package
        ksp.destroy()
        pc.destroy()                         # the factor is ours alone now
        self._lib = _petsc_library()
        self._info = (ctypes.c_double * FACTOR_INFO_DOUBLES)()
        self._call(self._lib.MatFactorInfoInitialize(self._info))

    def _call(self, ierr: int):
        if ierr:
            raise PETSc.Error(ierr)

    def analyse(self):
        self._call(self._lib.MatCholeskyFactorSymbolic(self.F.handle, self.A.handle, None, self._info))

    def estimate(self) -> dict:
        """After `analyse`: the bytes of an in-core factorisation (over all ranks), of an out-of-core
        one (MUMPS; CHOLMOD has none: None), and the factor's entries."""
        if self.package == "mumps":
            return {"in_core_bytes": self.F.getMumpsInfog(17) * 1_000_000,
                    "out_of_core_bytes": self.F.getMumpsInfog(27) * 1_000_000,
                    "entries": mumps_count(self.F.getMumpsInfog(20))}
        entries = int(self.F.getInfo()["nz_used"])
        return {"in_core_bytes": int(CHOLMOD_PEAK * 8 * entries), "out_of_core_bytes": None, "entries": entries}

    def factorise(self):
        self._call(self._lib.MatCholeskyFactorNumeric(self.F.handle, self.A.handle, self._info))

    def destroy(self):
        if self.F is not None:
            self.F.destroy()
            self.F = None
        PETSc.garbage_cleanup(self.A.getComm())     # objects petsc4py deferred, now, not at exit


def out_of_core_note(estimate: dict, free: int, package: str) -> str:
    """The one line that says why the factor goes to disk."""
    ooc = estimate["out_of_core_bytes"]
    return (f"the factorisation of K − σM needs ~{estimate['in_core_bytes'] / 2**30:.1f} GiB in core ({package}'s "
            f"analysis) and {free / 2**30:.1f} GiB are free: factorising out of core (MUMPS"
            + (f", ~{ooc / 2**30:.1f} GiB in memory" if ooc else "")
            + f", the factor in a folder of {tempfile.gettempdir()}, removed after)")


class OutOfCore:
    """A fresh folder for MUMPS's factor files in the system's temporary folder (TMPDIR), shared
    by the ranks of one machine and named to MUMPS by MUMPS_OOC_TMPDIR; `close` removes it (after
    the factor is destroyed: MUMPS removes its files then)."""

    def __init__(self, comm):
        self.comm = comm
        path = tempfile.mkdtemp(prefix="ffrf-mumps-ooc-") if comm.rank == 0 else None
        self.path = comm.bcast(path, root=0)
        self._before = os.environ.get(OOC_DIR_ENV)
        os.environ[OOC_DIR_ENV] = self.path

    def close(self):
        if self._before is None:
            os.environ.pop(OOC_DIR_ENV, None)
        else:
            os.environ[OOC_DIR_ENV] = self._before
        self.comm.Barrier()              # every rank's MUMPS has closed its files
        if self.comm.rank == 0:
            shutil.rmtree(self.path, ignore_errors=True)
