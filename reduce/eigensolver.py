"""Generalised symmetric eigenproblem K φ = λ M φ with SLEPc: Krylov–Schur, shift-and-invert
with a Cholesky factorisation of K − σM: CHOLMOD in one process (supernodal, METIS ordering;
faster than Debian's PORD-only MUMPS, bench/RESULTS.md "Reduce at 1e6 P2 DOFs"), MUMPS
distributed under mpirun (CHOLMOD is sequential in PETSc).

Free–free problems need σ < 0: K is singular, and K − 0·M cannot be factorised. The shift's
factorisation is kept so that static solves with K − σM (Craig–Bampton constraint modes, σ = 0)
reuse it.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from mpi4py import MPI
from petsc4py import PETSc
from slepc4py import SLEPc

from contracts.errors import InputError
from contracts.parallel import gather_rows, row_range, scatter_rows_csr


def upper_triangle(A: sp.csr_matrix) -> sp.csr_matrix:
    """The entries of A on and above the diagonal, by a mask on the CSR arrays (no round trip
    through COO as scipy.sparse.triu makes; bench/RESULTS.md)."""
    A = sp.csr_matrix(A)
    A = A if A.has_sorted_indices else A.sorted_indices()       # PETSc's SBAIJ wants sorted rows
    n = A.shape[0]
    rows = np.repeat(np.arange(n, dtype=A.indices.dtype), np.diff(A.indptr))
    keep = A.indices >= rows
    indptr = np.zeros(n + 1, dtype=A.indptr.dtype)
    np.cumsum(np.bincount(rows[keep], minlength=n), out=indptr[1:])
    return sp.csr_matrix((A.data[keep], A.indices[keep], indptr), shape=A.shape)


def petsc_matrix(comm, A: sp.csr_matrix | None, n: int) -> PETSc.Mat:
    """Root's CSR matrix (n x n, symmetric) as a row-distributed PETSc SBAIJ matrix: the upper
    triangle only, half the memory of AIJ for K, M and the shifted K − σM SLEPc builds, and the
    input CHOLMOD and MUMPS factorise without a copy of their own."""
    indptr, indices, data = scatter_rows_csr(comm, upper_triangle(A) if comm.rank == 0 else None, n)
    r0, r1 = row_range(n, comm.size, comm.rank)
    P = PETSc.Mat().createSBAIJ(size=((r1 - r0, n), (r1 - r0, n)), bsize=1, csr=(indptr, indices, data), comm=comm)
    P.assemble()
    return P


def petsc_vectors(comm, cols: np.ndarray | None, n: int, k: int) -> list:
    """Root's dense columns (n x k) as distributed PETSc vectors."""
    r0, r1 = row_range(n, comm.size, comm.rank)
    vecs = []
    for j in range(k):
        v = PETSc.Vec().createMPI((r1 - r0, n), comm=comm)
        col = np.ascontiguousarray(cols[:, j]) if comm.rank == 0 else None
        local = np.empty(r1 - r0)
        counts = [b - a for a, b in (row_range(n, comm.size, r) for r in range(comm.size))]
        displs = [row_range(n, comm.size, r)[0] for r in range(comm.size)]
        comm.Scatterv([col, (counts, displs), MPI.DOUBLE] if comm.rank == 0 else None, local, root=0)
        v.setArray(local)
        vecs.append(v)
    return vecs


def gather_vector(comm, v: PETSc.Vec) -> np.ndarray | None:
    return gather_rows(comm, v.getArray().copy())


SERIAL_PACKAGE = "cholmod"   # bench/reduce_scaling.py --serial-packages cholmod mumps compares the two
ZERO_PIVOT = (71, 81)        # PETSc's error codes for a zero pivot in LU / Cholesky


