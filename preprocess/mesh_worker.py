"""The gmsh side of preprocessing, run as a child process (`python -m preprocess.mesh_worker
PROGRESS_FD`, started by mesh_process.py and kept for the meshes after): geometry, memory check,
meshing, curved-cell check, quality. gmsh can abort the process (a C++ assertion, SIGABRT); here
that ends only this child.

Each line on stdin is the path of a REQUEST, a JSON file: {"body", "base_dir", "where",
"progress": {enabled, warnings, context}, "msh", "result", "log"}. The mesh goes to "msh" (gmsh
binary .msh 4.1: exact doubles, physical groups); "result" (JSON) gets {"geometry", "quality",
"times"} or {"error": [field, value, allowed]} for bad input. Progress lines go to PROGRESS_FD,
then the line DONE; gmsh's and OpenCASCADE's own prints (stdout, stderr) go to "log": they are
not ffrf's output and the parent shows them only for a defect.

The child ends itself when its stdin reaches end of file: the parent is gone (Ctrl-C or a
failure there, or its exit), and a mesh in hand is nobody's.
"""
from __future__ import annotations

import dataclasses
import json
import os
import queue
import shutil
import sys
import threading
from pathlib import Path

import numpy as np

from contracts.errors import InputError
from contracts.process import release_free_heap
from contracts.progress import Progress
from contracts.scene import Scene

from . import curved_cells, geometry, meshing
from .mesh_process import DONE
from .gmsh_api import gmsh


def gmsh_failure(where: str, body: dict, error: Exception, box: np.ndarray) -> InputError:
    """gmsh's exception (its last error, sometimes several lines) as the one-line input error
    of the mesh size it failed at, with the part's extent (a wrong unit shows there)."""
    detail = (str(error).strip().splitlines() or ["no message"])[0].strip()
    extent = " x ".join(f"{d:.3g}" for d in box[1] - box[0])
    return InputError(f"{where}.mesh.size", body["mesh"]["size"],
                      f"gmsh failed to mesh body {body['name']}, {extent} m ({detail}); allowed: another mesh.size "
                      f"(finer resolves thin features and close faces), mesh.algorithm (now "
                      f"'{body['mesh']['algorithm']}') or a repaired geometry")


def check_curved(x: np.ndarray, body: dict, where: str, progress: Progress) -> np.ndarray:
    """Nodes of the cells with det J > 0 at every quadrature point, after gmsh's high-order
    optimisation if some were inverted; refuse what stays inverted."""
    bad = int(curved_cells.inverted(x).sum())
    if not bad:
        return x
    progress.say(f"{bad} curved tetrahedra inverted (det J <= 0); optimising the high-order mesh")
    meshing.optimise_high_order()
    x = meshing.tetra_nodes()
    bad = int(curved_cells.inverted(x).sum())
    if bad:
        size, algorithm = body["mesh"]["size"], body["mesh"]["algorithm"]
        raise InputError(f"{where}.mesh.size", size,
                         f"body {body['name']}: {bad} curved (P2) tetrahedra stay inverted (det J <= 0 inside) "
                         f"after gmsh's high-order optimisation, so their mass and stiffness would be wrong; "
                         f"allowed: a smaller mesh.size, mesh.order = 1 or another mesh.algorithm (now "
                         f"'{algorithm}')")
    return x


