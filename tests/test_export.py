"""ffrf export: the CalculiX/Abaqus deck against CalculiX itself, the Exudyn .npz against the ROM."""
import json
import re
import shutil
import subprocess

import numpy as np
import pytest

from conftest import ROOT, run_ffrf, run_json

BAR = """
[[bodies]]
name = "bar"
type = "flexible"
model = "solid"
geometry = {{ box = [1.0, 0.1, 0.05] }}
material = {{ E = 2.1e11, nu = 0.3, rho = 7850.0 }}
mesh = {{ size = {size}, order = 2 }}
reduction = {{ method = "free-free", modes = 10 }}

[bodies.interfaces.end]
center = [-0.5, 0.0, 0.0]
select = {{ plane = {{ point = [-0.5, 0.0, 0.0], normal = [1.0, 0.0, 0.0] }} }}
"""
SIZES = (0.05, 0.025)             # m: two meshes, the second with half the element size


@pytest.fixture(scope="module")
def bars(tmp_path_factory):
    """size -> (folder, ffrf's free-free frequencies) of the bar, its deck exported."""
    out = {}
    for size in SIZES:
        d = tmp_path_factory.mktemp(f"bar{size}")
        (d / "bar.toml").write_text(BAR.format(size=size))
        rom = run_json("reduce", "bar.toml", "--body", "bar", "-o", "bar.rom.h5", "--build-dir", "build", cwd=d)
        run_json("export", "bar.toml", "--body", "bar", "--to", "inp", "-o", "bar.inp", "--build-dir", "build", cwd=d)
        out[size] = d, np.array(rom["frequencies_hz"])
    return out


def calculix_frequencies(folder, deck="bar.inp", count=16) -> np.ndarray:
    """The lowest `count` eigenfrequencies (Hz) CalculiX finds for `deck` with no boundary
    conditions (a *FREQUENCY step in a main deck that includes it), from its .dat table."""
    (folder / "check.inp").write_text(f"*INCLUDE, INPUT={deck}\n*STEP\n*FREQUENCY\n{count}\n*END STEP\n")
    subprocess.run(["ccx", "check"], cwd=folder, check=True, capture_output=True, timeout=600)
    table = (folder / "check.dat").read_text().split("E I G E N V A L U E   O U T P U T")[1].split("P A R T I")[0]
    lam = np.array([float(row[1]) for row in re.findall(r"^\s*(\d+)\s+(\S+)\s+\S+\s+\S+\s+\S+\s*$", table, re.M)])
    assert len(lam) == count
    return np.sqrt(np.clip(lam, 0.0, None)) / (2 * np.pi)


# CalculiX prints eigenvalues to 7 significant digits: a frequency to 2.5e-7 of itself; twice that.
PRINT_RESOLUTION = 1e-6


@pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) not installed")
def test_calculix_free_free_frequencies_match(bars):
    """The exported deck, free–free in CalculiX (6 rigid + 10 elastic), gives ffrf's 10 lowest
    elastic frequencies on the same mesh. The codes differ only in the mass quadrature:
    CalculiX integrates the C3D10 mass on 4 points (exact for degree 2), dolfinx exactly (the
    stiffness, degree 2 on straight cells, both exactly). A mass rule exact for degree 2k − 2
    keeps the eigenvalue error O(h^2k) (Strang & Fix, An Analysis of the Finite Element Method,
    1973, section 6.3; Banerjee & Osborn, Numer. Math. 56 (1989)), here O(h^4): the same order
    as the discretisation error but with a smaller constant. So (a) each mode's difference is
    at most the change of ffrf's own frequency from h to h/2 (the discretisation error's size,
    plus the print resolution), and (b) halving h shrinks the largest difference at least 4x
    (16x asymptotically; 4x leaves room for these coarse meshes)."""
    diff = {}
    for size, (folder, ours) in bars.items():
        theirs = calculix_frequencies(folder)
        assert np.all(theirs[:6] < 1e-3 * theirs[6])             # six rigid-body modes
        diff[size] = np.abs(theirs[6:] / ours - 1.0)
    discretisation = np.abs(bars[SIZES[1]][1] / bars[SIZES[0]][1] - 1.0)
    for size in SIZES:
        assert np.all(diff[size] <= discretisation + PRINT_RESOLUTION), (size, diff[size], discretisation)
    assert diff[SIZES[1]].max() <= diff[SIZES[0]].max() / 4 + PRINT_RESOLUTION, diff


