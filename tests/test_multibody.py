"""The FFRF multibody solver against closed forms and conservation laws (issue 4)."""
import copy

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.special import ellipk

from conftest import run_ffrf
from contracts.errors import InputError
from contracts.rom import read_rom, rigid_rom
from contracts.scene import scene_from_dict
from multibody.explicit import accelerations
from contracts.errors import SimulationError
from multibody.model import build_model
from multibody.rotations import rotation_matrix
from multibody.simulate import simulate
from reduce import reduce_body

G = 9.81
L = 1.0
ALU = {"E": 7.0e10, "nu": 0.33, "rho": 2700.0}


def pendulum_scene(body, t_end=1.0, dt=1e-3, rho_inf=1.0, method="generalized-alpha"):
    return {"scene": {"t_end": t_end, "gravity": [0.0, -G, 0.0]},
            "solver": {"method": method, "dt": dt, "rho_inf": rho_inf},
            "bodies": [body],
            "joints": [{"type": "revolute", "bodies": ["ground", "rod.pin"], "axis": [0.0, 0.0, 1.0]}],
            "sensors": [{"name": "tip", "body": "rod", "point": [0.5, 0.0, 0.0]}]}


def flexible_rod(E=ALU["E"], modes=4):
    return {"name": "rod", "geometry": {"box": [L, 0.02, 0.02]}, "material": {**ALU, "E": E},
            "mesh": {"size": 0.02, "order": 2}, "position": [0.5, 0.0, 0.0],
            "reduction": {"method": "craig-bampton", "modes": modes, "frame": "pin"},
            "interfaces": {"pin": {"center": [-0.5, 0.0, 0.0],
                                   "select": {"plane": {"point": [-0.5, 0, 0], "normal": [1, 0, 0]}}}}}


def rigid_rod(mass_properties):
    mp = mass_properties
    return {"name": "rod", "type": "rigid", "mass": mp["mass"], "center_of_mass": list(mp["center_of_mass"]),
            "inertia": np.asarray(mp["inertia"]).tolist(), "position": [0.5, 0.0, 0.0],
            "points": {"pin": [-0.5, 0.0, 0.0]}}


@pytest.fixture(scope="module")
def roms(tmp_path_factory):
    d = tmp_path_factory.mktemp("roms")
    out = {}
    for key, E in (("soft", ALU["E"]), ("stiff", ALU["E"] * 1e6)):
        scene = scene_from_dict(pendulum_scene(flexible_rod(E)))
        out[key] = read_rom(reduce_body(scene, "rod", build_dir=d / key)["rom"])
    return out


def run(scene_dict, rom):
    scene = scene_from_dict(scene_dict)
    return simulate(scene, {"rod": rom})


# The uniform rod pinned at one end, released from horizontal (θ0 = 90°):
# T = 4 sqrt(I_O / (m g d)) K(sin²(θ0/2)), here with m = 1, I_O = L²/3, d = L/2.
EXACT_PERIOD = 4 * np.sqrt((L * L / 3) / (G * L / 2)) * ellipk(np.sin(np.pi / 4) ** 2)


def rigid_pendulum(**solver):
    """That rod as a rigid body (scene dict, ROM); `solver` overrides, t_end among them."""
    m, J = 1.0, np.diag([1e-4, L * L / 12, L * L / 12])
    body = rigid_rod({"mass": m, "center_of_mass": [0.0, 0.0, 0.0], "inertia": J})
    s = {**pendulum_scene(body, t_end=solver.pop("t_end", 2.1)), "bodies": [body]}
    s["solver"].update(solver)
    return s, rigid_rom("rod", m, [0, 0, 0], J)


def pendulum_period(h):
    """Twice the time between the tip's first two passes under the pin (linearly interpolated)."""
    x = h.sensors["tip"][:, 0]
    k = np.flatnonzero(np.diff(np.sign(x)) != 0)
    crossings = h.t[k] - x[k] * (h.t[k + 1] - h.t[k]) / (x[k + 1] - x[k])
    return 2 * (crossings[1] - crossings[0])


