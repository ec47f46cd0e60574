"""The results folder of `ffrf simulate` from a synthetic History: a tiny P1/P2 tetra mesh ROM
with two modes moving on a helix with a rotating frame and oscillating modal coordinates,
plus a rigid body without nodes and one without a ROM. Checks exact CSV and HDF5 round trips,
VTU node positions x = R + A (X + Φ q) and von Mises against an independent formula, the PVD
times, subsampling, valid PNGs and all-or-nothing writing."""
import subprocess
import sys
import xml.etree.ElementTree as ET

import h5py
import meshio
import numpy as np
import pytest

import multibody.results as results
from contracts.errors import InputError
from contracts.p2_tetrahedron import DOLFINX_TO_VTK_TET10, EDGES as TET10_EDGES_DOLFINX
from contracts.rom import ROM, check_rom, rigid_rom
from multibody.history import BodyTrack, History, check_history
from multibody.results import frame_indices, write_results

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
OUTPUTS = ("sensors.csv", "results.h5", "sensors.png", "energy.png", "constraints.png", "animation.pvd",
           "manifest.json")
TET10_EDGES_VTK = ((0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3))


# ---------------------------------------------------------------- the synthetic run

def tet_mesh(order: int):
    """Two tetrahedra sharing the face (1, 2, 3); P2 adds shared edge midpoints in dolfinx order."""
    X = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0, 0.0, 0.1], [0.25, 0.2, 0.1]])
    cells = np.array([[0, 1, 2, 3], [4, 1, 2, 3]])
    if order == 1:
        return X, cells
    nodes, index, out = list(X), {}, []
    for c in cells:
        row = list(c)
        for a, b in TET10_EDGES_DOLFINX:
            key = tuple(sorted((c[a], c[b])))
            if key not in index:
                index[key] = len(nodes)
                nodes.append(0.5 * (X[c[a]] + X[c[b]]))
            row.append(index[key])
        out.append(row)
    return np.array(nodes), np.array(out)


def mesh_rom(order=2, m=2, seed=1) -> ROM:
    rng = np.random.default_rng(seed)
    X, cells = tet_mesh(order)
    n = len(X)
    z = np.zeros
    rom = ROM(name="rod", input_hash="cd" * 32, method="free-free",
              frame={"origin_in_geometry": z(3), "axes": "geometry", "description": "synthetic",
                     "reference_conditions": {}},
              order=order, nodes=X, cells=cells, modes=rng.standard_normal((3 * n, m)) / 7.0,
              frequencies_hz=np.arange(1.0, m + 1), K=np.eye(m), M=np.eye(m), D=z((m, m)),
              invariants={"mass": 1.0, "s0": z(3), "I3": z((3, m)), "P0": z((3, 3)), "P1": z((3, 3, m)),
                          "P2": z((3, 3, m, m))},
              interfaces={}, stress_modes=rng.standard_normal((m, n, 6)) * 1e8,
              mass_properties={"mass": 1.0, "center_of_mass": z(3), "inertia": np.eye(3)})
    return check_rom(rom)