def _deck_block(text: str, card: str) -> list:
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.upper().startswith(card))
    rows = []
    for line in lines[start + 1:]:
        if line.startswith("*"):
            break
        rows.append([float(v) for v in line.split(",")])
    return rows


def test_deck_cells_in_abaqus_order(bars):
    """Every C3D10 has positive corner volume and its nodes 5–10 at the midpoints of the edges
    1-2, 2-3, 3-1, 1-4, 2-4, 3-4 (the box's cells are straight: exact to round-off); the
    interface set is the nodes on the face x = -0.5; the material is the scene's."""
    folder, _ = bars[SIZES[0]]
    text = (folder / "bar.inp").read_text()
    assert "units: SI" in text
    X = np.array(_deck_block(text, "*NODE"))[:, 1:]
    cells = np.array(_deck_block(text, "*ELEMENT"), dtype=np.int64)[:, 1:] - 1
    x = X[cells]
    vol = np.einsum("ij,ij->i", np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]), x[:, 3] - x[:, 0])
    assert vol.min() > 0
    edges = [(0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3)]
    mid = np.stack([0.5 * (x[:, a] + x[:, b]) for a, b in edges], axis=1)
    assert np.abs(x[:, 4:] - mid).max() <= 1e-12
    nset = np.concatenate([np.array(r) for r in _deck_block(text, "*NSET, NSET=END")]).astype(np.int64) - 1
    on_face = np.flatnonzero(np.abs(X[:, 0] + 0.5) <= 1e-9)
    assert np.array_equal(np.sort(nset), on_face)
    assert _deck_block(text, "*ELASTIC") == [[2.1e11, 0.3]] and _deck_block(text, "*DENSITY") == [[7850.0]]


