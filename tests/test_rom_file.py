"""The ROM file: exact round trips (flexible and rigid), checked reading (each refusal a
one-line InputError), atomic writing."""
import contextlib
import re

import h5py
import numpy as np
import pytest
import scipy.sparse.linalg as spla

import contracts.rom
from conftest import assert_same, scene_dict, solid_body
from contracts.checksum import stamp
from contracts.errors import InputError
from contracts.rom import FORMAT_NAME, ROM, ROM_VERSION, check_rom, load_case_names, read_rom, rigid_rom, write_rom


def _symmetric(A):
    return A + A.transpose(0, 2, 1)


def synthetic_rom(n=7, m=4, seed=0, **changes) -> ROM:
    """Random content, but physical reduced matrices (M positive definite, K semidefinite, its
    frequencies those of K and M), which the reader checks."""
    rng = np.random.default_rng(seed)
    r = rng.standard_normal
    A, B = r((m, m)), r((m, m))
    M, K = A @ A.T + m * np.eye(m), B @ B.T
    lam = np.linalg.eigvalsh(np.linalg.solve(np.linalg.cholesky(M), np.linalg.solve(np.linalg.cholesky(M), K).T))
    rom = ROM(
        name="rod", input_hash="ab" * 32, method="craig-bampton",
        frame={"origin_in_geometry": r(3), "axes": "geometry", "description": "attached to interface 'pin'",
               "reference_conditions": {"pin": ["x", "y", "z", "rx", "ry", "rz"], "slide": ["y"]}},
        order=2, nodes=r((n, 3)), cells=rng.integers(0, n, (3, 10)), modes=r((3 * n, m)),
        frequencies_hz=np.sqrt(np.clip(lam, 0, None)) / (2 * np.pi), K=K, M=M, D=r((m, m)),
        invariants={"mass": 1.5, "s0": r(3), "I3": r((3, m)), "P0": r((3, 3)), "P1": r((3, 3, m)),
                    "P2": r((3, 3, m, m))},
        interfaces={"slide": {"center": r(3), "coupling": "average", "Phi_t": r((3, m)), "Phi_r": r((3, m))},
                    "pin": {"center": r(3), "coupling": "rigid", "Phi_t": r((3, m)), "Phi_r": r((3, m))}},
        stress_modes=r((m, n, 6)),
        mass_properties={"mass": 1.5, "center_of_mass": r(3), "inertia": r((3, 3))},
        geometric_stiffness={"cases": load_case_names(["slide"]), "K_G": _symmetric(r((18, m, m)))}, units="SI")
    for k, v in changes.items():
        setattr(rom, k, v)
    return rom


@contextlib.contextmanager
def restamped(path):
    """Edit a ROM file and store the checksum of the edit: a file written wrong, not changed
    afterwards, so the checks behind the checksum are what must refuse it."""
    with h5py.File(path, "r+") as f:
        yield f
        stamp(f)


def refused(path, match):
    with pytest.raises(InputError, match=match) as e:
        read_rom(path)
    assert "\n" not in str(e.value)
    return str(e.value)


@pytest.fixture
def rom_file(tmp_path):
    rom = synthetic_rom()
    return write_rom(tmp_path / "rod.rom.h5", rom), rom


def test_round_trip_is_exact(rom_file):
    path, rom = rom_file
    back = read_rom(path)
    assert_same(rom, back)
    assert back.n_modes == 4 and back.n_nodes == 7
    assert back.cells.dtype == np.int64 and back.modes.dtype == np.float64
    assert list(back.interfaces) == ["slide", "pin"]                   # insertion order kept


def test_file_layout_and_no_objects(rom_file):
    path, _ = rom_file
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == FORMAT_NAME and f.attrs["version"] == ROM_VERSION == 4
        assert f["modes"].shape == (21, 4) and f["invariants/P2"].shape == (3, 3, 4, 4)
        assert f["interfaces/pin/Phi_r"].shape == (3, 4) and f["interfaces/pin"].attrs["coupling"] == "rigid"
        kinds = []
        f.visititems(lambda name, obj: kinds.append(obj.dtype.kind) if isinstance(obj, h5py.Dataset) else None)
        assert set(kinds) <= {"f", "i"}                                  # numbers only: nothing pickled


