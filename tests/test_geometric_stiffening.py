"""Geometric stiffening (issue 6) against beam theory and a nonlinear model: the Southwell
coefficient of a rotating cantilever and of a spinning free bar, the string stiffening of an
axial tip force and its Euler buckling load, the solid route against the beam route, the
run-time load factors against statics, and the spin-up beam (Kane, Ryan & Banerjee 1987)
against the corotational reference of tests/reference/corotational_beam.py.

Closed forms use the Euler–Bernoulli mode shapes φ of docs/design.md section 4 and Rayleigh
quotients with the axial force N(x) of each load case (Rayleigh's principle: first-order
perturbation of ω² by K_G is exactly the quotient on the unperturbed mode):
  K_s = ∫ N(x)/(ρAΩ²) φ'² dx / ∫ φ² dx       (Southwell; 1.1933 for the cantilever's first mode
                                              at zero hub radius, Wright, Smith, Thompson &
                                              Worley, J. Appl. Mech. 49 (1982), table 1)
  R_P = ∫ φ'² dx / (ρA ∫ φ² dx)              (unit axial tension at the tip, N = 1)
"""
import numpy as np
import pytest
import scipy.linalg as la

from conftest import ROOT, run_json, scene_dict, solid_body
from contracts.errors import InputError
from contracts.hashing import rom_input_hash
from ffrf.pipeline import body_roms
from contracts.rom import read_rom
from contracts.scene import load_scene, scene_from_dict
from contracts.errors import SimulationError
from multibody.generalized_alpha import consistent_initial_state
from multibody.model import build_model
from multibody.simulate import simulate
from reduce import reduce_body
from reduce.beam import build_beam_rom

E, NU, RHO, L, B = 2.1e11, 0.3, 7850.0, 1.0, 0.02     # 1:50 square steel bar
RHOA, EI = RHO * B * B, E * B**4 / 12
X, W = np.polynomial.legendre.leggauss(200)


def integrate(f, a, b):
    return 0.5 * (b - a) * np.sum(W * f(0.5 * (b - a) * X + 0.5 * (a + b)))


def cantilever_mode(bl=1.8751040687):
    """φ and φ' of the first cantilever mode on [0, L]."""
    b = bl / L
    s = (np.cosh(bl) + np.cos(bl)) / (np.sinh(bl) + np.sin(bl))
    phi = lambda x: np.cosh(b * x) - np.cos(b * x) - s * (np.sinh(b * x) - np.sin(b * x))        # noqa: E731
    dphi = lambda x: b * (np.sinh(b * x) + np.sin(b * x) - s * (np.cosh(b * x) - np.cos(b * x)))  # noqa: E731
    return phi, dphi


def free_free_mode(bl=4.7300407449):
    """φ and φ' of the first free–free mode on [0, L]."""
    b = bl / L
    s = (np.cosh(bl) - np.cos(bl)) / (np.sinh(bl) - np.sin(bl))
    phi = lambda x: np.cosh(b * x) + np.cos(b * x) - s * (np.sinh(b * x) + np.sin(b * x))        # noqa: E731
    dphi = lambda x: b * (np.sinh(b * x) - np.sin(b * x) - s * (np.cosh(b * x) + np.cos(b * x)))  # noqa: E731
    return phi, dphi


PHI, DPHI = cantilever_mode()
K_S = integrate(lambda x: 0.5 * (L**2 - x**2) * DPHI(x) ** 2, 0, L) / integrate(lambda x: PHI(x) ** 2, 0, L)
R_P = integrate(lambda x: DPHI(x) ** 2, 0, L) / (RHOA * integrate(lambda x: PHI(x) ** 2, 0, L))


def test_closed_forms_are_the_literature_values():
    assert K_S == pytest.approx(1.1933, abs=2e-4)                      # Wright et al. (1982)
    phi, dphi = free_free_mode()
    assert integrate(dphi, 0, L) == pytest.approx(phi(L) - phi(0), rel=1e-10)   # φ' is φ's derivative


def face(x):
    return {"center": [x, 0.0, 0.0], "select": {"plane": {"point": [x, 0.0, 0.0], "normal": [1.0, 0.0, 0.0]}}}