def skew_stack(V: np.ndarray) -> np.ndarray:
    """(3n, 3c): each node's 3 x 3 skew matrix [v]× of each column of V (3n, c), stacked."""
    n, c = V.shape[0] // 3, V.shape[1]
    v = V.reshape(n, 3, c)
    S = np.zeros((n, 3, c, 3))
    S[:, 0, :, 1], S[:, 0, :, 2], S[:, 1, :, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    S[:, 1, :, 0], S[:, 2, :, 0], S[:, 2, :, 1] = v[:, 2], -v[:, 1], v[:, 0]
    return S.reshape(3 * n, 3 * c)


def test_exudyn_export_round_trips_the_rom(bars):
    """The .npz reads without pickle; the mode basis, reference positions and reduced M, K, D
    are the ROM's exactly; the mass-weighted terms of ObjectFFRFreducedOrder equal their
    definitions evaluated on the FE model's full mass matrix (M = M_s ⊗ I3, skew matrices built
    here) to round-off (1e-10 of the sum of the products' magnitudes); the gravity
    marker's weights give the deformed centre of mass for any q, the interface marker's weights
    sum to 1 and their offset reaches the interface centre."""
    import scipy.sparse as sp

    from contracts.rom import read_rom
    from preprocess import read_fe_body

    folder, _ = bars[SIZES[0]]
    run_json("export", "bar.toml", "--body", "bar", "--to", "exudyn", "-o", "bar.exudyn.npz", "--build-dir", "build",
             cwd=folder)
    rom = read_rom(folder / "bar.rom.h5")
    fe = read_fe_body(next((folder / "build").glob("bar-*.fe.h5")))
    with np.load(folder / "bar.exudyn.npz", allow_pickle=False) as z:
        d = {k: z[k] for k in z.files}
    meta = json.loads(str(d["meta"]))
    assert meta["format"] == "ffrf-exudyn" and meta["modes"] == rom.n_modes == 10 and meta["interfaces"] == {"end": "rigid"}
    assert all(a.dtype != object for a in d.values())
    n, m = rom.n_nodes, rom.n_modes
    assert np.array_equal(d["modeBasis"], rom.modes) and d["modeBasis"].shape == (3 * n, m)
    assert np.array_equal(d["referencePositions"], rom.nodes.ravel())
    for key, A in (("massMatrixReduced", rom.M), ("stiffnessMatrixReduced", rom.K), ("dampingMatrixReduced", rom.D)):
        assert np.array_equal(d[key], A), key
    assert d["outputVariableModeBasis"].shape == (n, 6 * m)
    assert np.array_equal(d["outputVariableModeBasis"][:, 6 * 3:6 * 4], rom.stress_modes[3])

    M = sp.kron(fe.M_s, sp.identity(3), format="csr")
    Psi, xref = rom.modes, rom.nodes.reshape(-1, 1)
    Phit = np.tile(np.eye(3), (n, 1))
    Psit, xt = skew_stack(Psi), skew_stack(xref)
    absM = abs(M)
    pairs = {"inertia": (xt, xt), "mPhitTPsi": (Phit, Psi), "mPhitTPsiTilde": (Phit, Psit),
             "mXRefTildePsi": (xt, Psi), "mXRefTildePsiTilde": (xt, Psit), "mPsiTildePsi": (Psit, Psi),
             "mPsiTildePsiTilde": (Psit, Psit)}
    for key, (L, R) in pairs.items():
        A = L.T @ (M @ R)
        scale = (np.abs(L).T @ (absM @ np.abs(R))).max()         # the sum's magnitude: round-off is of that
        assert d[key].shape == A.shape, key
        assert np.abs(d[key] - A).max() <= 1e-10 * scale, key
    assert abs(d["mass"] - fe.M_s.sum()) <= 1e-12 * fe.M_s.sum()
    com = (Phit.T @ (M @ xref)).ravel() / fe.M_s.sum()
    assert np.abs(d["centerOfMass"] - com).max() <= 1e-12 * np.abs(rom.nodes).max()

    w, nodes = d["gravity.weights"], d["gravity.nodes"]
    q = np.random.default_rng(0).normal(size=m)
    deformed = rom.nodes[nodes] + (Psi @ q).reshape(n, 3)[nodes]
    com = (rom.invariants["s0"] + rom.invariants["I3"] @ q) / rom.invariants["mass"]
    assert np.abs(w.sum() - 1.0) <= 1e-12 and np.abs(w @ deformed - com).max() <= 1e-12 * np.abs(deformed).max()
    assert len(nodes) < n
    wi = d["interface.end.weights"]
    assert np.array_equal(d["interface.end.nodes"], np.sort(fe.interfaces["end"].nodes))
    assert abs(wi.sum() - 1.0) <= 1e-12
    assert np.abs(wi @ rom.nodes[d["interface.end.nodes"]] + d["interface.end.offset"]
                  - rom.interfaces["end"]["center"]).max() <= 1e-12


RIGID = """
[[bodies]]
name = "block"
type = "rigid"
mass = 1.0
center_of_mass = [0.0, 0.0, 0.0]
inertia = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
"""


@pytest.mark.parametrize("args, field", [
    (["bar.toml", "--body", "bar", "--to", "abaqus", "-o", "x.inp"], "--to = 'abaqus'"),
    (["rigid.toml", "--body", "block", "--to", "inp", "-o", "x.inp"], "bodies.block.type = 'rigid'"),
    (["rigid.toml", "--body", "block", "--to", "exudyn", "-o", "x.npz"], "bodies.block.type = 'rigid'"),
    (["bar.toml", "--body", "bar", "--to", "inp", "-o", "folder"], "--out = "),
    (["bar.toml", "--to", "inp", "-o", "x.inp"], "--body = None: is required with a scene; allowed: a flexible "
                                                 "solid body of it (bar)"),
    (["bar.toml", "--body", "bar", "--to", "inp", "-o", "x.npz"], "--out = 'x.npz': --to inp writes a "
                                                                   "CalculiX/Abaqus deck; allowed: a file ending in .inp"),
    (["bar.toml", "--body", "bar", "--to", "exudyn", "-o", "x.inp"], "--out = 'x.inp'"),
    (["build/none.fe.h5", "--to", "exudyn", "-o", "x.npz"], "SOURCE = "),
    (["block.toml", "--body", "block", "--to", "inp", "-o", "x.inp"], "bodies.block.fe_model = 'abaqus'"),
])
def test_bad_input_is_one_line(tmp_path, args, field):
    """One line on stderr naming the field, the value and what is allowed; exit 2; nothing written.
    An imported FE model has no deck of ffrf's to write (it raised KeyError: exit 1)."""
    (tmp_path / "block.toml").write_text((ROOT / "scenes" / "abaqus_block.toml").read_text().replace('"../', f'"{ROOT}/'))
    (tmp_path / "bar.toml").write_text(BAR.format(size=0.05))
    (tmp_path / "rigid.toml").write_text(RIGID)
    (tmp_path / "folder").mkdir()
    p = run_ffrf("export", *args, "--quiet", cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ffrf: error: " + field) and "allowed" in lines[0], p.stderr
    assert not (tmp_path / "x.inp").exists() and not (tmp_path / "x.npz").exists()