def rotation(axis, angle):
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def synthetic_history(N=37, order=2, m=2, stress=True, seed=0) -> History:
    rng = np.random.default_rng(seed)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 1.5, N - 1) / 97.0)])   # irregular steps
    w = 2 * np.pi / 0.37
    R = np.column_stack([0.5 * np.cos(w * t), 0.5 * np.sin(w * t), 0.1 * t])
    A = np.array([rotation([1.0, 2.0, 3.0], w * tk) for tk in t])
    q = np.column_stack([0.01 * np.sin(2 * np.pi * (j + 1) * 3.1 * t + j) for j in range(m)])
    rom = mesh_rom(order, m)
    if not stress:
        rom.stress_modes = None
    crank = rigid_rom("crank", 0.36, [0.075, 0, 0], np.diag([1e-5, 1e-5, 2.7e-3]))
    bodies = [BodyTrack("rod", rom, R, A, q),
              BodyTrack("crank", crank, rng.standard_normal((N, 3)), A[::-1].copy(), np.zeros((N, 0))),
              BodyTrack("slider", None, rng.standard_normal((N, 3)), A.copy(), np.zeros((N, 0)))]
    n = 3 + 4 + m + 3 + 4 + 3 + 4
    names = [f"{b}.{k}" for b, k in [("rod", "R.x"), ("rod", "R.y"), ("rod", "R.z")]] + \
        [f"rod.p.{i}" for i in range(4)] + [f"rod.q.{i}" for i in range(m)] + \
        [f"c{i}" for i in range(n - 7 - m)]
    kin, pot, ela = rng.random(N) / 3, rng.standard_normal(N) / 7, rng.random(N) / 11
    residual = np.abs(rng.standard_normal(N)) * 1e-9
    residual[[0, N // 2, N - 1]] = 0.0                                         # exact zeros on a log axis
    return History(t=t, coordinates=rng.standard_normal((N, n)) / 3, velocities=rng.standard_normal((N, n)) / 3,
                   multipliers=rng.standard_normal((N, 5)) / 3, coordinate_names=names,
                   energy={"kinetic": kin, "potential": pot, "elastic": ela, "total": kin + pot + ela},
                   constraint_residual=residual,
                   sensors={"tip": rng.standard_normal((N, 3)) / 3, "mid point": rng.standard_normal((N, 3)) / 3},
                   bodies=bodies)


def von_mises_reference(voigt):
    """sqrt(3/2 s:s) with s the deviator of the full stress tensor (independent of the Voigt formula)."""
    xx, yy, zz, yz, xz, xy = np.moveaxis(voigt, -1, 0)
    S = np.stack([np.stack([xx, xy, xz], -1), np.stack([xy, yy, yz], -1), np.stack([xz, yz, zz], -1)], -2)
    dev = S - np.trace(S, axis1=-2, axis2=-1)[..., None, None] / 3 * np.eye(3)
    return np.sqrt(1.5 * np.sum(dev ** 2, axis=(-2, -1)))


def read_pvd(path):
    root = ET.parse(path).getroot()
    assert root.get("type") == "Collection"
    return [(float(d.get("timestep")), int(d.get("part")), d.get("file")) for d in root.iter("DataSet")]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("res") / "out"
    h = synthetic_history()
    return out, h, write_results(out, h, max_frames=200)


# ---------------------------------------------------------------- the outputs

def test_outputs_listed_and_present(run):
    out, h, files = run
    assert set(files) == set(OUTPUTS) | {"animation", "deflection.png"}    # a body with modes: how it flexes
    for name in OUTPUTS:
        assert files[name] == out / name and files[name].is_file(), name
    assert sorted(p.name for p in (out / "animation").iterdir()) == \
        sorted(f"{b}_{k:04d}.vtu" for b in ("rod", "crank") for k in range(len(h.t)))   # no ROM, no shape
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".")]          # no temp folder left


def test_csv_header_and_full_precision(run):
    out, h, _ = run
    text = (out / "sensors.csv").read_text()
    assert text.splitlines()[0] == "t,tip.x,tip.y,tip.z,mid point.x,mid point.y,mid point.z"
    data = np.loadtxt(out / "sensors.csv", delimiter=",", skiprows=1)
    expect = np.column_stack([h.t, h.sensors["tip"], h.sensors["mid point"]])
    assert data.shape == (len(h.t), 7) and np.array_equal(data, expect)            # bit-exact


def test_h5_holds_every_array(run):
    out, h, _ = run
    with h5py.File(out / "results.h5", "r") as f:
        assert f.attrs["format"] == "ffrf-results" and f.attrs["version"] == 3
        for key in ("t", "coordinates", "velocities", "multipliers", "constraint_residual"):
            assert np.array_equal(f[key][()], getattr(h, key)), key
        assert [s.decode() for s in f["coordinate_names"][()]] == h.coordinate_names
        assert list(f["energy"]) == ["kinetic", "potential", "elastic", "total"]
        for k, v in h.energy.items():
            assert np.array_equal(f["energy"][k][()], v)
        assert list(f["sensors"]) == ["tip", "mid point"]
        for k, v in h.sensors.items():
            assert np.array_equal(f["sensors"][k][()], v)
        assert list(f["bodies"]) == ["rod", "crank", "slider"]
        for b in h.bodies:
            g = f["bodies"][b.name]
            for key in ("R", "A", "q"):
                assert np.array_equal(g[key][()], getattr(b, key)), (b.name, key)
            assert g.attrs["animated"] == (b.rom is not None)
        assert g.attrs["rom"] == "" and f["bodies/rod"].attrs["rom"] == "rod"
        assert np.array_equal(f["animation_frames"][()], np.arange(len(h.t)))


