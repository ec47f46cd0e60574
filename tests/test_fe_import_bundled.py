"""The bundled exports and scenes of every import route (tests/data/interop/README.md): the t20
part of meshes/ as CalculiX wrote it (C3D4 deck, .sti/.mas/.dof, its clamped eigenvalues) and
as pyNastran wrote the same matrices (BDF with DMIG cards, ASCII OP4), checked against
CalculiX's own eigenvalues and the deck's density x volume; and each import scene of scenes/
run end to end through the CLI."""
import json
import re

import numpy as np
import pytest
import scipy.linalg as sl
import scipy.sparse as sp

from conftest import ROOT, run_ffrf
from test_fe_import import DATA, dat_frequencies_hz, imported

from contracts.errors import InputError
from contracts.scene import scene_from_dict

RHO = 7850.0                                  # the t20 deck's *DENSITY (and the BDF's MAT1)
JOB = "t20C3D4"


def t20(fe_model):
    return imported({"name": "t20", "fe_model": fe_model, "reduction": {"method": "free-free", "modes": 6}})


@pytest.fixture(scope="module")
def calculix():
    return t20({"format": "calculix", "inp": f"{JOB}.inp"})


def dat_eigenvalues(text):
    """The EIGENVALUE column of the .dat's table (CalculiX 2.20, 7 significant digits)."""
    table = text.split("E I G E N V A L U E   O U T P U T")[1].split("P A R T I C I P A T I O N")[0]
    return np.array([float(ln.split()[1]) for ln in table.splitlines()
                     if len(ln.split()) == 5 and ln.split()[0].isdigit()])


def top_nodes(fe):
    """The body's node indices of the deck's *NSET TOP (the end face y = 0.1885 m)."""
    from preprocess.fe_import.fe_body import node_set_indices
    from preprocess.fe_import.inp import parse_deck
    deck = parse_deck((DATA / f"{JOB}.inp").read_text(), "deck")
    labels = deck.labels[np.isin(deck.labels, np.unique(np.concatenate(list(deck.elements.values()))))]
    return node_set_indices(deck, np.sort(labels))["TOP"]


def clamped(fe, held):
    """(ω², M-normalised modes, free DOFs) of K and M with the held nodes' DOFs removed: the
    *BOUNDARY TOP, 1, 3 of t20C3D4_clamped.inp. Dense: 1 044 DOFs."""
    M = sp.kron(fe.M_s, sp.identity(3), format="csr")
    free = np.setdiff1d(np.arange(3 * len(fe.nodes)), (3 * held[:, None] + np.arange(3)).ravel())
    lam, phi = sl.eigh(fe.K[free][:, free].toarray(), M[free][:, free].toarray())
    return lam, phi, free


def test_calculix_t20_clamped_frequencies_are_calculix_own(calculix):
    """CalculiX's matrices, clamped at the deck's *NSET TOP as its own *FREQUENCY run was,
    give its 10 eigenvalues to its 7 printed digits (half a unit of the 7th: 5e-7 relative).
    (Free–free, CalculiX 2.20's own eigenvalues of this deck are up to 1e-5 off a dense solve
    of its matrices, so its clamped run is the reference: tests/data/interop/README.md.)"""
    held = top_nodes(calculix)
    assert np.array_equal(held, np.flatnonzero(np.abs(calculix.nodes[:, 1] - 0.1885) < 1e-12))   # the end face
    lam, _, _ = clamped(calculix, held)
    want = dat_eigenvalues((DATA / f"{JOB}_clamped.dat").read_text())
    assert len(want) == 10
    assert np.allclose(lam[:10], want, rtol=5e-7, atol=0), lam[:10] / want - 1
    f = dat_frequencies_hz((DATA / f"{JOB}_clamped.dat").read_text())
    assert np.allclose(np.sqrt(lam[:10]) / (2 * np.pi), f, rtol=5e-7, atol=0)