class ShiftInvertEigensolver:
    """Lowest `nev` eigenpairs of (K, M) nearest σ; M-normalised eigenvectors gathered on root.

    K − σM must be positive definite; if it is singular, `singular` = (field, value, allowed)
    is the InputError raised (default: a generic one)."""

    def __init__(self, K: PETSc.Mat, M: PETSc.Mat, sigma: float, progress=None, tol: float = 1e-10,
                 singular: tuple | None = None):
        self.comm = K.getComm().tompi4py()
        self.K, self.M, self.sigma, self.progress, self.tol = K, M, sigma, progress, tol
        self.singular = singular or ("K − σM", f"σ = {sigma:.3g}", "singular: the body is not held (a piece "
                                     "without reference conditions?)")
        eps = SLEPc.EPS().create(comm=K.getComm())
        eps.setOptionsPrefix(f"ffrf{id(self)}_")   # its own: the MUMPS option below is this solver's only
        eps.setOperators(K, M)
        eps.setProblemType(SLEPc.EPS.ProblemType.GHEP)
        eps.setType(SLEPc.EPS.Type.KRYLOVSCHUR)
        eps.setWhichEigenpairs(SLEPc.EPS.Which.TARGET_REAL)
        eps.setTarget(sigma)
        st = eps.getST()
        st.setType(SLEPc.ST.Type.SINVERT)
        st.setShift(sigma)
        ksp = st.getKSP()
        ksp.setType(PETSc.KSP.Type.PREONLY)
        pc = ksp.getPC()
        pc.setType(PETSc.PC.Type.CHOLESKY)
        package = SERIAL_PACKAGE if self.comm.size == 1 else "mumps"
        pc.setFactorSolverType(package)            # CHOLMOD stops at a zero pivot; MUMPS counts null
        if package == "mumps":                     # pivots (INFOG(28)) instead of dividing by them
            PETSc.Options().setValue(f"{ksp.getOptionsPrefix()}mat_mumps_icntl_24", 1)
        self.eps, self.ksp = eps, ksp
        self._ready = False

    def _factorise(self):
        """K − σM = L Lᵀ, inside EPSSetUp."""
        try:
            self.eps.setUp()
        except PETSc.Error as e:
            if e.ierr not in ZERO_PIVOT:
                raise
            raise InputError(*self.singular) from None
        F = self.ksp.getPC().getFactorMatrix()
        if F.getType() == "mumps" and F.getMumpsInfog(28) > 0:
            raise InputError(*self.singular)
        self._ready = True

    def solve(self, nev: int, deflation: list | None = None):
        eps = self.eps
        n = self.K.getSize()[0]
        ncv = min(n, max(2 * nev + 10, 30))
        eps.setDimensions(nev=nev, ncv=ncv)
        eps.setTolerances(self.tol, 500)
        if deflation:
            eps.setDeflationSpace(deflation)
        if self.progress is not None:
            last = [-1]

            def monitor(eps_, it, nconv, eig, err):
                if nconv != last[0]:
                    last[0] = nconv
                    self.progress.say(f"  eigensolve: iteration {it}, {min(nconv, nev)}/{nev} converged")
            eps.setMonitor(monitor)
        self._factorise()
        eps.solve()
        nconv = eps.getConverged()
        if nconv < nev:
            raise InputError("reduction.modes", nev, f"SLEPc converged only {nconv} eigenpairs; "
                             "ask for fewer modes or refine the mesh")
        vr = self.K.createVecRight()
        values, vectors, errors = [], [], []
        for i in range(nev):
            lam = eps.getEigenpair(i, vr).real
            errors.append(eps.computeError(i, SLEPc.EPS.ErrorType.RELATIVE))
            values.append(lam)
            vectors.append(gather_vector(self.comm, vr))
        order = np.argsort(values)
        values = np.array(values)[order]
        X = np.column_stack([vectors[i] for i in order]) if self.comm.rank == 0 else None
        if nconv > nev:
            self._warn_split_pair(values, eps.getEigenpair(nev).real)
        return values, X, float(max(errors))

    def _warn_split_pair(self, values, following: float):
        """A symmetric section has pairs of equal frequencies; keeping one of a pair keeps an
        arbitrary mix of the two (e.g. in- and out-of-plane bending of a square bar)."""
        last = values[-1]
        if self.progress is not None and abs(following - last) <= 1e-3 * abs(last - self.sigma):
            f = np.sqrt(max(last, 0.0)) / (2 * np.pi)
            self.progress.say(f"  warning: the last mode kept ({f:.5g} Hz) has a twin of the same frequency that is "
                              f"not kept: the kept one is an arbitrary mix of the two; ask for one more mode "
                              f"(reduction.modes)")

    def solve_shifted(self, rhs: list) -> np.ndarray | None:
        """x_j = (K − σM)⁻¹ b_j with the eigensolver's factorisation; columns gathered on root."""
        if not self._ready:          # factorise K − σM without an eigensolve (no normal modes asked)
            self.eps.setDimensions(nev=1)
            self._factorise()
        x = self.K.createVecRight()
        out = []
        for b in rhs:
            self.ksp.solve(b, x)
            out.append(gather_vector(self.comm, x))
        return np.column_stack(out) if self.comm.rank == 0 and out else None

    def destroy(self):
        PETSc.Options().delValue(f"{self.ksp.getOptionsPrefix()}mat_mumps_icntl_24")
        self.eps.destroy()