@pytest.mark.parametrize("order", [1, 2])
def test_vtu_nodes_displacement_von_mises(tmp_path, order):
    h = synthetic_history(N=9, order=order)
    write_results(tmp_path / "out", h)
    rod = h.bodies[0]
    X, Phi, S = rod.rom.nodes, rod.rom.modes, rod.rom.stress_modes
    entries = [e for e in read_pvd(tmp_path / "out" / "animation.pvd") if e[1] == 0]
    assert [e[0] for e in entries] == h.t.tolist()                                 # exact times
    for k, (time, part, rel) in enumerate(entries):
        assert rel == f"animation/rod_{k:04d}.vtu"
        mesh = meshio.read(tmp_path / "out" / rel)
        u = (Phi @ rod.q[k]).reshape(-1, 3)
        x, d = rod.R[k] + (X + u) @ rod.A[k].T, u @ rod.A[k].T                     # frames are float32
        assert np.abs(mesh.points - x).max() < 1e-6 * np.abs(x).max()
        assert np.abs(mesh.point_data["displacement"] - d).max() < 1e-6 * np.abs(d).max()
        sigma = np.einsum("j,jnc->nc", rod.q[k], S)
        vm = von_mises_reference(sigma)
        assert np.allclose(mesh.point_data["von_mises"], vm, rtol=1e-6, atol=1e-6 * vm.max())
        kind = "tetra10" if order == 2 else "tetra"
        assert [c.type for c in mesh.cells] == [kind]
        if order == 2:
            vtk = mesh.cells[0].data
            assert np.array_equal(vtk, rod.rom.cells[:, DOLFINX_TO_VTK_TET10])
            for e, (a, b) in enumerate(TET10_EDGES_VTK):                           # VTK edge-node meaning
                assert np.allclose(X[vtk[:, 4 + e]], 0.5 * (X[vtk[:, a]] + X[vtk[:, b]]), atol=1e-15)
        else:
            assert np.array_equal(mesh.cells[0].data, rod.rom.cells)


def test_without_stress_modes_no_von_mises(tmp_path):
    write_results(tmp_path / "out", synthetic_history(N=3, stress=False))
    mesh = meshio.read(tmp_path / "out" / "animation" / "rod_0002.vtu")
    assert set(mesh.point_data) == {"displacement"}


def test_builtin_vtu_writer_when_meshio_is_missing(tmp_path, monkeypatch):
    monkeypatch.setattr(results, "_import_meshio", lambda: None)
    h = synthetic_history(N=4, order=2)
    write_results(tmp_path / "out", h)
    rod = h.bodies[0]
    for k in range(4):
        mesh = meshio.read(tmp_path / "out" / "animation" / f"rod_{k:04d}.vtu")
        u = (rod.rom.modes @ rod.q[k]).reshape(-1, 3)
        assert np.abs(mesh.points - (rod.R[k] + (rod.rom.nodes + u) @ rod.A[k].T)).max() < 1e-12
        assert np.array_equal(mesh.cells[0].data, rod.rom.cells[:, DOLFINX_TO_VTK_TET10])
        assert mesh.cells[0].type == "tetra10"
        vm = von_mises_reference(np.einsum("j,jnc->nc", rod.q[k], rod.rom.stress_modes))
        assert np.allclose(mesh.point_data["von_mises"], vm, rtol=1e-12)


def test_pngs_are_valid(run):
    out, _, _ = run
    import matplotlib.image
    for name in ("sensors.png", "energy.png", "constraints.png"):
        data = (out / name).read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 10_000, name
        img = matplotlib.image.imread(out / name)
        assert img.ndim == 3 and min(img.shape[:2]) > 300 and img.std() > 0.01, name  # not blank


def test_energy_drift_and_scale():
    energy = {"kinetic": np.array([0.0, 2.0, 1.0]), "potential": np.array([0.0, -2.0, -1.5]),
              "elastic": np.array([0.0, 0.0, 0.25])}
    scale = results.energy_scale(energy)
    assert scale == 2.0
    assert np.array_equal(results.relative_drift([0.0, 0.0, -0.25], scale), [0.0, 0.0, -0.125])
    assert np.array_equal(results.relative_drift([4.0, 5.0, 2.0], scale), [0.0, 0.25, -0.5])
    assert np.array_equal(results.relative_drift([0.0, 0.0], 0.0), [0.0, 0.0])       # no 0/0


