"""Generalised symmetric eigenproblem K φ = λ M φ nearest σ by shift-and-invert with a Cholesky
factorisation of K − σM, and static solves with the same factor.

In one process: block Lanczos (reduce/block_lanczos.py) with CHOLMOD (supernodal, METIS
ordering; reduce/cholesky.py), whose multi-right-hand-side solves cost a fraction of a single
solve per vector. Under mpirun, or for small problems: SLEPc's Krylov–Schur, with CHOLMOD in one
process and MUMPS distributed (CHOLMOD is sequential in PETSc). Both converge each pair to the
relative residual `tol` of the shift-inverted operator, so they return the same pairs
(bench/RESULTS.md "Reduce at 1e6 P2 DOFs"). Both factorise with reduce/cholesky.py, so when its
analysis' estimate of an in-core factorisation exceeds the free memory, the factor goes out of
core (MUMPS, ICNTL(22); reduce/factor_memory.py): in one process still block Lanczos, each block
solve one pass over the factor on disk.

Free–free problems need σ < 0: K is singular, and K − 0·M cannot be factorised. The shift's
factorisation is kept so that static solves with K − σM (Craig–Bampton constraint modes, σ = 0)
reuse it.
"""
from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
from mpi4py import MPI
from petsc4py import PETSc
from slepc4py import SLEPc

from contracts.errors import InputError
from contracts.parallel import gather_rows, row_range, scatter_rows_csr
from contracts.process import release_free_heap
from preprocess.csr import upper_principal
from preprocess.shape_integrals import explicit

from .blas_threads import blas_threads
from .block_lanczos import BlockLanczos
from .cholesky import Cholesky


def petsc_matrix(comm, A: sp.csr_matrix | None, n: int) -> PETSc.Mat:
    """Root's symmetric matrix (n x n: CSR, its upper triangle alone, or a VectorMass) as a
    row-distributed PETSc SBAIJ matrix: the upper triangle only, half the memory of AIJ for K, M
    and the shifted K − σM SLEPc builds, and the input CHOLMOD and MUMPS factorise without a copy
    of their own."""
    indptr, indices, data = scatter_rows_csr(comm, upper_principal(explicit(A)) if comm.rank == 0 else None, n)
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
BLOCK_MIN_DOFS = 5000        # below: Krylov–Schur (the block basis would be a large part of the space)
# Relative residual of each pair in the shift-inverted operator, set by what a ROM needs of its
# modes: the eigenvalues converge as its square, the shapes as it over the relative gap. At 1.4e5
# DOFs (20 Craig–Bampton modes), against a 1e-13 solve: the ROM's frequencies agree to 9e-12 and
# the modes' span to 4e-8, far below a mesh's own error in them (≥ 1e-4), in one block solve
# fewer than SLEPc's default 1e-8 (two fewer than 1e-10) at 1.4e5 and 1e6 DOFs (bench/RESULTS.md,
# "the 1e6 reduce beside its factorisation", sixth session).
TOL = 1e-7


def shift_invert_solver(comm, K: sp.csr_matrix | None, M, n: int, sigma: float,
                        progress=None, singular: tuple | None = None):
    """The eigensolver of (K, M) nearest σ (n DOFs; K, M on root only; K symmetric or its upper
    triangle alone, all that is read; M a sparse matrix or a VectorMass): block Lanczos in one
    process, Krylov–Schur under mpirun or below BLOCK_MIN_DOFS; out of core (MUMPS, its factor
    on disk) when the analysis' estimate of an in-core factorisation (CHOLMOD's in one process,
    MUMPS's under mpirun) exceeds the free memory (reduce/factor_memory.py). K − σM must be
    positive definite; if it is singular, `singular` = (field, value, allowed) is the InputError
    raised."""
    singular = singular or ("K − σM", f"σ = {sigma:.3g}", "singular: the body is not held (a piece "
                            "without reference conditions?)")
    if comm.size == 1 and n >= BLOCK_MIN_DOFS:
        return BlockShiftInvert(K, M, sigma, progress, TOL, singular)
    return KrylovSchur(comm, K, M, n, sigma, progress, TOL, singular)


def _warn_split_pair(progress, values, following: float, sigma: float):
    """A symmetric section has pairs of equal frequencies; keeping one of a pair keeps an
    arbitrary mix of the two (e.g. in- and out-of-plane bending of a square bar)."""
    last = values[-1]
    if progress is not None and abs(following - last) <= 1e-3 * abs(last - sigma):
        f = np.sqrt(max(last, 0.0)) / (2 * np.pi)
        progress.say(f"  warning: the last mode kept ({f:.5g} Hz) has a twin of the same frequency that is "
                     f"not kept: the kept one is an arbitrary mix of the two; ask for one more mode "
                     f"(reduction.modes)")