def southwell(rom, case="omega_zz", n=2):
    """(λ_i(Ω) − λ_i(0)) / Ω² of the lowest n eigenvalues of K + Ω² K̂_G at Ω = 0.05 ω_1."""
    K, KG = rom.K, rom.geometric_stiffness["K_G"][rom.geometric_stiffness["cases"].index(case)]
    w2 = 0.0025 * K[0, 0]
    return (la.eigvalsh(K + w2 * KG)[:n] - la.eigvalsh(K)[:n]) / w2


@pytest.fixture(scope="module")
def solid_cantilever(tmp_path_factory):
    scene = scene_from_dict(scene_dict(solid_body(
        geometry={"box": [L, B, B]}, material={"E": E, "nu": NU, "rho": RHO}, size=0.02, position=[0.5, 0, 0],
        interfaces={"A": face(-0.5), "B": face(0.5)},
        reduction={"method": "craig-bampton", "modes": 4, "frame": "A", "geometric_stiffening": True})))
    s = reduce_body(scene, "bar", build_dir=tmp_path_factory.mktemp("solid"))
    return read_rom(s["rom"])


def beam_scene(reference="clamped", elements=20, **reduction):
    body = {"name": "bar", "type": "flexible", "model": "beam", "centerline": [[0, 0, 0], [L, 0, 0]],
            "section": {"rectangle": [B, B]}, "elements": elements, "material": {"E": E, "nu": NU, "rho": RHO},
            "reduction": {"method": "modes", "modes": 6, "geometric_stiffening": True, **reduction}}
    if reference != "free":
        body["reference_conditions"] = reference
    return scene_from_dict({"bodies": [body]})


@pytest.fixture(scope="module")
def beam_cantilever():
    return build_beam_rom(beam_scene(), "bar")[0]


def test_load_cases_are_stored_symmetric(solid_cantilever, beam_cantilever):
    for rom, itfs in ((solid_cantilever, ["B"]), (beam_cantilever, ["end", "mid"])):
        gs = rom.geometric_stiffness
        assert gs["cases"][12::6] == [f"{k}.fx" for k in itfs]           # the frame interface gets none
        KG = gs["K_G"]
        assert np.abs(KG - KG.transpose(0, 2, 1)).max() <= 1e-12 * np.abs(KG).max()


def test_southwell_coefficient_of_the_rotating_cantilever(solid_cantilever, beam_cantilever):
    # Beam route: 20 elements with element-constant N, error O(h²) ~ 1e-4. Solid P2 bar (one
    # element across): Poisson/shear effects of a 1:50 bar and the discretised mode, well below 1 %.
    assert southwell(beam_cantilever) == pytest.approx([K_S, K_S], rel=1e-3)
    assert southwell(solid_cantilever) == pytest.approx([K_S, K_S], rel=1e-2)
    # a spin about y stretches the bar alike (centrifugal field (x, 0, z)): the same stiffening
    assert southwell(solid_cantilever, "omega_yy") == pytest.approx([K_S, K_S], rel=1e-2)
    # solid and beam route agree with each other closer than with the closed form
    assert southwell(solid_cantilever) == pytest.approx(southwell(beam_cantilever), rel=5e-3)


def test_spin_about_the_beam_axis_does_not_stiffen_bending(beam_cantilever):
    """ω_x² loads the section only (x̄ on the axis): no axial force, K̂_G ≈ 0 for the beam."""
    gs = beam_cantilever.geometric_stiffness
    KG = gs["K_G"]
    assert np.abs(KG[gs["cases"].index("omega_xx")]).max() <= 1e-12 * np.abs(KG[gs["cases"].index("omega_zz")]).max()


def test_axial_tip_force_stiffens_by_the_string_term(solid_cantilever, beam_cantilever):
    for rom, case, tol in ((beam_cantilever, "end.fx", 1e-3), (solid_cantilever, "B.fx", 1e-2)):
        gs = rom.geometric_stiffness
        KG = gs["K_G"][gs["cases"].index(case)]
        assert np.diag(KG)[:2] == pytest.approx([R_P, R_P], rel=tol)    # modes 0, 1: the first pair


def test_compressive_tip_force_buckles_at_euler_load(beam_cantilever):
    """det(K − P K̂_G) = 0 at the cantilever's Euler load π² EI / (4 L²). Rayleigh–Ritz on the
    3 vibration modes of a bending plane (6 modes, square bar) is an upper bound; the buckling
    shape differs from them by a few tenths of a percent of load."""
    gs = beam_cantilever.geometric_stiffness
    KG = gs["K_G"][gs["cases"].index("end.fx")]                          # unit tension: compression is −P
    P = 1.0 / la.eigvalsh(KG, beam_cantilever.K)[-1]
    assert P == pytest.approx(np.pi**2 * EI / (4 * L**2), rel=5e-3)
    assert P >= np.pi**2 * EI / (4 * L**2) * (1 - 1e-9)