def test_rigid_pendulum_period_matches_elliptic_integral():
    # Generalised-α with ρ∞ = 1 is second order: at h = 1e-3 the period error is
    # ~(ω h)²/12 ~ 1e-6; the issue asks 1e-5.
    h = run(*rigid_pendulum())
    assert abs(pendulum_period(h) / EXACT_PERIOD - 1) < 1e-5
    assert h.constraint_residual.max() < 1e-10


@pytest.mark.parametrize("method", ["generalized-alpha", "explicit"])
def test_fixed_step_times_are_step_counts_times_dt(method):
    # A fixed-step run's times are k·dt to a rounding each, and it ends at t_end: summed step by
    # step, 21 000 steps of 1e-4 s drift by ~1e-13 s (the run would stop short of t_end).
    scene, rom = rigid_pendulum(t_end=2.1, dt=1e-4, method=method)
    h = run(scene, rom)
    k = np.arange(len(h.t))
    assert len(h.t) == 21001
    assert np.abs(h.t - k * 1e-4).max() <= 4 * np.finfo(float).eps * 2.1
    assert h.t[-1] == pytest.approx(2.1, rel=2 * np.finfo(float).eps, abs=0)


def test_flexible_pendulum_conserves_energy(roms):
    # No damping, ρ∞ = 1 (no numerical dissipation): kinetic + potential + elastic energy is
    # conserved up to the O(h²) oscillation of the trapezoidal-like scheme; at h = 2.5e-4 it
    # stays below 1e-6 of the energy exchanged (max |potential|).
    h = run(pendulum_scene(flexible_rod(), dt=2.5e-4), roms["soft"])
    E = h.energy["total"]
    scale = np.abs(h.energy["potential"]).max()
    assert np.abs(E - E[0]).max() < 1e-6 * scale
    assert h.energy["elastic"].max() > 0                   # the rod does deform
    assert h.constraint_residual.max() < 1e-10


def test_stiff_flexible_pendulum_moves_like_the_rigid_one(roms):
    # E × 1e6: deflections ~1e-6 of the soft rod's, so the motion is the rigid pendulum's with
    # the same mass properties to well below 1e-4 of the length. ρ∞ = 0.8 damps the 10^4 Hz
    # modes that h = 1e-3 cannot resolve.
    rom = roms["stiff"]
    mp = rom.mass_properties
    rigid = {**rigid_rod({**mp, "center_of_mass": np.asarray(mp["center_of_mass"]) + rom.frame["origin_in_geometry"]}),
             "position": [0.5, 0.0, 0.0]}
    flex = run(pendulum_scene(flexible_rod(ALU["E"] * 1e6), rho_inf=0.8), rom)
    ref = run({**pendulum_scene(rigid, rho_inf=0.8), "bodies": [rigid]},
              rigid_rom("rod", mp["mass"], rigid["center_of_mass"], mp["inertia"]))
    assert np.abs(flex.sensors["tip"] - ref.sensors["tip"]).max() < 1e-4 * L


def test_results_do_not_depend_on_the_orientation_of_the_scene(roms):
    # Rotate everything (gravity, placement, joint axis) by Q: the motion rotates with it.
    n = np.array([1.0, 2.0, -1.0]) / np.sqrt(6)
    Q = rotation_matrix(np.concatenate([[np.cos(0.4)], np.sin(0.4) * n]))     # 0.8 rad about n
    base = pendulum_scene(flexible_rod(), t_end=0.2)
    turned = copy.deepcopy(base)
    turned["scene"]["gravity"] = (Q @ base["scene"]["gravity"]).tolist()
    b = turned["bodies"][0]
    b["position"] = (Q @ np.array(b["position"])).tolist()
    b["rotation"] = {"axis": n.tolist(), "angle": 0.8}
    turned["joints"][0]["axis"] = Q[:, 2].tolist()
    h0 = run(base, roms["soft"])
    h1 = run(turned, roms["soft"])
    assert np.abs(h1.sensors["tip"] - h0.sensors["tip"] @ Q.T).max() < 1e-9 * L