def mesh_body(body: dict, resolve, where: str, progress: Progress) -> dict:
    """Fill the current gmsh model with the body's checked mesh; the result's JSON part."""
    mesh_opts = body["mesh"]
    with progress.stage("geometry", f"geometry of {body['name']}") as info:
        try:
            info_geo = geometry.build_geometry(body["geometry"], resolve, where)
        except InputError:
            raise
        except Exception as e:  # noqa: BLE001 - OpenCASCADE's exceptions reach Python as bare Exceptions
            kind = geometry.geometry_kind(body["geometry"])
            raise InputError(f"{where}.geometry.{kind}", body["geometry"][kind],
                             f"OpenCASCADE cannot build this solid ({str(e).strip() or 'no message'}); allowed: "
                             f"a closed solid whose dimensions are well above OpenCASCADE's tolerance "
                             f"(Precision::Confusion, 1e-7 m)") from None
        info["done"] = info_geo.source
    with progress.stage("meshing", f"meshing {body['name']}") as info:
        try:
            if info_geo.premeshed:
                meshing.set_order(mesh_opts["order"])
            else:
                meshing.check_memory(info_geo.cad_volume, mesh_opts["size"], mesh_opts["order"], where,
                                     body.get("interfaces", {}), meshing.bounding_box())
                meshing.add_refinement(body.get("interfaces", {}), mesh_opts["size"])
                algorithm = meshing.choose_algorithm(mesh_opts["algorithm"], info_geo.cad_volume, mesh_opts["size"])
                meshing.generate(mesh_opts["size"], mesh_opts["order"], algorithm)
            x = meshing.tetra_nodes()
        except InputError:
            raise
        except Exception as e:  # noqa: BLE001 - gmsh raises a bare Exception with its last error
            raise gmsh_failure(where, body, e, meshing.bounding_box()) from None
        if len(x) == 0:
            raise InputError(f"{where}.mesh.size", mesh_opts["size"], "produced no tetrahedra")
        if x.shape[1] == 10:
            x = check_curved(x, body, where, progress)
        q = meshing.tet_quality(x[:, :4])
        quality = {"min": float(q.min()), "mean": float(q.mean())}
        meshing.warn_quality(q, body["name"], mesh_opts, progress)
        info["done"] = f"{len(q)} tetrahedra of order {mesh_opts['order']}, quality min {quality['min']:.3f} " \
                       f"mean {quality['mean']:.3f}"
    return {"geometry": dataclasses.asdict(info_geo), "quality": quality}


def _requests(current: dict) -> queue.Queue:
    """Request paths as they arrive on stdin, one per line. At stdin's end of file (the parent has
    exited) the process ends at once, the half-written mesh of the request in hand removed first."""
    paths: queue.Queue = queue.Queue()

    def watch():                        # the raw fd: a buffered read would hold sys.stdin's lock at exit
        pending = b""
        while chunk := os.read(0, 4096):
            pending += chunk
            *lines, pending = pending.split(b"\n")
            for line in lines:
                paths.put(line.decode())
        if current.get("workdir") is not None:
            shutil.rmtree(current["workdir"], ignore_errors=True)
        os._exit(1)
    threading.Thread(target=watch, name="ffrf-parent-watch", daemon=True).start()
    return paths


def mesh_request(request_path: str, stream) -> None:
    """One request: the mesh and the result files it names, gmsh's and OpenCASCADE's prints to
    its log."""
    request = json.loads(Path(request_path).read_text())
    log = os.open(request["log"], os.O_WRONLY | os.O_CREAT | os.O_APPEND)
    for fd in (1, 2):
        os.dup2(log, fd)
    os.close(log)
    progress = Progress(stream=stream, **request["progress"])
    body, where = request["body"], request["where"]
    resolve = Scene({"bodies": []}, Path(request["base_dir"])).resolve
    gmsh.initialize(readConfigFiles=False)          # each mesh from gmsh's defaults
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.model.add(body["name"])
    try:
        result = mesh_body(body, resolve, where, progress)
        gmsh.option.setNumber("Mesh.Binary", 1)
        gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
        gmsh.write(request["msh"])
        result["times"] = progress.times
    except InputError as e:
        value = e.value if isinstance(e.value, (int, float, str, list)) else str(e.value)
        result = {"error": [e.field, value, e.allowed]}
    finally:
        gmsh.finalize()
    Path(request["result"]).write_text(json.dumps(result))


def main(progress_fd: int) -> int:
    """Serve requests until the parent goes: each one's progress lines, then DONE."""
    stream = os.fdopen(progress_fd, "w", buffering=1)
    current: dict = {}
    paths = _requests(current)
    while True:
        path = paths.get()
        current["workdir"] = Path(path).parent
        mesh_request(path, stream)
        release_free_heap()                         # kept between meshes: not at a large mesh's size
        current["workdir"] = None
        stream.write(DONE + "\n")


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1])))