def test_free_bar_spinning_about_its_centre():
    """Free–free beam, inertia relief: uniform accelerations cause no stress; spin about z gives
    N = ρAΩ²((L/2)² − x²)/2 about the centre. The element-constant N (the element average)
    converges as h²: the error drops 4x from 20 to 40 elements."""
    rom, rom40 = (build_beam_rom(beam_scene("free", elements=n, method="free-free"), "bar")[0] for n in (20, 40))
    gs = rom.geometric_stiffness
    KG = gs["K_G"]
    big = np.abs(KG).max()
    for c in ("acc_x", "acc_y", "angacc_z"):
        assert np.abs(KG[gs["cases"].index(c)]).max() <= 1e-9 * big
    phi, dphi = free_free_mode()
    k_ff = integrate(lambda x: 0.5 * (L**2 / 4 - (x - L / 2) ** 2) * dphi(x) ** 2, 0, L) / \
        integrate(lambda x: phi(x) ** 2, 0, L)
    e20, e40 = southwell(rom)[0] / k_ff - 1, southwell(rom40)[0] / k_ff - 1
    assert abs(e40) < 1e-3 and 3.0 < e20 / e40 < 5.0


def test_knob_is_validated_and_hashed():
    with pytest.raises(InputError, match="bodies.bar.reduction.geometric_stiffening"):
        beam_scene(geometric_stiffening="yes")
    on, off = (beam_scene(geometric_stiffening=v).body("bar")["reduction"] for v in (True, False))
    assert rom_input_hash("fe", on) != rom_input_hash("fe", off)
    assert scene_from_dict(scene_dict(solid_body(reduction={"method": "free-free"}))).body("bar")["reduction"][
        "geometric_stiffening"] is False


# ---------------------------------------------------------------- run-time factors

def hanging_mass_scene(planar: bool):
    """A vertical beam clamped at its top, a point mass hung at its lower end, gravity, and an
    axial pull and a twisting torque applied at the end: nothing moves (the 2 bending modes are
    not excited), so the end carries the mass's weight plus the pull, and the torque."""
    return scene_from_dict({
        "scene": {"gravity": [0.0, -9.81, 0.0], "planar": planar},
        "bodies": [{"name": "bar", "type": "flexible", "model": "beam", "centerline": [[0, 0, 0], [0, -L, 0]],
                    "section": {"rectangle": [B, B]}, "elements": 8, "material": {"E": E, "nu": NU, "rho": RHO},
                    "reference_conditions": "clamped",
                    "reduction": {"method": "modes", "modes": 2, "geometric_stiffening": True}},
                   {"name": "mass", "type": "rigid", "mass": 5.0, "center_of_mass": [0, 0, 0],
                    "inertia": [[1e-4, 0, 0], [0, 1e-4, 0], [0, 0, 1e-4]], "position": [0, -L, 0]}],
        "joints": [{"type": "fixed", "bodies": ["ground", "bar.start"]},
                   {"type": "revolute" if planar else "spherical", "bodies": ["bar.end", "mass"]}],
        "forces": [{"type": "force", "at": "bar.end", "value": [0.0, -7.0, 0.0]},
                   {"type": "torque", "at": "bar.end", "value": [0.0, 3.0, 0.0]}]})


@pytest.mark.parametrize("planar", [True, False])
def test_load_factors_are_gravity_and_the_joint_reaction(tmp_path, planar):
    scene = hanging_mass_scene(planar)
    model = build_model(scene, body_roms(scene, tmp_path))
    sys_ = model.system
    s = consistent_initial_state(sys_, model.x0, model.xd0, 0.0)
    cases = model.roms[0].geometric_stiffness["cases"]
    lc = sys_.load_factors(0, s.x, s.xd, s.xdd, s.lam, 0.0, len(cases))
    want = np.zeros(len(cases))
    want[cases.index("acc_y")] = 9.81                                    # Aᵀ(R̈ − g), R̈ = 0
    want[cases.index("end.fy")] = -5.0 * 9.81 - 7.0                      # the mass and the force pull down
    want[cases.index("end.my")] = 0.0 if planar else 3.0                 # planar scenes: torques about z only
    assert np.abs(lc - want).max() <= 1e-9 * 9.81 * 5.0


