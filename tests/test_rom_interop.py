"""ROMs to MBDyn (.fem) and Simpack-style SID files and back (ffrf/export/mbdyn.py, sid.py):
the sample FEM file of MBDyn's manual read against what the manual says of it, and a bar's
ROM exported through the CLI and read back against the ROM and its FE model."""
import numpy as np
import pytest
import scipy.sparse as sp

from conftest import ROOT, run_ffrf, run_json
from contracts.errors import InputError

DATA = ROOT / "tests" / "data" / "interop"
BAR = """
[[bodies]]
name = "bar"
geometry = { box = [1.0, 0.1, 0.05] }
material = { E = 2.1e11, nu = 0.3, rho = 7850.0 }
mesh = { size = 0.05, order = 2 }
reduction = { method = "free-free", modes = 6 }

[bodies.interfaces.end]
center = [-0.5, 0.0, 0.0]
select = { plane = { point = [-0.5, 0.0, 0.0], normal = [1.0, 0.0, 0.0] } }
"""
DIGITS = 1e-15                  # 17 significant digits written: each number to ~1e-16 of itself, twice that


@pytest.fixture(scope="module")
def bar(tmp_path_factory):
    """(folder, ROM, FE body) of a P2 steel bar, free–free, 6 modes, an interface 'end'; its
    ROM exported --to mbdyn and --to sid through the CLI."""
    from contracts.rom import read_rom
    from preprocess import read_fe_body

    d = tmp_path_factory.mktemp("bar")
    (d / "bar.toml").write_text(BAR)
    run_json("reduce", "bar.toml", "--body", "bar", "-o", "bar.rom.h5", "--build-dir", "build", cwd=d)
    for to, out in (("mbdyn", "bar.fem"), ("sid", "bar.sid")):
        s = run_json("export", "bar.toml", "--body", "bar", "--to", to, "-o", out, "--build-dir", "build", cwd=d)
        assert s["to"] == to and s["modes"] == 6
    return d, read_rom(d / "bar.rom.h5"), read_fe_body(next((d / "build").glob("bar-*.fe.h5")))