class BlockShiftInvert:
    """One process: K − σM = L Lᵀ (CHOLMOD; MUMPS, out of core, where that does not fit:
    reduce/cholesky.py), factorised at the first solve, then block Lanczos.
    Keeps the upper triangle of K − σM (in PETSc) until it is factorised and M (the Lanczos inner
    product), not K: the caller may drop its K before the factorisation."""

    def __init__(self, K, M, sigma, progress, tol, singular):
        self.A = petsc_matrix(MPI.COMM_SELF, K - sigma * explicit(M) if sigma else K, K.shape[0])
        self.M, self.sigma, self.progress, self.tol, self.singular = M, sigma, progress, tol, singular
        self.factor = None
        self.stats = {"factor_s": 0.0, "solve_s": 0.0, "solves": 0, "vectors": 0}

    def factorise(self):
        """K − σM = L Lᵀ now (else at the first solve); its matrix is let go."""
        if self.factor is not None:
            return
        t0 = time.perf_counter()
        with blas_threads(None):                   # the factorisation on every core
            self.factor = Cholesky(self.A, self.singular, SERIAL_PACKAGE, self.progress)
        self.A.destroy()
        self.A = None
        self.stats["factor_s"] = time.perf_counter() - t0
        self.stats["factor_entries"] = self.factor.entries

    def _solve(self, B: np.ndarray) -> np.ndarray:
        self.factorise()
        t0 = time.perf_counter()
        with blas_threads(1):                      # bound by memory traffic (reduce/blas_threads.py)
            X = self.factor.solve(B)
        self.stats["solve_s"] += time.perf_counter() - t0
        self.stats["solves"] += 1
        self.stats["vectors"] += B.shape[1]
        return X

    def solve(self, nev: int, deflation: np.ndarray | None = None, start: np.ndarray | None = None):
        """(λ ascending, X (n x nev) M-orthonormal, the largest relative residual); `deflation`:
        M-orthonormal vectors kept out (known eigenvectors); `start`: the Krylov space's first
        block (reduce/block_lanczos.py)."""
        lanczos = BlockLanczos(self._solve, self.M, self.sigma, self.tol)
        with blas_threads(1):                      # its products are bound by memory traffic
            values, X, err, following = lanczos.eigenpairs(nev, deflation, start)
        if self.progress is not None:
            self.progress.say(f"  eigensolve: block Lanczos, {lanczos.n_blocks} blocks of {lanczos.block}")
        self.stats["blocks"] = self.stats.get("blocks", 0) + lanczos.n_blocks
        _warn_split_pair(self.progress, values, following, self.sigma)
        return values, X, err

    def solve_shifted(self, B: np.ndarray) -> np.ndarray:
        """(K − σM)⁻¹ B, one block solve."""
        return self._solve(B)

    def solve_with_static(self, nev: int, B: np.ndarray):
        """(λ, X, the largest relative residual) of `solve` and U = (K − σM)⁻¹ B: U first, one block
        solve, and the Krylov space started from it (11 blocks of 12 instead of 14 of 8 and a
        separate static block: bench/RESULTS.md, "the static solutions as the Lanczos start block")."""
        U = self.solve_shifted(B) if B.shape[1] else B
        return (*self.solve(nev, start=U), U)

    def destroy(self):
        if self.factor is not None:
            self.factor.destroy()
        elif self.A is not None:
            self.A.destroy()