# ---------------------------------------------------------------- energy of the stiffened swing

def soft_beam_pendulum(planar: bool, dt: float):
    """The soft pendulum on the beam route: a 1 x 0.02 x 0.02 m bar, E 7e9 Pa, pinned at one end
    and released horizontal under gravity, 8 stiffened modes, no damping, ρ∞ = 1; its swing
    stiffens it by the centrifugal and gravity cases, and its deflection is 2.8 mm."""
    return scene_from_dict({
        "scene": {"gravity": [0.0, -9.81, 0.0], "planar": planar, "t_end": 0.6},
        "solver": {"dt": dt, "rho_inf": 1.0},
        "bodies": [{"name": "bar", "type": "flexible", "model": "beam", "centerline": [[0, 0, 0], [1.0, 0, 0]],
                    "section": {"rectangle": [0.02, 0.02]}, "elements": 16,
                    "material": {"E": 7e9, "nu": 0.33, "rho": 2700.0}, "reference_conditions": "clamped",
                    "reduction": {"method": "modes", "modes": 8, "geometric_stiffening": True}}],
        "joints": [{"type": "revolute", "bodies": ["ground", "bar.start"], "axis": [0, 0, 1]}]})


def omitted_work(h, planar: bool) -> np.ndarray:
    """∫ ω̄ᵀΔJ ω̄̇ dt over a run (trapezoids; ω̄̇ by central differences): the share of d/dt(ΔJω̄) that
    the rotation row leaves out, ωᵀΔJω = −Σ_{i≤j} ω_iω_j qᵀK̂_ij q from the ROM's centrifugal cases."""
    from multibody.kernels.algebra import G_bar
    rom = h.bodies[0].rom
    gs, m = rom.geometric_stiffness, rom.n_modes
    K = np.array(gs["K_G"], float).reshape(-1, m, m)
    n0 = 3 if planar else 7
    q = h.coordinates[:, n0:n0 + m]
    if planar:
        w = np.zeros((len(h.t), 3))
        w[:, 2] = h.velocities[:, 2]
    else:
        w = np.array([2 * G_bar(x[3:7]) @ v[3:7] for x, v in zip(h.coordinates, h.velocities)])
    qKq = {c: np.einsum("ti,ij,tj->t", q, K[gs["cases"].index(f"omega_{c}")], q)
           for c in ("xx", "xy", "xz", "yy", "yz", "zz")}
    dJ = np.zeros((len(h.t), 3, 3))
    for a, b in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)):
        v = -qKq["xyz"[a] + "xyz"[b]] * (1.0 if a == b else 0.5)
        dJ[:, a, b] = dJ[:, b, a] = v
    wd = np.gradient(w, h.t, axis=0)
    p = np.einsum("ti,tij,tj->t", w, dJ, wd)
    return np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * np.diff(h.t))])


@pytest.mark.parametrize("planar", [True, False])
def test_the_stiffened_swing_keeps_its_energy_balance(tmp_path, planar):
    """Undamped, the stiffened pendulum's energy E (kinetic with T_G = ½ ω̄ᵀΔJω̄, gravity with
    V_G = −gᵀA s₂, elastic) changes only by the work of the one term of d/dt(ΔJω̄) the rotation
    row leaves out, ∫ ω̄ᵀΔJ ω̄̇ dt (kernels/stiffening.py): E(t) − E(0) − that work is the
    integrator's error at ρ∞ = 1, O(h²). It falls 4× when dt halves (order ≥ 1.6 asked) and is
    ≤ 1e-3 of the peak elastic energy at dt 2e-4 s (measured 1.8e-4 planar, 5.9e-4 in 3-D).
    Without the reciprocal torques the energy drifted by 1.6 % of that, whatever the dt."""
    balance = []
    for dt in (4e-4, 2e-4):
        scene = soft_beam_pendulum(planar, dt)
        h = simulate(scene, body_roms(scene, tmp_path))
        E = h.energy["total"] - h.energy["total"][0]
        balance.append(np.abs(E - omitted_work(h, planar)).max())
    elastic = h.energy["elastic"].max()
    assert balance[1] <= 1e-3 * elastic
    assert balance[0] / balance[1] >= 2 ** 1.6


# ---------------------------------------------------------------- the rotating cantilever in motion