def rel(a, b, scale=None) -> float:
    """max |a − b| relative to `scale`, by default max |b|."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.abs(a - b).max() / (scale or max(np.abs(b).max(), 1e-300)))


def invariant_scale(rom, key) -> float:
    """The magnitude of the sum an invariant is, m · |x|^i |Φ|^j: the frame origin at the centre
    of mass and free–free modes make s0 and I3 themselves vanish to round-off (their own
    largest entry is no scale)."""
    m, x, phi = rom.invariants["mass"], np.abs(rom.nodes).max(), np.abs(rom.modes).max()
    return {"mass": m, "s0": m * x, "I3": m * phi, "P0": m * x * x, "P1": m * x * phi, "P2": m * phi * phi}[key]


# --- MBDyn: the manual's own sample ------------------------------------------------------------

def test_mbdyn_manual_sample_reads_as_the_manual_describes_it():
    """MBDyn's manual's "Dynamic Model" FEM file (tests/data/interop/README.md): 3 nodes, 2 modes;
    M = diag(2, 2), K = diag(1, 100), so f = sqrt(k/m)/2π = 0.1125 and 1.125 Hz; the manual
    states its global inertia: m = 3, centre of mass 0, J = diag(11, 3, 11), which the reader
    gets from record 11 (unit masses and unit rotational inertias at y = −2, 0, 2)."""
    from ffrf.export.mbdyn import read_fem

    rom = read_fem(DATA / "mbdyn_manual_dynamic.fem")
    assert rom.n_nodes == 3 and rom.n_modes == 2 and not rom.interfaces
    assert np.array_equal(rom.M, rom.M.T) and np.array_equal(rom.M, np.diag([2.0, 2.0]))
    assert np.allclose(rom.frequencies_hz, np.sqrt([1 / 2, 100 / 2]) / (2 * np.pi), rtol=1e-15, atol=0)
    mp = rom.mass_properties
    assert mp["mass"] == 3.0 and np.array_equal(mp["center_of_mass"], np.zeros(3))
    assert np.allclose(mp["inertia"], np.diag([11.0, 3.0, 11.0]), rtol=0, atol=1e-14)
    assert np.allclose(rom.nodes, [[0, -2, 0], [0, 0, 0], [0, 2, 0]], rtol=0, atol=0)
    # mode 1 lifts the end nodes in z: I3 = Σ m_i φ_i = (0, 0, 2), as the unit lumped masses give
    assert np.allclose(rom.invariants["I3"][:, 0], [0, 0, 2], rtol=0, atol=0)


def test_mbdyn_static_sample_is_refused_in_one_line():
    """The manual's "Static Model" has a zero modal mass (static shapes only): no frequencies, so
    no ROM for ffrf; one line naming the file, the record and what is allowed."""
    from ffrf.export.mbdyn import read_fem

    with pytest.raises(InputError, match=r"mbdyn_manual_static.fem RECORD GROUP 9 = 'not positive definite': "
                                         r"allowed: a positive definite modal mass") as e:
        read_fem(DATA / "mbdyn_manual_static.fem")
    assert "\n" not in str(e.value)


# --- MBDyn: ffrf's ROM out and back ----------------------------------------------------------

def test_mbdyn_round_trip_recovers_the_rom(bar):
    """Written with 17 significant digits, read back: nodes, modes at the nodes, M, K, D, the
    mass, first moment and inertia (record 12), and the interface's centre and rigid-fit rows
    (node interface.end) to 1e-15 of each array's largest entry (the 1e-12 asked, with room);
    I3 too, exactly as a property of the row-sum lumping: Σ m_i Φ_i = (M_s 1)ᵀ Φ = 1ᵀ M_s Φ for a
    symmetric M_s. P1, P2 are the lumped masses' approximations of the consistent ones: not
    equal, close on this mesh (P1 1.8e-3, P2 3.9e-4 of their largest entry, measured; asserted
    below 5 %: what MBDyn itself computes from a .fem)."""
    from ffrf.export.mbdyn import read_fem

    folder, rom, fe = bar
    back = read_fem(folder / "bar.fem")
    assert back.n_nodes == rom.n_nodes and back.n_modes == rom.n_modes == 6
    for a, b in ((back.nodes, rom.nodes), (back.modes, rom.modes), (back.M, rom.M), (back.K, rom.K)):
        assert rel(a, b) <= DIGITS
    assert np.array_equal(back.D, rom.D)
    for key, scale in (("mass", None), ("center_of_mass", np.abs(rom.nodes).max()), ("inertia", None)):
        assert rel(back.mass_properties[key], rom.mass_properties[key], scale) <= DIGITS, key
    for key in ("mass", "s0", "P0", "I3"):
        assert rel(back.invariants[key], rom.invariants[key], invariant_scale(rom, key)) <= 1e-12, key
    assert rel(back.invariants["mass"], fe.M_s.sum()) <= 1e-12
    itf, got = rom.interfaces["end"], back.interfaces["end"]
    for key in ("center", "Phi_t", "Phi_r"):
        assert rel(got[key], itf[key]) <= DIGITS, key
    for key in ("P1", "P2"):
        assert 0 < rel(back.invariants[key], rom.invariants[key]) < 0.05, key     # measured 1.8e-3, 3.9e-4
    assert np.allclose(np.sort(back.frequencies_hz), np.sort(rom.frequencies_hz), rtol=1e-12, atol=0)


def test_mbdyn_file_layout_follows_the_manual(bar):
    """Records 1 to 13 once each, in order; the header's counts: the FE nodes and one node per
    interface, 6 normal modes; record 11's Y and Z masses equal X, and sum to the mass."""
    folder, rom, fe = bar
    text = (folder / "bar.fem").read_text()
    groups = [int(ln.split()[3].rstrip(",")) for ln in text.splitlines() if ln.startswith("** RECORD GROUP")]
    assert groups == list(range(1, 14))
    head = text.split("** RECORD GROUP 1")[1].split("** RECORD GROUP 2")[0].splitlines()[2].split()
    assert head == ["REV0", str(rom.n_nodes + 1), "6", "0", "0", "0"]
    lumped = np.loadtxt(text.split("GROUP 11, DIAGONAL OF LUMPED MASS MATRIX\n")[1].split("**")[0].splitlines())
    assert np.array_equal(lumped[:, 1], lumped[:, 0]) and np.array_equal(lumped[:, 2], lumped[:, 0])
    assert abs(lumped[:, 0].sum() - fe.M_s.sum()) <= 1e-12 * fe.M_s.sum()


def test_bad_fem_file_is_one_line(tmp_path):
    """A record with too few numbers: one line naming the file and record, the count found and
    the count allowed."""
    from ffrf.export.mbdyn import read_fem

    text = (DATA / "mbdyn_manual_dynamic.fem").read_text().replace("0 0 1 0 0 0\n0 0 0 0 0 0\n", "0 0 1 0 0 0\n", 1)
    (tmp_path / "short.fem").write_text(text)
    with pytest.raises(InputError, match=r"short.fem RECORD GROUP 8 = '30 numbers': allowed: 36 finite numbers"):
        read_fem(tmp_path / "short.fem")


# --- SID -------------------------------------------------------------------------------------