def test_free_floating_flexible_body_conserves_momentum(tmp_path):
    # No joints, no gravity, initial spin and modal excitation: linear and angular momentum of
    # the exact motion are constant, which holds only if every quadratic velocity term
    # (centrifugal, Coriolis, gyroscopic) matches the mass matrix. The equations are
    # integrated far below the solver's own error (DOP853, rtol 1e-13) to test them alone.
    body = {"name": "bar", "geometry": {"box": [0.5, 0.04, 0.02]}, "material": ALU,
            "mesh": {"size": 0.02, "order": 2}, "reduction": {"method": "craig-bampton", "modes": 3, "frame": "end"},
            "interfaces": {"end": {"center": [-0.25, 0, 0], "select": {"plane": {"point": [-0.25, 0, 0],
                                                                                  "normal": [1, 0, 0]}}}},
            "position": [0.3, -0.2, 0.1], "velocity": [0.5, -0.1, 0.2], "angular_velocity": [3.0, 1.0, 20.0],
            "initial_modes": [2e-4, -1e-4, 5e-5], "initial_mode_rates": [0.05, 0.02, -0.03]}
    scene = scene_from_dict({"scene": {"gravity": [0, 0, 0]}, "bodies": [body]})
    rom = read_rom(reduce_body(scene, "bar", build_dir=tmp_path)["rom"])
    model = build_model(scene, {"bar": rom})
    sys_ = model.system
    n = sys_.n

    def rhs(t, y):
        return np.concatenate([y[n:], accelerations(sys_, y[:n], y[n:], t)[0]])

    sol = solve_ivp(rhs, (0.0, 0.02), np.concatenate([model.x0, model.xd0]), method="DOP853",
                    rtol=1e-13, atol=1e-15, dense_output=False, t_eval=np.linspace(0, 0.02, 21))
    assert sol.success
    LH = np.array([np.concatenate(sys_.momentum(y[:n], y[n:])) for y in sol.y.T])
    E = np.array([sum(sys_.energies(y[:n], y[n:])) for y in sol.y.T])
    assert np.abs(LH[:, :3] - LH[0, :3]).max() < 1e-9 * np.linalg.norm(LH[0, :3])
    assert np.abs(LH[:, 3:] - LH[0, 3:]).max() < 1e-9 * np.linalg.norm(LH[0, 3:])
    assert np.abs(E - E[0]).max() < 1e-9 * E[0]


# --- bad input -----------------------------------------------------------------------------------

def test_unknown_references_are_named(roms):
    for edit, field in ((lambda s: s["joints"][0].__setitem__("bodies", ["ground", "nosuch.pin"]), "joints[0].bodies"),
                        (lambda s: s["joints"][0].__setitem__("bodies", ["ground", "rod.nosuch"]), "joints[0].bodies"),
                        (lambda s: s["sensors"][0].__setitem__("body", "nosuch"), "sensors.tip.body"),
                        (lambda s: s["sensors"][0].__setitem__("point", [5.0, 0, 0]), "sensors.tip.point")):
        s = pendulum_scene(flexible_rod(), t_end=0.01)
        edit(s)
        with pytest.raises(InputError) as e:
            run(s, roms["soft"])
        assert e.value.field == field


def test_redundant_joints_are_named(roms):
    s = pendulum_scene(flexible_rod(), t_end=0.01)
    s["joints"].append(dict(s["joints"][0]))
    with pytest.raises(SimulationError, match=r"joint 'joint1' \(revolute\) is redundant"):
        run(s, roms["soft"])


def test_too_large_explicit_step_is_refused_naming_the_limit(roms):
    # RK4 is stable for h ω ≤ 2√2 on the imaginary axis; the pinned rod's highest frequency is
    # above its ROM's highest mode, so h = 1e-2 is far beyond. The limit refused must be honest:
    # a run just below it stays bounded (energy within 1e-3 of the energy exchanged).
    f_rom = roms["soft"].frequencies_hz.max()
    s = pendulum_scene(flexible_rod(), t_end=0.5, dt=1e-2, method="explicit")
    with pytest.raises(InputError, match=r"solver.dt = 0.01: must be <= ([0-9.e-]+) s for the explicit") as e:
        run(s, roms["soft"])
    limit = float(str(e.value).split("<= ")[1].split(" s")[0])
    assert limit < 2 * np.sqrt(2) / (2 * np.pi * f_rom)
    dt = 0.05 / np.ceil(0.05 / (0.95 * limit))           # at most 0.95 x the limit, dividing t_end
    h = run(pendulum_scene(flexible_rod(), t_end=0.05, dt=dt, method="explicit"), roms["soft"])
    E = h.energy["total"]
    assert np.abs(E - E[0]).max() < 1e-3 * np.abs(h.energy["potential"]).max()