def _frequency(t, y):
    """Mean angular frequency from the upward zero crossings (linearly interpolated)."""
    y = y - y.mean()
    i = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    tc = t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])
    return 2 * np.pi / np.mean(np.diff(tc))


@pytest.mark.parametrize("planar", [True, False])
def test_rotating_cantilever_vibrates_at_the_southwell_frequency(tmp_path, planar):
    """The spin-up beam's first modes at a constant hub rate Ω = 2 rad/s (Ω/ω0 = 0.53), from a
    small modal excitation. In the rotating frame (Southwell; e.g. Hodges & Rutkowski, AIAA J.
    19 (1981)): out of the plane of rotation ω² = ω0² + K_s Ω², in the plane ω² = ω0² + (K_s − 1) Ω²
    (the −Ω² is the centrifugal softening the FFRF quadratic velocity terms carry); without
    stiffening ω0² and ω0² − Ω². Tolerance 0.3 %: Southwell's relation is first order in Ω²
    (second-order terms ~ (Ω/ω_2)² K_s² small), 4 modes, generalised-α period error ~(ωh)²."""
    omega = 2.0
    for stiff in (True, False):
        scene = load_scene(SPIN_UP)
        scene.data["scene"].update(planar=planar, t_end=16.0)
        scene.data["bodies"][0]["reduction"]["geometric_stiffening"] = stiff
        scene.data["bodies"][0]["initial_modes"] = [1e-3] if planar else [1e-3, 1e-3]
        scene.data["joints"][0]["drive"] = {"speed": omega}
        scene.data["bodies"][0]["section"]["Iy"] = 6e-6                   # out of plane 2x stiffer: no
        h = simulate(scene, body_roms(scene, tmp_path / str(stiff)))   # degenerate pair of modes
        w0 = 1.8751040687**2 * np.sqrt(1.4e4 / 1.2) / 10.0**2            # EB first frequency, rad/s
        gain = K_S if stiff else 0.0
        in_plane = np.sqrt(w0**2 + (gain - 1.0) * omega**2)
        out_of_plane = np.sqrt(2 * w0**2 + gain * omega**2)
        n0 = 3 if planar else 7
        rom = h.bodies[0].rom
        # mode j moves in the plane of rotation when its y row dominates
        for j in range(1 if planar else 2):
            u = rom.modes[:, j].reshape(-1, 3)
            want = in_plane if np.abs(u[:, 1]).max() > np.abs(u[:, 2]).max() else out_of_plane
            assert _frequency(h.t, h.coordinates[:, n0 + j]) == pytest.approx(want, rel=3e-3)


# ---------------------------------------------------------------- spin-up beam

SPIN_UP = ROOT / "scenes" / "spin_up_beam_stiffened.toml"


def spin_up_tip(omega: float, stiffening: bool, tmp_path, scene_file=SPIN_UP, max_deflection=None):
    scene = load_scene(scene_file)
    scene.data["bodies"][0]["reduction"]["geometric_stiffening"] = stiffening
    scene.data["joints"][0]["drive"]["omega"] = omega
    if max_deflection is not None:
        scene.data["solver"]["max_deflection"] = max_deflection
    h = simulate(scene, body_roms(scene, tmp_path))
    tip, th = h.sensors["tip"], h.coordinates[:, 2]
    return h.t, -np.sin(th) * tip[:, 0] + np.cos(th) * tip[:, 1]


@pytest.fixture(scope="module")
def reference_6():
    from reference.corotational_beam import spin_up
    return spin_up(6.0)


def test_spin_up_without_stiffening_is_unbounded(tmp_path, reference_6):
    """Linear FFRF softens the in-plane modes by Ω² (ω² = ω0² − Ω²): past the first bending
    frequency (3.8 rad/s) the deflection grows exponentially. The run stops when it passes 10 %
    of the length, naming geometric stiffening; with that guard lifted it grows beyond 1000×
    the nonlinear beam's peak by t = 19 s."""
    peak = np.abs(reference_6[1]).max()
    with pytest.raises(SimulationError, match=r"reduction.geometric_stiffening = true"):
        spin_up_tip(6.0, False, tmp_path)
    t, w = spin_up_tip(6.0, False, tmp_path, max_deflection=1e300)
    assert np.abs(w[t >= 19.0]).min() > 1e3 * peak