def test_sid_round_trip_recovers_every_invariant(bar):
    """SID carries the invariants themselves (Taylor matrices of order 1 of J, Cr, Oe and mdCM):
    read back, mass, s0, I3, P0, P1, P2, M, K, D, nodes, modes and the interface (node n + 1)
    equal the ROM's to 1e-12 of each array's largest entry (17 digits written; P1, P2 are
    recovered through sums and differences of the written terms, a few ulps more)."""
    from ffrf.export.sid import read_sid

    folder, rom, _ = bar
    back = read_sid(folder / "bar.sid", interfaces={"end": rom.n_nodes + 1})
    assert back.n_nodes == rom.n_nodes and back.n_modes == 6
    for key in ("mass", "s0", "I3", "P0", "P1", "P2"):
        assert rel(back.invariants[key], rom.invariants[key], invariant_scale(rom, key)) <= 1e-12, key
    for a, b in ((back.nodes, rom.nodes), (back.modes, rom.modes), (back.M, rom.M), (back.K, rom.K)):
        assert rel(a, b) <= 1e-12
    for key in ("center", "Phi_t", "Phi_r"):
        assert rel(back.interfaces["end"][key], rom.interfaces["end"][key]) <= 1e-12, key
    assert rel(back.mass_properties["center_of_mass"], rom.mass_properties["center_of_mass"],
               np.abs(rom.nodes).max()) <= 1e-12
    assert rel(back.mass_properties["inertia"], rom.mass_properties["inertia"]) <= 1e-12


def test_sid_terms_are_the_fe_models_integrals(bar):
    """The written terms against their definitions on the FE model itself (M = M_s ⊗ I3, not
    the invariants): Ct = Φᵀ M 1_t, Cr's row k = Σ (x × φ_k) weighted by M, J = Σ (x·x I − x xᵀ)
    by M, the mass-weighted sums as matrices; to 1e-10 of the sums' magnitudes (round-off of
    products over ~1e4 nodes)."""
    from ffrf.export.sid import sid_terms

    _, rom, fe = bar
    n = rom.n_nodes
    M = sp.kron(fe.M_s, sp.identity(3), format="csr")
    Phi, x = rom.modes, rom.nodes
    T = np.tile(np.eye(3), (n, 1))
    X = np.zeros((3 * n, 3))                                          # rows of x̃ᵀ per node: x̃ᵀ w = w × x
    for i in range(n):
        xi = x[i]
        X[3 * i:3 * i + 3] = np.array([[0, xi[2], -xi[1]], [-xi[2], 0, xi[0]], [xi[1], -xi[0], 0]])
    terms = sid_terms(rom)
    scale = np.abs(Phi).T @ (abs(M) @ (np.abs(T) + np.abs(X)))
    assert np.abs(terms["Ct"][0] - Phi.T @ (M @ T)).max() <= 1e-10 * scale.max()
    assert np.abs(terms["Cr"][0] - Phi.T @ (M @ X)).max() <= 1e-10 * scale.max()
    J = X.T @ (M @ X)
    assert np.abs(terms["J"][0] - J).max() <= 1e-10 * np.abs(J).max()
    assert np.abs(terms["mdCM"][0][:, 0] - T.T @ (M @ x.ravel())).max() <= 1e-10 * fe.M_s.sum()


def test_bad_sid_file_is_one_line(tmp_path, bar):
    """A SID file whose Cr is of order 0 (no elastic coupling): one line naming the block."""
    from ffrf.export.sid import read_sid

    folder, _, _ = bar
    lines, out, inside = (folder / "bar.sid").read_text().splitlines(), [], False
    for ln in lines:
        inside = (inside or ln == "Cr") and ln != "end Cr"
        if inside and ln.strip().startswith("m1("):
            continue
        out.append(ln.replace("order     = 1", "order     = 0") if inside else ln)
    (tmp_path / "bad.sid").write_text("\n".join(out) + "\n")
    with pytest.raises(InputError, match=r"bad.sid Cr = 'order 0': allowed: order 1"):
        read_sid(tmp_path / "bad.sid")


@pytest.mark.parametrize("to", ["mbdyn", "sid"])
def test_export_of_a_rigid_body_is_refused(tmp_path, to):
    """--to mbdyn / sid of a rigid body: one line, exit 2, nothing written."""
    (tmp_path / "rigid.toml").write_text('[[bodies]]\nname = "block"\ntype = "rigid"\nmass = 1.0\n'
                                         'center_of_mass = [0.0, 0.0, 0.0]\n'
                                         'inertia = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\n')
    p = run_ffrf("export", "rigid.toml", "--body", "block", "--to", to, "-o", "x.out", "--quiet", cwd=tmp_path)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1 and "bodies.block.type = 'rigid'" in lines[0], p.stderr
    assert not (tmp_path / "x.out").exists()