# ---------------------------------------------------------------- frames

@pytest.mark.parametrize("n_steps, max_frames", [(1, 2), (2, 2), (5, 200), (37, 5), (1000, 200), (201, 200),
                                                 (10001, 3), (400, 399)])
def test_frame_indices(n_steps, max_frames):
    f = frame_indices(n_steps, max_frames)
    assert len(f) == min(n_steps, max_frames)
    assert f[0] == 0 and f[-1] == n_steps - 1 and (np.diff(f) > 0).all()
    if n_steps > max_frames:
        gaps = np.diff(f)
        assert gaps.max() - gaps.min() <= 1                                         # evenly spread


def test_max_frames_keeps_first_and_last(tmp_path):
    h = synthetic_history(N=37)
    write_results(tmp_path / "out", h, max_frames=5)
    entries = [e for e in read_pvd(tmp_path / "out" / "animation.pvd") if e[1] == 0]
    steps = [0, 9, 18, 27, 36]
    assert [e[0] for e in entries] == h.t[steps].tolist()
    assert sorted(p.name for p in (tmp_path / "out" / "animation").glob("rod_*")) == \
        [f"rod_{k:04d}.vtu" for k in range(5)]
    rod = h.bodies[0]
    mesh = meshio.read(tmp_path / "out" / "animation" / "rod_0004.vtu")             # the last step
    u = (rod.rom.modes @ rod.q[36]).reshape(-1, 3)
    x = rod.R[36] + (rod.rom.nodes + u) @ rod.A[36].T
    assert np.abs(mesh.points - x).max() < 1e-6 * np.abs(x).max()
    with h5py.File(tmp_path / "out" / "results.h5", "r") as f:
        assert f["animation_frames"][()].tolist() == steps
        assert len(f["t"]) == 37                                                   # tables keep every step


def test_rerun_removes_stale_frames(tmp_path):
    write_results(tmp_path / "out", synthetic_history(N=37), max_frames=10)
    write_results(tmp_path / "out", synthetic_history(N=37), max_frames=3)
    assert sorted(p.name for p in (tmp_path / "out" / "animation").glob("rod_*")) == \
        ["rod_0000.vtu", "rod_0001.vtu", "rod_0002.vtu"]
    h = synthetic_history(N=5)
    h.bodies = h.bodies[2:]                                                        # no body with a ROM now
    files = write_results(tmp_path / "out", h)
    assert "animation.pvd" not in files
    assert not (tmp_path / "out" / "animation.pvd").exists() and not (tmp_path / "out" / "animation").exists()


def test_no_sensors_no_multipliers(tmp_path):
    h = synthetic_history(N=6)
    h.sensors, h.multipliers = {}, np.zeros((6, 0))
    h.constraint_residual = np.zeros(6)
    write_results(tmp_path / "out", h)
    assert (tmp_path / "out" / "sensors.csv").read_text().splitlines()[0] == "t"
    assert np.array_equal(np.loadtxt(tmp_path / "out" / "sensors.csv", delimiter=",", skiprows=1), h.t)
    assert (tmp_path / "out" / "constraints.png").read_bytes()[:8] == PNG_MAGIC


# ---------------------------------------------------------------- all or nothing

def failing_second_plot(monkeypatch):
    calls = []
    real = results._save_figure

    def save(fig, path):
        calls.append(path)
        if len(calls) == 2:
            raise RuntimeError("disk full (simulated)")
        real(fig, path)
    monkeypatch.setattr(results, "_save_figure", save)
    return calls


def test_failure_leaves_nothing(tmp_path, monkeypatch):
    calls = failing_second_plot(monkeypatch)
    with pytest.raises(RuntimeError, match="simulated"):
        write_results(tmp_path / "out", synthetic_history(N=7))
    assert len(calls) == 2                                         # CSV, HDF5, frames and a PNG were written
    assert list(tmp_path.iterdir()) == []                          # no out_dir, no temp folder


