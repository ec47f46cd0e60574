"""Sensors of each kind against closed forms: the velocity and acceleration of a falling rod's
tip, the stress and the deflection of a cantilever under a tip load, and modal coordinates."""
import numpy as np
import pytest

from conftest import ROOT, run_json
from contracts.scene import load_scene, scene_from_dict
from ffrf.pipeline import body_roms, run_scene
from multibody.outputs import with_outputs

G, L = 9.81, 1.0
CANTILEVER = """
[scene]
t_end = 0.1
gravity = [0.0, 0.0, 0.0]
[solver]
dt = 1.0e-4
[accuracy]
estimate = false
[[bodies]]
name = "bar"
type = "flexible"
geometry = { box = [1.0, 0.04, 0.04] }
material = { E = 7.0e10, nu = 0.33, rho = 2700.0 }
mesh = { size = 0.01, order = 2 }
reduction = { method = "craig-bampton", modes = 16, frame = "root", rayleigh = [413.0, 0.0] }
points = { tip = [0.5, 0.0, 0.0] }
[bodies.interfaces.root]
center = [-0.5, 0.0, 0.0]
select = { plane = { point = [-0.5, 0.0, 0.0], normal = [1.0, 0.0, 0.0] } }
[[joints]]
type = "fixed"
bodies = ["ground", "bar.root"]
[[forces]]
type = "force"
at = "bar.tip"
value = [0.0, -100.0, 0.0]
[[sensors]]
name = "near_tip"
body = "bar"
point = [0.45, 0.0, 0.0]
[[sensors]]
name = "mid_top"
body = "bar"
point = [0.0, 0.02, 0.0]
kind = "stress"
"""


def _outputs(scene, build):
    run = run_scene(scene, build)
    return with_outputs(run.scene, body_roms(run.scene, build, build=False), run.history)


@pytest.mark.parametrize("planar", [False, True])
def test_velocity_and_acceleration_of_a_falling_rods_tip(tmp_path, planar):
    """Uniform rod pinned at one end, released from horizontal: the tip starts with acceleration
    α L = 3g/2 straight down and passes the bottom at ω L = √(3 g L) horizontally (energy). The
    acceleration is the velocity's central difference: O(dt²) of the jerk; the bottom is crossed
    between steps, the nearest step ≤ ω dt/2 = 2.7e-3 rad off (speed change O(angle²))."""
    s = load_scene(ROOT / "scenes" / "rigid_pendulum.toml")
    s.data["scene"].update(t_end=1.0, planar=planar)
    s.data["sensors"] += [{"name": "v", "body": "rod", "point": "tip", "kind": "velocity"},
                          {"name": "a", "body": "rod", "point": "tip", "kind": "acceleration"}]
    h = _outputs(scene_from_dict(s.data, s.base_dir), tmp_path)
    v, a = h.signals["v"].values, h.signals["a"].values
    assert h.signals["v"].unit == "m/s" and h.signals["a"].components == ["ax", "ay", "az"]
    assert np.allclose(a[0], [0.0, -1.5 * G, 0.0], atol=1e-3 * G), a[0]
    k = int(np.argmin(h.sensors["tip"][:, 1]))
    assert abs(np.linalg.norm(v[k]) - np.sqrt(3 * G * L)) < 1e-4 * np.sqrt(3 * G * L)
    assert abs(v[k, 1]) < 3e-3 * np.sqrt(3 * G * L)
    dx = np.gradient(h.sensors["tip"], h.t, axis=0)           # the velocity is the position's rate
    assert np.abs(dx[1:-1] - v[1:-1]).max() < 1e-4 * np.sqrt(3 * G * L)


