"""MPI helpers: gather distributed rows to rank 0 (buffer-based, no pickling), and run a
serial step on rank 0 while the other ranks learn whether it failed."""
from __future__ import annotations

import json

import numpy as np
import scipy.sparse as sp

from ffrf.errors import InputError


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
    """A distributed PETSc AIJ matrix as one scipy CSR matrix on `root` (global numbering)."""
    indptr, indices, data = A.getValuesCSR()
    rows = np.diff(indptr).astype(np.int64)
    rows_all = gather_rows(comm, rows, root)
    cols = gather_rows(comm, indices.astype(np.int64), root)
    vals = gather_rows(comm, data, root)
    if comm.rank != root:
        return None
    n, m = A.getSize()
    return sp.csr_matrix((vals, cols, np.concatenate([[0], np.cumsum(rows_all)])), shape=(n, m))


def bcast_json(comm, obj, root: int = 0):
    """Broadcast a JSON-serialisable object as bytes."""
    raw = np.frombuffer(json.dumps(obj).encode(), dtype=np.uint8) if comm.rank == root else None
    n = np.array([len(raw) if comm.rank == root else 0], dtype=np.int64)
    comm.Bcast(n, root=root)
    buf = raw.copy() if comm.rank == root else np.empty(int(n[0]), dtype=np.uint8)
    comm.Bcast(buf, root=root)
    return json.loads(buf.tobytes().decode())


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
    error = bcast_json(comm, error, root) if comm.size > 1 else error
    if error is not None:
        if error[0] == "internal":
            raise RuntimeError(f"rank {root} failed: {error[1]}: {error[2]}")
        raise InputError(*error)
    return result
