"""MPI helpers: gather distributed rows to rank 0 (buffer-based, no pickling), run a serial
step on rank 0 while the other ranks learn whether it failed, and end a command on all ranks
together."""
from __future__ import annotations

import json
import sys
import time

import numpy as np
from mpi4py import MPI
import scipy.sparse as sp

from .errors import InputError


def gather_rows(comm, local: np.ndarray, root: int = 0):
    """Concatenate each rank's rows (in rank order) on `root`; None elsewhere."""
    local = np.ascontiguousarray(local)
    tail = local.shape[1:]
    width = int(np.prod(tail)) if tail else 1
    counts = np.zeros(comm.size, dtype=np.int64)
    comm.Allgather(np.array([local.shape[0] * width], dtype=np.int64), counts)
    out = np.empty((counts.sum() // width, *tail), dtype=local.dtype) if comm.rank == root else None
    comm.Gatherv(local, (out, counts) if comm.rank == root else None, root=root)
    return out


def gather_csr(comm, A, root: int = 0) -> sp.csr_matrix | None:
    """A distributed PETSc AIJ/BAIJ matrix as one scipy CSR matrix on `root` (global numbering).

    Index arrays stay in PETSc's integer type (int32 unless PETSc was built with 64-bit indices):
    no widening copies, and scipy keeps them as they are."""
    indptr, indices, data = A.getValuesCSR()
    n, m = A.getSize()
    if comm.size == 1:
        return sp.csr_matrix((data, indices, indptr), shape=(n, m))
    rows_all = gather_rows(comm, np.diff(indptr), root)
    cols = gather_rows(comm, indices, root)
    del indices
    vals = gather_rows(comm, data, root)
    del data
    if comm.rank != root:
        return None
    ptr = np.zeros(n + 1, dtype=np.int64 if len(cols) >= 2**31 else cols.dtype)
    np.cumsum(rows_all, out=ptr[1:])
    return sp.csr_matrix((vals, cols, ptr), shape=(n, m))


def row_range(n: int, size: int, rank: int) -> tuple[int, int]:
    """PETSc's default split of n rows over `size` ranks."""
    base, extra = divmod(n, size)
    start = rank * base + min(rank, extra)
    return start, start + base + (1 if rank < extra else 0)


def scatter_rows_csr(comm, A: sp.csr_matrix | None, n_rows: int, root: int = 0):
    """Send each rank its block of rows (PETSc's default split) of root's CSR matrix.
    Returns the local (indptr, indices, data) with global column indices."""
    ranges = [row_range(n_rows, comm.size, r) for r in range(comm.size)]
    r0, r1 = ranges[comm.rank]
    if comm.size == 1:
        return A.indptr.astype(np.int32), A.indices.astype(np.int32), A.data
    if comm.rank == root:
        nnz = [int(A.indptr[b] - A.indptr[a]) for a, b in ranges]
        offs = [int(A.indptr[a]) for a, _ in ranges]
        lens = np.diff(A.indptr).astype(np.int32)
    else:
        nnz = offs = lens = None
    counts = np.zeros(comm.size, dtype=np.int64)
    comm.Scatter(np.array(nnz, dtype=np.int64) if comm.rank == root else None, counts[:1], root=root)
    my_nnz = int(counts[0])
    row_counts = [b - a for a, b in ranges]
    row_displs = [a for a, _ in ranges]
    my_lens = np.empty(r1 - r0, dtype=np.int32)
    comm.Scatterv([lens, (row_counts, row_displs), MPI.INT32_T] if comm.rank == root else None, my_lens, root=root)
    indices = np.empty(my_nnz, dtype=np.int32)
    data = np.empty(my_nnz, dtype=np.float64)
    comm.Scatterv([A.indices.astype(np.int32), (nnz, offs), MPI.INT32_T] if comm.rank == root else None, indices, root=root)
    comm.Scatterv([A.data, (nnz, offs), MPI.DOUBLE] if comm.rank == root else None, data, root=root)
    indptr = np.concatenate([[0], np.cumsum(my_lens)]).astype(np.int32)
    return indptr, indices, data


def bcast_json(comm, obj, root: int = 0):
    """Broadcast a JSON-serialisable object as bytes."""
    raw = np.frombuffer(json.dumps(obj).encode(), dtype=np.uint8) if comm.rank == root else None
    n = np.array([len(raw) if comm.rank == root else 0], dtype=np.int64)
    comm.Bcast(n, root=root)
    buf = raw.copy() if comm.rank == root else np.empty(int(n[0]), dtype=np.uint8)
    comm.Bcast(buf, root=root)
    return json.loads(buf.tobytes().decode())


def share(comm, value, root: int = 0):
    """Root's JSON-serialisable value on every rank."""
    return bcast_json(comm, value, root) if comm.size > 1 else value


def on_root(comm, fn, root: int = 0):
    """Run `fn()` on root; an InputError there is raised on every rank (no rank is left waiting)."""
    error, result = None, None
    if comm.rank == root:
        try:
            result = fn()
        except InputError as e:
            error = [e.field, str(e.value) if not isinstance(e.value, (int, float, str)) else e.value, e.allowed]
        except Exception as e:  # noqa: BLE001 - report, then re-raise on root
            error = ["internal", type(e).__name__, str(e)]
            if comm.size == 1:
                raise
    if comm.size > 1:
        _idle_barrier(comm, root)
        error = bcast_json(comm, error, root)
    if error is not None:
        if error[0] == "internal":
            raise RuntimeError(f"rank {root} failed: {error[1]}: {error[2]}")
        raise InputError(*error)
    return result


class LeaveTogether:
    """The ranks of one command under mpirun end together, or the job ends.

    Made by every rank at the command's start (it duplicates `comm`: its reduction matches no
    collective operation of the command's). `leave(code)` waits, asleep, until every rank has
    called it and returns the largest of their exit codes, which every rank then exits with; a
    rank that ends with an error waits at most `wait_s` and then aborts the job with its code
    (MPI_Abort: mpirun ends every rank and exits with that code). An error raised on every rank
    (on_root's) thus ends the job as in one process, and one raised on a rank alone no longer
    leaves the others waiting for ever in a collective operation it skipped (MPI_Finalize, at
    the erring rank's exit, waits for them too)."""

    def __init__(self, comm, wait_s: float = 10.0):
        self.comm, self.wait_s = comm.Dup(), wait_s

    def leave(self, code: int, poll: float = 0.01) -> int:
        mine, codes = np.array([code], dtype=np.int32), np.zeros(1, dtype=np.int32)
        req, t0 = self.comm.Iallreduce(mine, codes, op=MPI.MAX), time.monotonic()
        while not req.Test():
            if code != 0 and time.monotonic() - t0 > self.wait_s:
                sys.stdout.flush()
                sys.stderr.flush()
                self.comm.Abort(code)
            time.sleep(poll)
        self.comm.Free()
        return int(codes[0])


def _idle_barrier(comm, root: int = 0, poll: float = 0.002):
    """A barrier the non-root ranks wait in asleep: MPI's blocking calls busy-poll a core, which
    the root's serial step (gmsh's threads) could use."""
    req = comm.Ibarrier()
    if comm.rank == root:
        req.Wait()
        return
    while not req.Test():
        time.sleep(poll)


def rows_for(comm, A, idx: np.ndarray, root: int = 0) -> np.ndarray:
    """Rows `idx` (this rank's, any order) of root's 2-D float array A, on every rank (buffers,
    no pickle): each rank sends its indices to root, root sends back the rows."""
    idx = np.ascontiguousarray(idx, dtype=np.int64)
    width = share(comm, int(A.shape[1]) if comm.rank == root else None, root)
    all_idx = gather_rows(comm, idx, root)
    counts = np.zeros(comm.size, dtype=np.int64)
    comm.Allgather(np.array([len(idx)], dtype=np.int64), counts)
    send = np.ascontiguousarray(A[all_idx], dtype=float) if comm.rank == root else None
    out = np.empty((len(idx), width))
    comm.Scatterv([send, (counts * width, np.concatenate([[0], np.cumsum(counts * width)[:-1]])), MPI.DOUBLE]
                  if comm.rank == root else None, out, root=root)
    return out