def test_without_stress_and_geometric_stiffness(tmp_path):
    rom = synthetic_rom(stress_modes=None, geometric_stiffness={}, method="free-free")
    rom.frame["reference_conditions"] = {}
    assert_same(rom, read_rom(write_rom(tmp_path / "a.rom.h5", rom)))


def test_rigid_round_trip(tmp_path):
    J = np.array([[1e-5, 0, 0], [0, 1e-5, 0], [0, 0, 0.002727]])
    rom = rigid_rom("crank", 0.36, [0.075, 0.0, 0.0], J, input_hash="x", interfaces={"A": [0.0, 0.0, 0.0]})
    back = read_rom(write_rom(tmp_path / "crank.rom.h5", rom))
    assert_same(rom, back)
    assert back.n_modes == 0 and back.n_nodes == 0 and back.nodes.shape == (0, 3) and back.cells.shape == (0, 4)
    assert back.interfaces["A"]["Phi_t"].shape == (3, 0) and back.invariants["P2"].shape == (3, 3, 0, 0)
    # its invariants reproduce the given inertia about the COM: J = tr(P) I − P, P = P0 − m c cᵀ
    inv, c = back.invariants, back.mass_properties["center_of_mass"]
    P = inv["P0"] - inv["mass"] * np.outer(c, c)
    assert np.allclose(np.trace(P) * np.eye(3) - P, J, rtol=0, atol=1e-15)
    assert np.allclose(inv["s0"] / inv["mass"], c)


def test_fe_body_rom_round_trip(tmp_path):
    """The parts fit: a real P2 bar, its modes, invariants and stress modes through the file."""
    from contracts.scene import scene_from_dict
    from preprocess import build_body_model
    from contracts.isotropic import lame
    from reduce.invariants import invariants
    from reduce.stress_modes import nodal_stress_modes

    body = build_body_model(scene_from_dict(scene_dict(solid_body(size=0.05, order=2))), "bar")
    lam, Phi = spla.eigsh(body.K, M=body.M, sigma=-1.0, k=10)
    lam, Phi = lam[6:], Phi[:, 6:]                                      # elastic modes
    mp = body.mass_properties()
    X = body.nodes - mp["center_of_mass"]
    m = Phi.shape[1]
    l_, mu_ = lame(2.1e11, 0.3)
    rom = ROM(name="bar", input_hash=body.input_hash, method="free-free",
              frame={"origin_in_geometry": mp["center_of_mass"], "axes": "geometry",
                     "description": "mean axes", "reference_conditions": {}},
              order=2, nodes=X, cells=body.cells, modes=Phi, frequencies_hz=np.sqrt(lam) / (2 * np.pi),
              K=np.diag(lam), M=np.eye(m), D=np.zeros((m, m)), invariants=invariants(body.M_s, X, Phi),
              interfaces={}, stress_modes=nodal_stress_modes(X, body.cells, l_, mu_, Phi),
              mass_properties={k: mp[k] for k in ("mass", "center_of_mass", "inertia")})
    back = read_rom(write_rom(tmp_path / "bar.rom.h5", rom))
    assert_same(check_rom(rom), back)
    assert back.stress_modes.shape == (m, len(X), 6)


# ---------------------------------------------------------------- refusals

def test_missing_and_not_hdf5(tmp_path):
    refused(tmp_path / "nope.rom.h5", "does not exist")
    (tmp_path / "x.rom.h5").write_text("hello")
    refused(tmp_path / "x.rom.h5", "cannot be opened as HDF5")


def test_truncated_file_is_refused(rom_file):
    path, _ = rom_file
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    refused(path, "ROM file")


def test_missing_dataset_is_refused(rom_file):
    path, _ = rom_file
    with restamped(path) as f:
        del f["invariants/P2"]
    refused(path, "truncated or corrupt")


def test_wrong_format_is_refused(rom_file):
    path, _ = rom_file
    with h5py.File(path, "r+") as f:
        f.attrs["format"] = "ffrf-fe-body"
    text = refused(path, re.escape("an ffrf file of another kind (format 'ffrf-fe-body'); allowed: a ROM file (.rom.h5)"))
    assert "rebuild" not in text            # not over a good file of another kind


def test_newer_version_is_refused(rom_file):
    path, _ = rom_file
    with h5py.File(path, "r+") as f:
        f.attrs["version"] = ROM_VERSION + 1
    text = refused(path, f"version is {ROM_VERSION + 1}")
    assert f"allowed: <= {ROM_VERSION}" in text