class KrylovSchur:
    """SLEPc's Krylov–Schur, shift-and-invert, on row-distributed SBAIJ copies of root's K and M;
    M-normalised eigenvectors gathered on root. K − σM is factorised here (reduce/cholesky.py,
    MUMPS under mpirun), not inside SLEPc's set-up: the heap is trimmed between its analysis and
    its numbers (0.2 GiB less per rank at 1e6 DOFs), its analysis decides out of core without a
    second one, and the factor can go before the vectors are gathered on root. SLEPc sees
    (K − σM)⁻¹ as a preconditioner that applies the factor (ST matrix mode "shell": no copy of
    K − σM of its own)."""

    def __init__(self, comm, K, M, n, sigma, progress, tol, singular):
        self.comm, self.n = comm, n
        self.K, self.M = petsc_matrix(comm, K, n), petsc_matrix(comm, M, n)
        self.sigma, self.progress, self.tol, self.singular = sigma, progress, tol, singular
        eps = SLEPc.EPS().create(comm=self.K.getComm())
        eps.setOperators(self.K, self.M)
        eps.setProblemType(SLEPc.EPS.ProblemType.GHEP)
        eps.setType(SLEPc.EPS.Type.KRYLOVSCHUR)
        eps.setWhichEigenpairs(SLEPc.EPS.Which.TARGET_REAL)
        eps.setTarget(sigma)
        st = eps.getST()
        st.setType(SLEPc.ST.Type.SINVERT)
        st.setShift(sigma)
        st.setMatMode(SLEPc.ST.MatMode.SHELL)
        ksp = st.getKSP()
        ksp.setType(PETSc.KSP.Type.PREONLY)
        pc = ksp.getPC()
        pc.setType(PETSc.PC.Type.PYTHON)
        self._inverse = _FactorInverse()
        pc.setPythonContext(self._inverse)
        self.eps, self.factor = eps, None

    def factorise(self):
        """K − σM = L Lᵀ now (else at the first solve)."""
        if self.factor is not None:
            return
        A = self.K
        if self.sigma:
            A = self.K.duplicate(copy=True)
            A.axpy(-self.sigma, self.M, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
        package = SERIAL_PACKAGE if self.comm.size == 1 else "mumps"
        try:
            self.factor = self._inverse.factor = Cholesky(A, self.singular, package, self.progress,
                                                               self.comm)
        finally:
            if A is not self.K:
                A.destroy()

    def release_factor(self):
        """The factor freed and its pages returned now; no solve after."""
        if self.factor is not None:
            self.factor.destroy()
        self.factor = self._inverse.factor = None

    def _eigensolve(self, nev: int, deflation: np.ndarray | None):
        """SLEPc's solve: (λ ascending, SLEPc's indices of them, the largest relative error); the
        eigenvectors computed (purified with the factor) but not gathered."""
        eps = self.eps
        ncv = min(self.n, max(2 * nev + 10, 30))
        eps.setDimensions(nev=nev, ncv=ncv)
        eps.setTolerances(self.tol, 500)
        k = 0 if deflation is None else deflation.shape[1]
        k = self.comm.bcast(k, root=0)
        if k:
            eps.setDeflationSpace(petsc_vectors(self.comm, deflation, self.n, k))
        if self.progress is not None:
            last = [-1]

            def monitor(eps_, it, nconv, eig, err):
                if nconv != last[0]:
                    last[0] = nconv
                    self.progress.say(f"  eigensolve: iteration {it}, {min(nconv, nev)}/{nev} converged")
            eps.setMonitor(monitor)
        self.factorise()
        eps.solve()
        nconv = eps.getConverged()
        if nconv < nev:
            raise InputError("reduction.modes", nev, f"SLEPc converged only {nconv} eigenpairs; "
                             "ask for fewer modes or refine the mesh")
        values = np.array([eps.getEigenvalue(i).real for i in range(nev)])
        order = np.argsort(values)
        values = values[order]
        eps.getEigenvector(0, self.K.createVecRight())   # SLEPc forms (and purifies) all of them here
        errors = [eps.computeError(int(i), SLEPc.EPS.ErrorType.RELATIVE) for i in order]
        if nconv > nev:
            _warn_split_pair(self.progress, values, eps.getEigenpair(nev).real, self.sigma)
        return values, order, float(max(errors))

    def _eigenvectors(self, order) -> np.ndarray | None:
        """The eigenvectors of SLEPc's indices `order` as root's columns, one vector at a time."""
        vr = self.K.createVecRight()

        def each():
            for i in order:
                self.eps.getEigenvector(int(i), vr)
                yield vr
        return self._gathered(each(), len(order))

    def _solved(self, B: np.ndarray | None) -> list:
        """(K − σM)⁻¹ b_j for root's columns B (n x k), distributed."""
        self.factorise()
        k = self.comm.bcast(None if B is None else B.shape[1], root=0)
        xs = []
        for b in petsc_vectors(self.comm, B, self.n, k):
            xs.append(self.K.createVecRight())
            self.factor.F.solve(b, xs[-1])
            b.destroy()
        return xs

    def _gathered(self, vectors, k: int) -> np.ndarray | None:
        """k distributed vectors as root's columns (n x k), filled in place (no list of copies
        beside them); None without any."""
        X = np.empty((self.n, k)) if self.comm.rank == 0 else None
        for j, v in enumerate(vectors):
            x = gather_vector(self.comm, v)
            if X is not None:
                X[:, j] = x
        return X if k else None

    def solve(self, nev: int, deflation: np.ndarray | None = None):
        """(λ ascending, X (n x nev) on root, the largest relative error); `deflation`: root's
        M-orthonormal vectors kept out."""
        values, order, error = self._eigensolve(nev, deflation)
        return values, self._eigenvectors(order), error

    def solve_with_static(self, nev: int, B: np.ndarray | None):
        """`solve` and then `solve_shifted` of B (SLEPc's own start vector: it takes one, not a
        block); the factor freed before root gathers the vectors."""
        values, order, error = self._eigensolve(nev, None)
        xs = self._solved(B)
        self.release_factor()
        return values, self._eigenvectors(order), error, self._gathered(xs, len(xs))

    def solve_shifted(self, B: np.ndarray | None) -> np.ndarray | None:
        """x_j = (K − σM)⁻¹ b_j for root's columns B (n x k), with the eigensolver's factorisation;
        gathered on root."""
        xs = self._solved(B)
        return self._gathered(xs, len(xs))

    def destroy(self):
        """Frees the factor and the matrices now (petsc4py defers destroying objects whose
        Python wrappers were dropped to a garbage collection, done here) and returns the heap's
        free pages: root's steps after the eigensolve reuse the memory."""
        self.release_factor()
        self.eps.destroy()
        for A in (self.K, self.M):
            A.destroy()
        PETSc.garbage_cleanup(self.comm)
        release_free_heap()


class _FactorInverse:
    """PETSc's Python preconditioner context that applies (K − σM)⁻¹ by the factor."""

    factor = None

    def apply(self, pc, x, y):
        self.factor.F.solve(x, y)
