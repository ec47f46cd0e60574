"""Modal reduction against Euler–Bernoulli beam theory, orthonormality, static completeness of
Craig–Bampton, reference conditions, and the ROM's invariants at q = 0."""
import io
from pathlib import Path

import numpy as np
import pytest

from conftest import scene_dict, solid_body
from contracts.cache import cache_path
from contracts.errors import InputError
from contracts.hashing import body_input_hash
from contracts.progress import Progress
from contracts.rom import read_rom
from contracts.scene import scene_from_dict
from preprocess import read_fe_body
from reduce import reduce_body
from reduce.coupling import interface_dofs, rigid_map

E, NU, RHO = 2.1e11, 0.3, 7850.0
L, B = 1.0, 0.02                                # 1:50 square steel bar
EI_RHOA = E * B**4 / 12 / (RHO * B * B)
FREE_FREE = [4.7300, 7.8532, 10.9956]           # β_n L
CANTILEVER = [1.8751, 4.6941, 7.8548]


def f_euler_bernoulli(beta_l):
    return beta_l**2 / (2 * np.pi * L**2) * np.sqrt(EI_RHOA)


def face(x):
    return {"center": [x, 0.0, 0.0], "select": {"plane": {"point": [x, 0.0, 0.0], "normal": [1.0, 0.0, 0.0]}}}


def bar(reduction, size=0.01, interfaces=None):
    return scene_from_dict(scene_dict(solid_body(
        geometry={"box": [L, B, B]}, material={"E": E, "nu": NU, "rho": RHO}, size=size, order=2,
        interfaces=interfaces if interfaces is not None else {"A": face(-0.5), "B": face(0.5)},
        reduction=reduction)))


def reduced(tmp_path, reduction, **kw):
    scene = bar(reduction, **kw)
    s = reduce_body(scene, "bar", build_dir=tmp_path)
    fe_path = cache_path(tmp_path, "bar", body_input_hash(scene, scene.body("bar")), "fe")
    return s, read_rom(s["rom"]), read_fe_body(fe_path)


def bending(freqs):
    """The bending frequencies: each comes as a pair (two equal bending planes of a square bar)."""
    f = np.asarray(freqs)
    pairs = [f[i] for i in range(len(f) - 1) if abs(f[i + 1] / f[i] - 1) < 1e-3]
    return np.array(pairs)


@pytest.mark.parametrize("method, betas", [("free-free", FREE_FREE), ("craig-bampton", CANTILEVER)])
def test_bending_frequencies_match_euler_bernoulli(tmp_path, method, betas):
    # A 3-D P2 solid is not an Euler–Bernoulli beam: shear and rotary inertia lower the
    # frequencies by about (β r_g)² ~ (10.99 * 0.0058)² ~ 0.4 % for the third free–free mode
    # of a 1:50 bar; the discretisation error at h = b/2 is smaller still (checked below).
    # The 1 % holds for the first three bending modes.
    red = {"method": method, "modes": 10}
    if method == "craig-bampton":
        red["frame"] = "A"
    s, rom, _ = reduced(tmp_path, red, interfaces={"A": face(-0.5)})
    f = bending(s["frequencies_hz"])[:3]
    expected = np.array([f_euler_bernoulli(b) for b in betas])
    print(method, f, expected, f / expected - 1)
    assert np.all(np.abs(f / expected - 1) < 0.01)


def test_frequencies_converge_with_the_mesh(tmp_path):
    # Conforming FE frequencies approach the exact ones from above, and the change halves
    # (at least) with each refinement: P2 errors in λ are O(h^4), here pre-asymptotic.
    fs = []
    for h in (0.02, 0.01, 0.0067):
        s = reduce_body(bar({"method": "free-free", "modes": 6}, size=h, interfaces={}), "bar",
                        build_dir=tmp_path / f"h{h}")
        fs.append(bending(s["frequencies_hz"])[:3])
    fs = np.array(fs)
    assert np.all(fs[1] <= fs[0] * (1 + 1e-9)) and np.all(fs[2] <= fs[1] * (1 + 1e-9))
    assert np.all(np.abs(fs[2] - fs[1]) < 0.5 * np.abs(fs[1] - fs[0]))


def test_free_free_modes_orthonormal_and_orthogonal_to_rigid_motions(tmp_path):
    s, rom, fe = reduced(tmp_path, {"method": "free-free", "modes": 8}, interfaces={})
    Phi = rom.modes
    M = fe.M
    assert np.abs(Phi.T @ (M @ Phi) - np.eye(8)).max() < 1e-10
    R = rigid_map(rom.nodes, np.zeros(3))       # about the body frame origin (center of mass)
    scale = np.sqrt(np.diag(R.T @ (M @ R)))
    assert np.abs((R.T @ (M @ Phi)) / scale[:, None]).max() < 1e-10
    # Mean-axis frame: the body frame origin is the center of mass; the invariants say so too.
    assert np.abs(rom.invariants["s0"]).max() < 1e-12 * rom.invariants["mass"]
    assert np.abs(rom.invariants["I3"]).max() < 1e-10 * np.sqrt(rom.invariants["mass"])
    assert np.allclose(rom.K, np.diag((2 * np.pi * rom.frequencies_hz) ** 2), rtol=1e-10)


