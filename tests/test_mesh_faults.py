"""Meshing faults as one line (exit 2): OpenCASCADE exceptions on degenerate primitives, gmsh's
PLC errors, gmsh aborting the process, curved cells that stay inverted, and interface mesh
sizes beyond memory. The CLI cases follow test_bad_input.py (one stderr line naming field,
value and what is allowed; no output left)."""
import io
import json
import re
import sys
import time

import pytest

from conftest import PARTS, run_ffrf, scene_dict, solid_body
from test_bad_input import assert_bad_input, bar, user  # noqa: F401 - `user` is a fixture
from test_cad_parts import write_scene

from contracts.errors import InputError
from contracts.progress import Progress
from preprocess import mesh_process

CRANKSHAFT = str(PARTS / "Kurbelwelle.stp")


def test_degenerate_box(user):
    # 1e-12 m is below OpenCASCADE's tolerance: it throws while building the box
    p = user(scene_dict(bar(geometry={"box": [1.0, 1e-12, 0.02]})))
    assert_bad_input(p, user, "bodies.bar.geometry.box", "1e-12", ["OpenCASCADE", "allowed:"])


@pytest.mark.parametrize("geometry, size", [({"step": CRANKSHAFT, "unit": "um"}, 0.001),
                                            ({"step": CRANKSHAFT}, 0.05)], ids=["unit-um", "coarse"])
def test_segment_and_facet_intersect(user, geometry, size):
    # a mesh size far above the part's features (19 um of crankshaft at 1 mm, or the 19 mm part at
    # 50 mm): gmsh's surface triangles cross and its 3-D mesher stops with a PLC error
    p = user(scene_dict(bar(geometry=geometry, size=size)))
    assert_bad_input(p, user, "bodies.bar.mesh.size", f"= {size!r}", ["gmsh failed to mesh body bar", "PLC",
                                                                       "allowed: another mesh.size"])


def test_curved_cells_that_stay_inverted(user):
    # the crankshaft's P2 mesh at 2 mm folds some curved cells (det J < 0 at quadrature points)
    # that gmsh's high-order optimisation does not untangle (bench/RESULTS.md)
    p = user(scene_dict(bar(geometry={"step": CRANKSHAFT}, size=0.002, order=2)))
    assert_bad_input(p, user, "bodies.bar.mesh.size", "= 0.002", ["inverted", "mesh.order = 1", "mesh.algorithm"])
    assert int(re.search(r"(\d+) curved \(P2\) tetrahedra stay inverted", p.stderr).group(1)) >= 1