def test_older_version_is_refused_with_the_remedy(rom_file):
    """Files written before content checksums are not trusted: rebuilt (cache) or refused."""
    path, _ = rom_file
    with h5py.File(path, "r+") as f:
        f.attrs["version"] = ROM_VERSION - 1
    text = refused(path, f"version is {ROM_VERSION - 1}, allowed: {ROM_VERSION}")
    assert f"rebuild it with `ffrf reduce <scene> --body rod -o {path}`" in text


@pytest.mark.parametrize("change,what", [
    ({"cases": ["acc_x"]}, "geometric_stiffness.cases"),                                 # not the 12 + 6k scheme
    ({"cases": load_case_names(["nowhere"])}, "geometric_stiffness.cases"),              # unknown interface
    ({"K_G": np.ones((18, 4, 3))}, "K_G shape"),
    ({"K_G": np.arange(18 * 16.0).reshape(18, 4, 4)}, "symmetric"),
])
def test_bad_geometric_stiffness_is_refused(tmp_path, change, what):
    rom = synthetic_rom()
    rom.geometric_stiffness = {**rom.geometric_stiffness, **change}
    with pytest.raises(InputError, match=what):
        write_rom(tmp_path / "r.rom.h5", rom)
    assert list(tmp_path.iterdir()) == []


def test_geometric_stiffness_factors_are_documented_in_the_file(rom_file):
    import json
    path, rom = rom_file
    with h5py.File(path, "r") as f:
        g = f["geometric_stiffness"]
        cases, factors = json.loads(g.attrs["cases"]), json.loads(g.attrs["factors"])
    assert cases == rom.geometric_stiffness["cases"] and len(factors) == 18
    assert factors[cases.index("omega_zz")]["unit"] == "rad^2/s^2" and factors[cases.index("slide.mx")]["unit"] == "N m"


def test_nan_is_refused(rom_file):
    path, _ = rom_file
    with restamped(path) as f:
        f["K"][1, 2] = np.nan
    refused(path, "K = '1 non-finite value")
    with pytest.raises(InputError, match="non-finite"):
        write_rom(path.with_name("b.rom.h5"), synthetic_rom(K=np.full((4, 4), np.inf)))


@pytest.mark.parametrize("dataset,shape,what", [
    ("modes", (20, 4), "modes shape"), ("K", (4, 3), "K shape"), ("invariants/P1", (3, 3, 5), "P1 shape"),
    ("interfaces/pin/Phi_t", (3, 3), "Phi_t shape"), ("stress_modes", (4, 6, 6), "stress_modes shape"),
    ("cells", (3, 4), "cells shape"),
])
def test_shape_mismatch_is_refused(rom_file, dataset, shape, what):
    path, _ = rom_file
    with restamped(path) as f:
        del f[dataset]
        f.create_dataset(dataset, data=np.zeros(shape, dtype=np.int64 if dataset == "cells" else float))
    refused(path, what)


def test_bad_cell_index_is_refused(rom_file):
    path, _ = rom_file
    with restamped(path) as f:
        f["cells"][0, 0] = 7
    refused(path, "cells")


# ---------------------------------------------------------------- writing

def test_write_checks_the_rom(tmp_path):
    for changes, match in [({"method": "guyan"}, "method"), ({"order": 3}, "order"), ({"units": "mm"}, "units"),
                           ({"M": np.eye(3)}, "M shape"), ({"frequencies_hz": "fast"}, "frequencies_hz"),
                           ({"interfaces": {"a/b": {}}}, "interface name")]:
        with pytest.raises(InputError, match=match):
            write_rom(tmp_path / "r.rom.h5", synthetic_rom(**changes))
    assert list(tmp_path.iterdir()) == []


def test_failed_write_leaves_old_file_and_no_temp(rom_file, monkeypatch):
    path, rom = rom_file
    before = path.read_bytes()
    with pytest.raises(InputError):
        write_rom(path, synthetic_rom(K="not a matrix"))               # a field of the wrong type
    assert path.read_bytes() == before

    def fail(f, rom):
        raise RuntimeError("disk full")                                # a failure half way through the file
    monkeypatch.setattr(contracts.rom, "_write_interfaces", fail)
    with pytest.raises(RuntimeError):
        write_rom(path, synthetic_rom(seed=1))
    assert path.read_bytes() == before
    assert [p.name for p in path.parent.iterdir()] == [path.name]