def test_invariants_reproduce_mass_properties(tmp_path):
    s, rom, fe = reduced(tmp_path, {"method": "craig-bampton", "modes": 6, "frame": "A"})
    inv, mp = rom.invariants, fe.mass_properties()
    m = inv["mass"]
    c = inv["s0"] / m + rom.frame["origin_in_geometry"]
    P = inv["P0"] - m * np.outer(inv["s0"] / m, inv["s0"] / m)
    J = np.trace(P) * np.eye(3) - P
    assert m == pytest.approx(mp["mass"], rel=1e-10)
    assert np.abs(c - mp["center_of_mass"]).max() < 1e-10 * L
    assert np.abs(J - mp["inertia"]).max() < 1e-10 * np.abs(mp["inertia"]).max()
    assert np.abs(sum(inv["P2"][k, k] for k in range(3)) - rom.M).max() < 1e-10


@pytest.mark.parametrize("interfaces, static", [(None, 0), ({"A": face(-0.5), "B": face(0.5)}, 6)], ids=["frame", "two"])
def test_no_fixed_interface_modes_leave_the_static_modes(tmp_path, interfaces, static):
    """modes = 0 (allowed): Craig–Bampton keeps only the constraint modes of the interfaces other
    than the frame (Guyan's static condensation: 6 for B), none with the frame alone, where the
    body is rigid; the inertia is the FE model's either way."""
    s, rom, fe = reduced(tmp_path, {"method": "craig-bampton", "modes": 0, "frame": "A"}, size=0.02,
                         interfaces=interfaces or {"A": face(-0.5)})
    assert rom.n_modes == static and rom.invariants["mass"] == pytest.approx(fe.mass_properties()["mass"], rel=1e-10)


def test_craig_bampton_static_modes_are_exact_for_interface_loads(tmp_path):
    # Clamp A (the frame), load B's master with a unit force or moment: the full FE static
    # solution lies in the Craig–Bampton basis, so the ROM reproduces it to solver round-off.
    import scipy.sparse.linalg as spla

    from reduce.coupling import COMPONENTS, build_transform
    s, rom, fe = reduced(tmp_path, {"method": "craig-bampton", "modes": 4, "frame": "A"})
    assert s["constraint_modes"] == 6
    tr = build_transform(fe.nodes, fe.interfaces, fe.nodal_masses, {"A": list(COMPONENTS)})
    Kt = (tr.T.T @ fe.K @ tr.T).tocsc()
    lu = spla.splu(Kt)
    rows_B = np.vstack([rom.interfaces["B"]["Phi_t"], rom.interfaces["B"]["Phi_r"]])   # 6 x m
    for j in range(6):
        f = np.zeros(Kt.shape[0])
        f[tr.master_cols["B"][j]] = 1.0
        u_full = tr.T @ lu.solve(f)
        q = np.linalg.solve(rom.K, rows_B[j])                    # reduced load = Φ_Bᵀ e_j
        u_rom = rom.modes @ q
        assert np.abs(u_rom - u_full).max() < 1e-8 * np.abs(u_full).max()


def test_reference_conditions_pinned_sliding_give_simply_supported_modes(tmp_path):
    # The seed's connecting rod: A pinned (x, y, z and the torsion rx), B sliding (y, z):
    # a simply supported beam, f_n = (nπ)² / (2π L²) sqrt(EI / ρA).
    red = {"method": "modes", "modes": 6, "fix": {"A": ["x", "y", "z", "rx"], "B": ["y", "z"]}}
    s, rom, _ = reduced(tmp_path, red)
    f = bending(s["frequencies_hz"])[:2]
    expected = np.array([f_euler_bernoulli(n * np.pi) for n in (1, 2)])
    assert np.all(np.abs(f / expected - 1) < 0.01)
    assert rom.frame["reference_conditions"] == red["fix"]


@pytest.mark.parametrize("red, field, words", [
    ({"method": "modes", "modes": 4, "fix": {"A": ["x", "y", "z"], "B": ["y"]}}, "reduction.fix", "rigid-body motion"),
    ({"method": "modes", "modes": 4, "fix": {"A": ["x", "y", "z", "rx", "ry", "rz"], "B": ["y"]}},
     "reduction.fix", "over-fixes"),
    ({"method": "craig-bampton", "modes": 4, "frame": "nosuch"}, "reduction.frame", "unknown frame interface"),
    ({"method": "free-free", "modes": 10**7}, "reduction.modes", "more modes than free DOFs"),
])
def test_bad_reductions_are_refused(tmp_path, red, field, words):
    with pytest.raises(InputError) as e:
        reduce_body(bar(red, size=0.05), "bar", build_dir=tmp_path)
    assert e.value.field == f"bodies.bar.{field}" and words in str(e.value)
    assert not list(tmp_path.glob("*.rom.h5"))