def test_failure_keeps_the_previous_results(tmp_path, monkeypatch):
    write_results(tmp_path / "out", synthetic_history(N=7, seed=3), max_frames=4)
    before = {p.relative_to(tmp_path): p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    failing_second_plot(monkeypatch)
    with pytest.raises(RuntimeError):
        write_results(tmp_path / "out", synthetic_history(N=11, seed=4), max_frames=10)
    after = {p.relative_to(tmp_path): p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    assert after == before
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_manifest_names_the_run_and_every_file(tmp_path):
    write_results(tmp_path / "out", synthetic_history(N=9), max_frames=4, run_info={"scene": "s.toml"})
    m = results.check_manifest(tmp_path / "out")
    assert m["scene"] == "s.toml" and len(m["run"]) == 32
    assert {f"animation/rod_{k:04d}.vtu" for k in range(4)} < set(m["files"])
    (tmp_path / "out" / "sensors.csv").write_text("t\n0\n")                        # edited afterwards
    with pytest.raises(InputError, match="sensors.csv SHA-256"):
        results.check_manifest(tmp_path / "out")


def test_a_folder_holding_other_files_is_not_replaced(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="'notes.txt'.*not ffrf's output of a run"):
        write_results(out, synthetic_history(N=5))
    assert [p.name for p in tmp_path.iterdir()] == ["out"] and (out / "notes.txt").read_text() == "mine"


# ---------------------------------------------------------------- bad input

@pytest.mark.parametrize("change, match", [
    (lambda h: setattr(h, "t", h.t[::-1].copy()), "history.t"),
    (lambda h: setattr(h, "velocities", h.velocities[:-1]), "history.velocities shape"),
    (lambda h: setattr(h, "coordinate_names", h.coordinate_names[:-1]), "history.coordinate_names"),
    (lambda h: h.energy.pop("elastic"), "history.energy"),
    (lambda h: h.sensors.update({"a,b": h.sensors["tip"]}), "history.sensors name"),
    (lambda h: setattr(h.bodies[0], "q", h.bodies[0].q[:, :1]), "history.bodies.rod.q shape"),
    (lambda h: setattr(h.bodies[1], "name", "rod"), "history.bodies name"),
    (lambda h: setattr(h.bodies[2], "A", h.bodies[2].A[:, :2]), "history.bodies.slider.A shape"),
])
def test_bad_history_is_one_line_input_error(tmp_path, change, match):
    h = synthetic_history(N=5)
    change(h)
    with pytest.raises(InputError, match=match) as e:
        write_results(tmp_path / "out", h)
    assert "\n" not in str(e.value)
    assert list(tmp_path.iterdir()) == []


def test_bad_max_frames_and_out_dir(tmp_path):
    h = synthetic_history(N=5)
    for bad in (1, 0, 2.5, True):
        with pytest.raises(InputError, match="max_frames"):
            write_results(tmp_path / "out", h, max_frames=bad)
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="is an existing file"):
        write_results(tmp_path / "file", h)


def test_check_history_coerces_lists():
    h = synthetic_history(N=3)
    h.t = h.t.tolist()
    assert check_history(h).t.dtype == float


def test_multibody_imports_no_fe_stack():
    code = ("import sys, multibody.results, multibody.history, multibody.stress\n"
            "bad = [m for m in ('dolfinx', 'petsc4py', 'slepc4py', 'gmsh', 'mpi4py', 'preprocess', 'reduce')"
            " if m in sys.modules]\nprint(bad)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "[]"


def test_largest_deflections_of_a_large_body_in_blocks_of_steps():
    """The largest nodal deflection max_n |(Φ q_k)_n| per sampled step, equal to it formed one
    step at a time, without forming Φ q for all 2000 steps at once (60k DOFs x 2000 steps would
    be 0.96 GB; a 1e6-DOF body's 16 GB ended a run in the out-of-memory killer)."""
    import tracemalloc
    rng = np.random.default_rng(3)
    n, m, N = 20000, 4, 5000
    rom = mesh_rom(1, m)
    rom.nodes, rom.modes = rng.standard_normal((n, 3)), rng.standard_normal((3 * n, m))
    q = rng.standard_normal((N, m))
    h = synthetic_history(N=N, order=1, m=m)
    h.bodies[0] = BodyTrack("rod", rom, h.bodies[0].R, h.bodies[0].A, q)
    tracemalloc.start()
    largest = results.largest_deflections(h)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    steps, dmax = largest["rod"]
    assert len(steps) == results.MAX_NODAL_SAMPLES
    ref = [np.linalg.norm((rom.modes @ q[k]).reshape(n, 3), axis=1).max() for k in steps]
    assert np.allclose(dmax, ref, rtol=1e-12, atol=0)
    assert peak < 8 * 8 * results.NODAL_BLOCK, peak          # a few blocks, not 2000 steps x 3n