def test_calculix_t20_mass_is_the_decks_density_times_its_volume(calculix):
    """C3D4's consistent mass: 1ᵀM_s1 = ρ V and Xᵀ M_s 1 = ρ ∫x dV of the deck's own
    tetrahedra (linear shape functions sum to one and interpolate x; 13 printed digits, sums
    of ~1e4 entries: 1e-11). The deck is a P1 mesh of meshes/t20_data.step: its volume is the
    CAD part's to the mesh's chordal error (measured +1.4 %, below 2 %)."""
    x = calculix.nodes[calculix.cells]                                   # (cells, 4, 3)
    v = np.abs(np.einsum("ij,ij->i", np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]), x[:, 3] - x[:, 0])) / 6
    mp = calculix.mass_properties()
    assert mp["mass"] == pytest.approx(RHO * v.sum(), rel=1e-11)
    assert np.allclose(mp["center_of_mass"], (v[:, None] * x.mean(axis=1)).sum(0) / v.sum(), rtol=0, atol=1e-11 * 0.04)
    assert v.sum() == pytest.approx(1.83885e-05, rel=0.02)                # CAD volume (meshes/README.md part)


def test_nastran_t20_dmig_gives_calculixs_matrices_to_its_digits(calculix):
    """pyNastran's large-field DMIG prints 11 significant digits, 10 for a negative value: each
    entry of K and M within 5e-10 of CalculiX's (13 digits). Then each clamped eigenvalue moves
    by at most 5e-10 (|φ|ᵀ|K||φ| + λ |φ|ᵀ|M||φ|) (first-order perturbation, φ M-normalised), the
    bound used here per mode; the mass is the same ρ V. K identifies the deck's steel (the BDF's
    MAT1 is not read) and equals the C3D4 elements' K within that round-off: stresses available."""
    nas = t20({"format": "nastran", "bdf": f"{JOB}.bdf"})
    assert np.array_equal(nas.nodes, calculix.nodes) and np.array_equal(nas.cells, calculix.cells)
    for A, B in ((nas.K, calculix.K), (nas.M_s, calculix.M_s)):
        D = abs(A - B).tocoo()
        assert np.all(D.data <= 5e-10 * abs(B).tocsr()[D.row, D.col].A1 + 1e-300)
    assert nas.M_s.sum() == pytest.approx(calculix.M_s.sum(), rel=1e-10)
    lam_c, phi, free = clamped(calculix, top_nodes(calculix))
    lam_n, _, _ = clamped(nas, top_nodes(calculix))
    K, M = abs(calculix.K[free][:, free]), abs(sp.kron(calculix.M_s, sp.identity(3), format="csr")[free][:, free])
    p = np.abs(phi[:, :10])
    bound = 5e-10 * (np.einsum("ik,ik->k", p, K @ p) + lam_c[:10] * np.einsum("ik,ik->k", p, M @ p))
    assert np.all(np.abs(lam_n[:10] - lam_c[:10]) <= bound), (lam_n[:10] - lam_c[:10]) / bound
    assert nas.elastic is not None and nas.stress_note.startswith("stresses from the C3D4 elements")


def test_nastran_t20_op4_gives_calculixs_matrices_bit_for_bit(calculix):
    """The OP4 file holds the same doubles at 17 digits (E23.16 round-trips an IEEE double),
    rows 3 per GRID in ascending ID: K and M come back exactly as the CalculiX route reads them."""
    nas = t20({"format": "nastran", "bdf": f"{JOB}.bdf", "op4": f"{JOB}.op4"})
    assert abs(nas.K - calculix.K).max() == 0 and abs(nas.M_s - calculix.M_s).max() == 0


IMPORT_SCENES = ["abaqus_block", "ansys_rotor", "ansys_full_beam", "calculix_t20", "nastran_t20"]