def test_stress_and_deflection_of_a_cantilever_under_a_tip_load(tmp_path):
    """Aluminium cantilever 1 m x 40 mm x 40 mm, clamped at x = -0.5, P = 100 N down at the tip,
    critically damped in its first mode (Rayleigh α = 2ω₁) until static at 0.1 s. Euler–Bernoulli:
    σ_xx = M c / I at mid-span's top fibre (M = P L/2, c = 20 mm; not at the root, where the
    clamp's 3-D stress concentration departs from beam theory by Saint-Venant's principle) and w = P x²(3L − x)/(6EI) at
    x = 0.95 m from the root. Tolerances: shear adds (E/4κG)(h/L)² = 0.13 % to w; 16
    Craig–Bampton modes leave < 0.5 % of the static response; P2 at 10 mm gives the linear
    bending stress exactly but the nodal stress recovery near the surface ~1 %: 1 % for w, 2 % for σ."""
    scene = tmp_path / "cantilever.toml"
    scene.write_text(CANTILEVER)
    run_json("simulate", scene, "--out", tmp_path / "out", "--build-dir", tmp_path / "build", cwd=tmp_path)
    d = np.genfromtxt(tmp_path / "out" / "sensors.csv", delimiter=",", names=True)
    E, P, h = 7e10, 100.0, 0.04
    I = h ** 4 / 12
    x = 0.95
    w = P * x ** 2 * (3 * L - x) / (6 * E * I)
    assert abs(-d["near_tipdy"][-1] - w) < 0.01 * w, (d["near_tipdy"][-1], w)
    sigma = P * (L / 2) * (h / 2) / I
    assert abs(d["mid_topxx"][-1] - sigma) < 0.02 * sigma, (d["mid_topxx"][-1], sigma)  # top fibre: tension
    assert abs(d["mid_topvon_mises"][-1] - sigma) < 0.03 * sigma
    steps = len(d)
    assert abs(d["mid_topxx"][steps // 2] - d["mid_topxx"][-1]) < 1e-3 * sigma        # static by then


def test_modal_coordinates_and_refusals(tmp_path):
    s = load_scene(ROOT / "scenes" / "flexible_pendulum.toml")
    s.data["scene"]["t_end"] = 0.01
    s.data["accuracy"]["estimate"] = False
    s.data["sensors"].append({"name": "q", "body": "rod", "point": [0.0, 0.0, 0.0], "kind": "modes"})
    h = _outputs(scene_from_dict(s.data, s.base_dir), tmp_path)
    q = h.signals["q"]
    assert q.components == [f"q{k}" for k in range(8)]
    assert np.array_equal(q.values, h.bodies[0].q)
    rigid = load_scene(ROOT / "scenes" / "rigid_pendulum.toml")
    rigid.data["sensors"].append({"name": "s", "body": "rod", "point": [0.0, 0.0, 0.0], "kind": "stress"})
    with pytest.raises(Exception, match=r"sensors.s.kind = 'stress': body 'rod' has no stress modes"):
        _outputs(scene_from_dict(rigid.data, rigid.base_dir), tmp_path)


def test_a_point_on_a_beams_centreline_by_coordinates(tmp_path):
    """Coordinates on a beam's centreline give the named point's deflection exactly at a node
    (the end, the midpoint); a point off the centreline is refused naming it."""
    s = load_scene(ROOT / "scenes" / "spin_up_beam_stiffened.toml")
    s.data["scene"]["t_end"] = 1.0
    s.data["accuracy"]["estimate"] = False
    s.data["sensors"] += [{"name": "end_xyz", "body": "beam", "point": [10.0, 0.0, 0.0]},
                          {"name": "mid", "body": "beam", "point": "mid"},
                          {"name": "mid_xyz", "body": "beam", "point": [5.0, 0.0, 0.0]}]
    h = run_scene(scene_from_dict(s.data, s.base_dir), tmp_path).history
    assert np.abs(h.deflections["tip"]).max() > 0
    assert np.array_equal(h.deflections["tip"], h.deflections["end_xyz"])
    assert np.array_equal(h.deflections["mid"], h.deflections["mid_xyz"])
    s.data["sensors"].append({"name": "off", "body": "beam", "point": [5.0, 0.3, 0.0]})
    with pytest.raises(Exception, match=r"sensors.off.point = \[5.0, 0.3, 0.0\]: is not on the centreline"):
        run_scene(scene_from_dict(s.data, s.base_dir), tmp_path)


@pytest.mark.parametrize("planar, load, fibre", [(True, [0.0, -100.0, 0.0], [0.02, 0.0]),
                                                 (False, [0.0, -100.0, 0.0], [0.02, 0.0]),
                                                 (False, [0.0, 0.0, -100.0], [0.0, 0.02])])
def test_stress_at_a_beams_fibre_under_a_tip_load(tmp_path, planar, load, fibre):
    """The beam route's cantilever (1 m, 40 mm square, 10 elements, clamped), P = 100 N at the tip
    in −y or −z, critically damped to static: σ_xx = M c / I at mid-span's loaded-side top fibre
    (tension), from the section strains. 16 modes leave ~0.7 % of the mid-span curvature
    (truncation: the curvature of a tip load converges as the modes' count): 1.5 %."""
    data = {"scene": {"t_end": 0.1, "gravity": [0.0, 0.0, 0.0], "planar": planar}, "solver": {"dt": 1e-4},
            "accuracy": {"estimate": False},
            "bodies": [{"name": "bar", "type": "flexible", "model": "beam", "centerline": [[0, 0, 0], [1.0, 0, 0]],
                        "section": {"rectangle": [0.04, 0.04]}, "elements": 10,
                        "material": {"E": 7e10, "nu": 0.33, "rho": 2700.0}, "reference_conditions": "clamped",
                        "reduction": {"method": "modes", "modes": 16, "rayleigh": [413.0, 0.0]},
                        "points": {"tip": [1.0, 0.0, 0.0]}}],
            "joints": [{"type": "fixed", "bodies": ["ground", "bar.start"]}],
            "forces": [{"type": "force", "at": "bar.tip", "value": load}],
            "sensors": [{"name": "s", "body": "bar", "point": [0.5, 0.0, 0.0], "fibre": fibre, "kind": "stress"}]}
    h = _outputs(scene_from_dict(data), tmp_path)
    sigma = 100.0 * 0.5 * 0.02 / (0.04 ** 4 / 12)
    s = h.signals["s"]
    xx, vm = s.values[-1, s.components.index("xx")], s.values[-1, s.components.index("von_mises")]
    assert abs(xx - sigma) < 0.015 * sigma, (xx, sigma)
    assert abs(vm - sigma) < 0.015 * sigma
    data["sensors"][0]["fibre"] = [-f for f in fibre]                                 # the other side: compression
    h = _outputs(scene_from_dict(data), tmp_path)
    assert abs(h.signals["s"].values[-1, 0] + sigma) < 0.015 * sigma