def test_interface_couplings(tmp_path):
    # rigid (RBE2): the frame face is clamped, and B's nodes move as a rigid body with their
    # master, so the modes there equal A_B [Φ_t; Φ_r] exactly. average (RBE3): only the
    # weighted rigid fit of the frame face is held, the face may warp: softer, so lower
    # frequencies (Rayleigh quotient over a larger space), and the fit itself is zero.
    red = {"method": "craig-bampton", "modes": 4, "frame": "A"}
    _, rigid, fe = reduced(tmp_path / "rigid", red)
    itf_avg = {"A": {**face(-0.5), "coupling": "average"}, "B": face(0.5)}
    _, avg, fe_avg = reduced(tmp_path / "avg", red, interfaces=itf_avg)
    assert np.all(avg.frequencies_hz < rigid.frequencies_hz * (1 - 1e-3))
    a = avg.interfaces["A"]
    assert np.abs(np.vstack([a["Phi_t"], a["Phi_r"]])).max() < 1e-10 * np.abs(avg.modes).max()
    b = rigid.interfaces["B"]
    nodes_B = fe.interfaces["B"].nodes
    A_B = rigid_map(rigid.nodes[nodes_B], b["center"])
    # (the rows come from the least-squares fit, exact for a rigid field up to cond(AᵀWA)·eps)
    assert np.abs(rigid.modes[interface_dofs(nodes_B)] - A_B @ np.vstack([b["Phi_t"], b["Phi_r"]])).max() \
        < 1e-10 * np.abs(rigid.modes).max()


def test_damping_in_modal_coordinates(tmp_path):
    # Rayleigh D = αM + βK is α + β ω² on the diagonal of orthonormal modes; a modal ratio ζ
    # adds 2 ζ ω. Both as asked, nothing off the diagonal.
    red = {"method": "craig-bampton", "modes": 4, "frame": "A", "rayleigh": [2.0, 1e-5], "damping_ratio": 0.01}
    _, rom, _ = reduced(tmp_path, red, size=0.05, interfaces={"A": face(-0.5)})
    w = 2 * np.pi * rom.frequencies_hz
    assert np.allclose(np.diag(rom.D), 2.0 + 1e-5 * w**2 + 2 * 0.01 * w, rtol=1e-12)
    assert np.count_nonzero(rom.D - np.diag(np.diag(rom.D))) == 0


@pytest.mark.parametrize("damage", ["truncate", "version"])
def test_corrupt_or_newer_rom_is_refused_by_simulate(tmp_path, damage):
    import h5py

    from conftest import run_ffrf
    s, rom, _ = reduced(tmp_path, {"method": "free-free", "modes": 2}, size=0.05, interfaces={})
    path = Path(s["rom"])
    if damage == "truncate":
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 3])
    else:
        with h5py.File(path, "r+") as f:
            f.attrs["version"] = 7
    scene = tmp_path / "s.toml"
    scene.write_text(f'[[bodies]]\nname = "bar"\nrom = "{path}"\n')
    p = run_ffrf("simulate", scene, "--out", tmp_path / "out", "--quiet", cwd=tmp_path)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "ROM file" in p.stderr
    assert not (tmp_path / "out").exists()


def test_keeping_one_of_a_pair_of_equal_frequencies_is_warned(tmp_path):
    # A square bar bends alike in y and z: its bending frequencies come in equal pairs (split
    # only by the mesh's asymmetry, ~2e-5 here), so 1 or 3 modes keep an arbitrary mix of a
    # pair's two shapes, 2 modes keep both.
    warned = {}
    for m in (1, 2, 3):
        body = {"name": "bar", "type": "flexible", "geometry": {"box": [1.0, 0.02, 0.02]},
                "material": {"E": 7e10, "nu": 0.33, "rho": 2700.0}, "mesh": {"size": 0.02, "order": 2},
                "reduction": {"method": "craig-bampton", "modes": m, "frame": "root"},
                "interfaces": {"root": {"center": [-0.5, 0, 0],
                                        "select": {"plane": {"point": [-0.5, 0, 0], "normal": [1, 0, 0]}}}}}
        out = io.StringIO()
        reduce_body(scene_from_dict({"bodies": [body]}), "bar", build_dir=tmp_path, progress=Progress(stream=out))
        warned[m] = "has a twin of the same frequency" in out.getvalue()
    assert warned == {1: True, 2: False, 3: True}