@pytest.mark.parametrize("name", IMPORT_SCENES)
def test_bundled_import_scene_runs_end_to_end(name, tmp_path):
    """Each import route from its scene in scenes/, as a user runs it (`ffrf simulate`), cut to
    20 steps without the error estimate: the body's files are found from the scene's folder,
    the ROM keeps the export's mass, and the joint holds it (constraint violation at round-off
    of the part's size)."""
    text = (ROOT / "scenes" / f"{name}.toml").read_text()
    dt = float(re.search(r"^dt = (\S+)$", text, re.M).group(1))
    text = re.sub(r"^t_end = \S+$", f"t_end = {20 * dt!r}", text, count=1, flags=re.M)
    scene = tmp_path / f"{name}.toml"                          # the scene's relative paths, from scenes/
    scene.write_text(text.replace('"../', f'"{ROOT}/') + "\n[accuracy]\nestimate = false\n")
    p = run_ffrf("simulate", scene, "--out", tmp_path / "out", "--build-dir", tmp_path / "build", "--json",
                 "--quiet", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    assert s["steps"] == 20 and s["max_constraint_violation"] < 1e-12
    assert (tmp_path / "out" / "sensors.csv").exists()


def test_an_import_without_stress_states_runs_with_its_error_estimate(tmp_path):
    """The rotor's export has no stress states (its K is no one isotropic material's), so the
    model-form estimate's stiffened companion cannot be built: the run goes on with that source
    listed as not estimated and a warning that says why, as a user runs the bundled scene (its
    error estimate on, cut to 40 steps); the modes companion, built from the same factorisation,
    is still estimated."""
    text = (ROOT / "scenes" / "ansys_rotor.toml").read_text()
    dt = float(re.search(r"^dt = (\S+)$", text, re.M).group(1))
    text = re.sub(r"^t_end = \S+$", f"t_end = {40 * dt!r}", text, count=1, flags=re.M)
    scene = tmp_path / "ansys_rotor.toml"
    scene.write_text(text.replace('"../', f'"{ROOT}/'))
    p = run_ffrf("simulate", scene, "--out", tmp_path / "out", "--build-dir", tmp_path / "build", "--json",
                 cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "the model form estimate has no model to compare with" in p.stderr and "stresses not available" in p.stderr
    est = json.loads(p.stdout)["accuracy"]["end"]
    assert est["model_form"]["m"] is None and "no model with geometric stiffening" in est["model_form"]["note"]
    assert est["modes"]["m"] > 0 and not est["complete"]


def _scaled_mass(path, factor):
    """A .mas file with every value times `factor`, as the export printed them (13 digits)."""
    rows = [line.split() for line in path.read_text().splitlines() if line.strip()]
    return "".join(f"{r} {c}  {float(v) * factor:.13e}\n" for r, c, v in rows)


@pytest.mark.parametrize("change", ["mass x 10", "density in t/mm3", "nastran RHO"])
def test_a_mass_matrix_that_is_not_the_decks_density_times_its_volume_is_refused(tmp_path, change):
    """1ᵀ M_s 1 = ρ V for any element's consistent or lumped mass: a mass matrix ten times the
    deck's (another model's, or another unit's), or a deck whose *DENSITY (MAT1 RHO) is in
    another unit than its matrices, had been reduced silently with the matrices' mass. Refused
    naming the mass file and the ratio; the unchanged files pass (the tests above)."""
    from preprocess.fe_import import import_body_model
    for f in DATA.glob(f"{JOB}.*"):
        (tmp_path / f.name).write_bytes(f.read_bytes())
    fe = {"format": "calculix", "inp": f"{JOB}.inp"}
    if change == "mass x 10":
        (tmp_path / f"{JOB}.mas").write_text(_scaled_mass(DATA / f"{JOB}.mas", 10.0))
        ratio = "10 x"
    elif change == "density in t/mm3":                           # 7850 kg/m³ = 7.85e-9 t/mm³
        text = (DATA / f"{JOB}.inp").read_text()
        assert text.count("*DENSITY\n7.850000000000e+03\n") == 1
        (tmp_path / f"{JOB}.inp").write_text(text.replace("*DENSITY\n7.850000000000e+03\n", "*DENSITY\n7.85e-9\n"))
        ratio = "1e+12 x"
    else:
        fe = {"format": "nastran", "bdf": f"{JOB}.bdf"}
        text = (DATA / f"{JOB}.bdf").read_text()
        assert text.count("*                  7850.\n") == 1
        (tmp_path / f"{JOB}.bdf").write_text(text.replace("*                  7850.\n", "*                  2700.\n"))
        ratio = "2.907 x"
    body = {"name": "t20", "fe_model": fe, "reduction": {"method": "free-free", "modes": 6}}
    with pytest.raises(InputError) as e:
        import_body_model(scene_from_dict({"bodies": [body]}, base_dir=tmp_path), "t20")
    assert e.value.field == "bodies.t20.fe_model.mass" and ratio in str(e.value), str(e.value)
    assert "the deck's density" in str(e.value)