def test_spin_up_with_stiffening_matches_the_corotational_beam(tmp_path, reference_6):
    """Ω_s = 6 rad/s, 0–20 s: the stiffened linear FFRF (4 modes, consistent mass) against the
    nonlinear corotational beam (lumped mass, HHT). Tolerance 3 % of the peak deflection: the
    models differ by the mass discretisation and the modal truncation (both ~0.1 %), by the
    terms of second order in w/L ≈ 0.06 that linear FFRF drops (~0.4 %), and by their time
    integrators; measured 0.34 % (bench/spin_up_beam.py)."""
    tr, wr = reference_6
    t, w = spin_up_tip(6.0, True, tmp_path)
    peak = np.abs(wr).max()
    assert np.abs(np.interp(tr, t, w) - wr).max() <= 0.03 * peak
    assert np.abs(w[t >= 15.0]).max() <= 0.05 * peak                  # after the spin-up: small, bounded


@pytest.mark.slow
@pytest.mark.parametrize("omega", [4.0, 10.0])
def test_spin_up_other_rates_match_the_corotational_beam(tmp_path, omega):
    from reference.corotational_beam import spin_up
    tr, wr = spin_up(omega)
    t, w = spin_up_tip(omega, True, tmp_path)
    assert np.abs(np.interp(tr, t, w) - wr).max() <= 0.03 * np.abs(wr).max()


@pytest.mark.slow
def test_spin_up_solid_route_matches_the_corotational_beam(tmp_path, reference_6):
    tr, wr = reference_6
    t, w = spin_up_tip(6.0, True, tmp_path, ROOT / "scenes" / "spin_up_beam.toml")
    assert np.abs(np.interp(tr, t, w) - wr).max() <= 0.03 * np.abs(wr).max()


def test_spin_up_in_3d_matches_planar(tmp_path, reference_6):
    """The 3-D kernels (spatial beam elements, 4 modes: 2 per bending plane) on the same spin-up:
    in-plane the same deflection, out of plane none."""
    scene = load_scene(SPIN_UP)
    scene.data["scene"]["planar"] = False
    h = simulate(scene, body_roms(scene, tmp_path))
    from multibody.drives import spin_up
    th = np.array([spin_up(6.0, 15.0)(t) for t in h.t])
    tip = h.sensors["tip"]
    w = -np.sin(th) * tip[:, 0] + np.cos(th) * tip[:, 1]
    tr, wr = reference_6
    assert np.abs(np.interp(tr, h.t, w) - wr).max() <= 0.03 * np.abs(wr).max()
    assert np.abs(tip[:, 2]).max() <= 1e-9


# ---------------------------------------------------------------- MPI

@pytest.mark.mpi
def test_reduce_with_stiffening_under_mpirun_2_matches_serial(tmp_path):
    scene = tmp_path / "bar.toml"
    scene.write_text(f"""
[[bodies]]
name = "bar"
geometry = {{ box = [{L}, {B}, {B}] }}
material = {{ E = {E}, nu = {NU}, rho = {RHO} }}
mesh = {{ size = 0.025, order = 2 }}
reduction = {{ method = "craig-bampton", modes = 4, frame = "A", geometric_stiffening = true }}
[bodies.interfaces.A]
center = [-0.5, 0.0, 0.0]
select = {{ plane = {{ point = [-0.5, 0.0, 0.0], normal = [1.0, 0.0, 0.0] }} }}
[bodies.interfaces.B]
center = [0.5, 0.0, 0.0]
select = {{ plane = {{ point = [0.5, 0.0, 0.0], normal = [1.0, 0.0, 0.0] }} }}
coupling = "average"
""")
    roms = [read_rom(run_json("reduce", scene, "--body", "bar", "--build-dir", tmp_path / d, mpi=n)["rom"])
            for d, n in (("serial", 0), ("mpi", 2))]
    # Node numbering and the signs and pairing of degenerate modes differ between partitions;
    # the spectra of K + s K̂_G,c do not. Converged eigenpairs (SLEPc tolerance 1e-10).
    s = 0.1 * roms[0].K[0, 0] / np.abs(roms[0].geometric_stiffness["K_G"]).max()   # one scale: a case
    for c in range(len(roms[0].geometric_stiffness["cases"])):                    # near zero stays near zero
        spectra = [la.eigvalsh(rom.K + s * rom.geometric_stiffness["K_G"][c]) for rom in roms]
        assert np.abs(spectra[1] / spectra[0] - 1).max() < 1e-8, roms[0].geometric_stiffness["cases"][c]