def test_initial_modes_beyond_small_deflection_are_named_before_any_step(roms):
    # q0 = 10 on the first mode deflects the 1 m rod by metres (mass-normalised modes of a
    # 1.08 kg rod are ~1 m per unit q): refused at t = 0 naming initial_modes, not after a
    # failing Newton iteration.
    s = pendulum_scene({**flexible_rod(), "initial_modes": [10.0, 0.0, 0.0, 0.0]}, t_end=0.01)
    with pytest.raises(SimulationError, match=r"reached .* at t = 0 s.*cause: bodies\.rod\.initial_modes"):
        run(s, roms["soft"])


@pytest.mark.parametrize("velocity, omega, said", [
    ([0.0, 1.0, 0.0], 2.0, ""),
    ([0.0, 0.0, 0.0], 0.5, "'rod': angular velocity 2 -> 0.5 rad/s;"),
    ([0.0, -1.0, 0.0], -1.0, "'rod': velocity 1 -> 0.5 m/s, angular velocity 2 -> 1 rad/s;"),   # v = −0.5
])
def test_initial_velocities_the_joints_do_not_allow_are_changed_and_said(velocity, omega, said):
    # ω = 2 rad/s about z for the rod pinned 0.5 m from its centre: v = ω × r = (0, 1, 0) m/s is
    # what the pin allows, kept as given (energy ½ I_O ω² = ½ (1/3) 4 = 2/3 J); v = 0 is not,
    # and the mass-smallest change (½ m v² + ½ I_c (ω − 2)² least with v = ω r) gives ω = 0.5:
    # a fourth of it, which the run says instead of starting at it silently (the velocity, given
    # as 0, is one the pin sets: not listed).
    import io

    from contracts.progress import Progress
    scene, rom = rigid_pendulum(t_end=0.01)
    scene["bodies"][0].update(angular_velocity=[0.0, 0.0, 2.0], velocity=velocity)
    stream = io.StringIO()
    h = simulate(scene_from_dict(scene), {"rod": rom}, Progress(enabled=False, stream=stream))
    assert h.energy["kinetic"][0] == pytest.approx(0.5 * (1 / 3) * omega ** 2, rel=1e-12)
    assert (said in stream.getvalue() and stream.getvalue().count("\n") == 1) if said else stream.getvalue() == ""


RIGID_BAR = """
[[bodies]]
name = "bar"
type = "rigid"
mass = 1.0
center_of_mass = [0.0, 0.0, 0.0]
inertia = [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]
"""


@pytest.mark.parametrize("edit, field", [
    ("dt = 2.0", "solver.dt"), ("dt = 0.0", "solver.dt"), ("dt = -1e-3", "solver.dt"),
])
def test_bad_steps_via_cli(tmp_path, edit, field):
    scene = tmp_path / "s.toml"
    scene.write_text(f"[scene]\nt_end = 1.0\n[solver]\n{edit}\n" + RIGID_BAR)
    p = run_ffrf("simulate", scene, "--out", tmp_path / "out", "--quiet", cwd=tmp_path)
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and field in p.stderr
    assert not (tmp_path / "out").exists()


def test_zero_joint_axis_via_cli(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(RIGID_BAR + """
[[joints]]
type = "revolute"
bodies = ["ground", "bar"]
axis = [0.0, 0.0, 0.0]
""")
    p = run_ffrf("simulate", scene, "--out", tmp_path / "out", "--quiet", cwd=tmp_path)
    assert p.returncode == 2 and "axis" in p.stderr and "nonzero" in p.stderr
    assert not (tmp_path / "out").exists()
