"""The preprocess job: build one body's FE model and write its files (rank 0)."""
from __future__ import annotations

import time
from pathlib import Path

from mpi4py import MPI

from contracts.cache import BUILD_DIR, cache_path, mesh_vtu_beside
from contracts.progress import Progress
from contracts.scene import Scene

from .body_model import build_body_model
from .fe_file import write_fe_body, write_mesh_vtu
from contracts.parallel import bcast_json, on_root


def preprocess_body(scene: Scene, name: str, out=None, comm=MPI.COMM_WORLD, progress: Progress | None = None,
                    build_dir=BUILD_DIR) -> dict:
    """Build body `name`, write `out` (default: its place in the build cache,
    <build_dir>/<name>-<hash>.fe.h5) and its ParaView mesh (<out stem>.mesh.vtu); return the summary
    of docs/design.md section 3 on every rank."""
    t0 = time.perf_counter()
    if progress is None or comm.rank != 0:
        progress = Progress(enabled=False)
    if "fe_model" in scene.body(name):                              # an export of another FE code
        from .fe_import import import_body_model
        body = on_root(comm, lambda: import_body_model(scene, name, progress))
    else:
        body = build_body_model(scene, name, comm, progress)        # None on ranks other than 0
    summary = None
    if comm.rank == 0:
        out = Path(out) if out else cache_path(build_dir, name, body.input_hash, "fe")
        with progress.stage("output", f"writing {out}"):
            write_fe_body(out, body)
            vtu = write_mesh_vtu(mesh_vtu_beside(out), body)
        summary = body.summary()
        summary["stage_s"]["output"] = round(progress.times.get("output", 0.0), 3)
        summary["outputs"] = {"fe_model": str(out), "mesh_vtu": str(vtu)}
        summary["mpi_ranks"] = comm.size
        summary["wall_s"] = time.perf_counter() - t0
    return bcast_json(comm, summary) if comm.size > 1 else summary