def test_straight_cells_at_that_size_are_accepted_with_a_sliver_warning(tmp_path):
    # the way out the message offers: P1 cells are affine, never folded by curving. The same mesh
    # has slivers (radius ratio < 0.01): the warning, printed in the meshing process, reaches the
    # user even with --quiet, and stdout stays the JSON summary
    scene = write_scene(tmp_path / "s.toml", solid_body("crank", geometry={"step": CRANKSHAFT}, size=0.002, order=1))
    p = run_ffrf("preprocess", scene, "--body", "crank", "-o", tmp_path / "c.fe.h5", "--json", "--quiet", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    assert s["quality"]["min"] < 0.01
    lines = p.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("ffrf: warning: body crank:") and "quality below" in lines[0], p.stderr
    # chords of curved faces: an O(h^2) volume error, ~2 % at 2 mm on 5 mm radii
    assert s["volume"] == pytest.approx(s["cad_volume"], rel=0.05)


@pytest.mark.parametrize("select", [{"within": 0.01}, {"plane": {"point": [0.5, 0, 0], "normal": [1.0, 0, 0]}}],
                         ids=["ball", "plane"])
def test_interface_mesh_size_beyond_memory(user, select):
    # 1e-7 m near an end of the 1 m bar: ~1e16 tetrahedra in the ball (~1e13 in the slab); gmsh
    # would mesh for minutes and abort. Refused by the estimate in about the time of a start-up.
    itf = {"A": {"center": [0.5, 0.0, 0.0], "select": select, "mesh_size": 1e-7}}
    t0 = time.monotonic()
    p = user(scene_dict(bar(interfaces=itf)))
    assert time.monotonic() - t0 < 30
    assert_bad_input(p, user, "bodies.bar.interfaces.A.mesh_size", "= 1e-07", ["available", "allowed: mesh_size >="])
    smallest = float(re.search(r"mesh_size >= ([0-9.eE+-]+)", p.stderr).group(1))
    assert 1e-7 < smallest < 0.02                       # between the asked and the global size


# --- the child process ------------------------------------------------------------------------------

def test_child_abort_is_one_input_error(tmp_path):
    # a child that prints progress and then aborts as gmsh does (SIGABRT): the progress arrives,
    # the abort becomes the mesh size's error naming the body and the signal
    script = "import os, sys; os.write(int(sys.argv[-1]), b'ffrf: meshing bar ...\\n'); os.abort()"
    stream = io.StringIO()
    body = bar(size=0.05) | {"mesh": {"size": 0.05, "order": 2, "algorithm": "auto"}}
    with pytest.raises(InputError) as e:
        mesh_process.mesh_in_child(body, tmp_path, "bodies.bar", Progress(stream=stream), tmp_path,
                                   command=lambda fd: [sys.executable, "-c", script, str(fd)])
    assert e.value.field == "bodies.bar.mesh.size" and e.value.value == 0.05
    assert "SIGABRT" in e.value.allowed and "body bar" in e.value.allowed and "\n" not in str(e.value)
    assert stream.getvalue() == "ffrf: meshing bar ...\n"


def test_child_defect_is_no_input_error(tmp_path):
    # a child that fails without a result (a bug, not bad input) is an internal error with its last line
    body = bar(size=0.05) | {"mesh": {"size": 0.05, "order": 2, "algorithm": "auto"}}
    with pytest.raises(RuntimeError, match="ZeroDivisionError"):
        mesh_process.mesh_in_child(body, tmp_path, "bodies.bar", Progress(enabled=False), tmp_path,
                                   command=lambda fd: [sys.executable, "-c", "1 / 0"])


def test_one_child_meshes_one_body_after_another(tmp_path):
    # the process's meshing child serves the meshes after its first (no start-up of its own), gives
    # the mesh a child of its own gives, and one that ended since is replaced, not blamed on gmsh
    import os
    import signal

    body = bar(size=0.05) | {"mesh": {"size": 0.05, "order": 1, "algorithm": "auto"}}
    folders = [tmp_path / name for name in "abcd"]
    for folder in folders:
        folder.mkdir()

    def mesh(folder, **kw):
        return mesh_process.mesh_in_child(body, tmp_path, "bodies.bar", Progress(enabled=False), folder, **kw)
    mesh(folders[0])
    pid = mesh_process._shared["worker"].proc.pid
    mesh(folders[1])
    assert mesh_process._shared["worker"].proc.pid == pid
    mesh(folders[2], command=mesh_process.worker_command)
    assert mesh_process._shared["worker"].proc.pid == pid
    meshes = [(f / "mesh.msh").read_bytes() for f in folders[:3]]
    assert meshes[0] == meshes[1] == meshes[2]
    os.kill(pid, signal.SIGKILL)
    mesh_process._shared["worker"].proc.wait()
    mesh(folders[3])
    assert mesh_process._shared["worker"].proc.pid != pid and (folders[3] / "mesh.msh").read_bytes() == meshes[0]


def test_meshing_fault_under_mpirun(tmp_path):
    # gmsh runs on rank 0 (in its child process); the other rank learns of the error and the
    # line is printed once
    scene = write_scene(tmp_path / "s.toml", solid_body("bar", geometry={"box": [1.0, 1e-12, 0.02]}, size=0.05))
    p = run_ffrf("preprocess", scene, "--body", "bar", "-o", tmp_path / "b.fe.h5", "--quiet", cwd=tmp_path, mpi=2)
    assert p.returncode == 2, p.stderr
    errors = [ln for ln in p.stderr.splitlines() if ln.startswith("ffrf: error:")]
    assert len(errors) == 1 and "bodies.bar.geometry.box" in errors[0] and "OpenCASCADE" in errors[0], p.stderr
