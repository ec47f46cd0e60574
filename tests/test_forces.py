"""Applied loads: spring–damper, torque and point force, against closed forms and the full FE
static solution."""
import numpy as np
import scipy.sparse.linalg as spla

from ffrf.pipeline import body_roms
from contracts.scene import scene_from_dict
from multibody.simulate import simulate
from preprocess import read_fe_body
from reduce.coupling import COMPONENTS, build_transform

UNIT = [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]


def rigid(name, mass=1.0, inertia=UNIT, **kw):
    return {"name": name, "type": "rigid", "mass": mass, "center_of_mass": [0.0, 0.0, 0.0], "inertia": inertia,
            "points": {"c": [0.0, 0.0, 0.0]}, **kw}


def test_spring_mass_period_and_energy():
    # m ẍ + k x = 0 on a prismatic guide: T = 2π sqrt(m/k). The trapezoidal rule (ρ∞ = 1)
    # keeps the energy of a linear oscillator exactly and has a period error (ω h)²/12 = 3e-5.
    m, k = 2.0, 800.0
    scene = scene_from_dict({
        "scene": {"t_end": 1.0, "gravity": [0, 0, 0]}, "solver": {"dt": 1e-3, "rho_inf": 1.0},
        "bodies": [rigid("mass", m, position=[0.1, 0, 0])],
        "joints": [{"type": "prismatic", "bodies": ["ground", "mass.c"], "axis": [1, 0, 0]}],
        "forces": [{"type": "spring-damper", "bodies": ["ground", "mass.c"], "stiffness": k, "length": 0.0,
                    "anchor": [0, 0, 0]}],
        "sensors": [{"name": "c", "body": "mass", "point": "c"}]})
    h = simulate(scene, body_roms(scene))
    x = h.sensors["c"][:, 0]
    i = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    up = h.t[i] - x[i] * (h.t[i + 1] - h.t[i]) / (x[i + 1] - x[i])
    assert abs(np.diff(up).mean() / (2 * np.pi * np.sqrt(m / k)) - 1) < 1e-4
    E = h.energy["total"]
    assert np.abs(E - E[0]).max() < 1e-12 * E[0]


def test_torque_spins_a_body_up_uniformly():
    # θ = ½ (T/J) t² about the revolute axis. θ is quadratic in t but the Euler parameters
    # (cos θ/2, sin θ/2) are not, so the scheme's O(h²) error remains: ~(θ̇ h)²/12 ≈ 3e-7 of θ.
    J, T = 0.5, 2.0
    scene = scene_from_dict({
        "scene": {"t_end": 0.5, "gravity": [0, 0, 0]}, "solver": {"dt": 1e-3, "rho_inf": 1.0},
        "bodies": [rigid("disk", inertia=[[1.0, 0, 0], [0, 1.0, 0], [0, 0, J]], points={"c": [0, 0, 0], "rim": [1, 0, 0]})],
        "joints": [{"type": "revolute", "bodies": ["ground", "disk.c"], "axis": [0, 0, 1]}],
        "forces": [{"type": "torque", "at": "disk.c", "value": [0, 0, T]}],
        "sensors": [{"name": "rim", "body": "disk", "point": "rim"}]})
    h = simulate(scene, body_roms(scene))
    theta = np.unwrap(np.arctan2(h.sensors["rim"][:, 1], h.sensors["rim"][:, 0]))
    assert np.abs(theta - 0.5 * T / J * h.t**2).max() < 1e-6 * theta.max()


def test_tip_force_on_a_damped_cantilever_settles_at_the_fe_static_deflection(tmp_path):
    # Craig–Bampton with the tip as an interface holds the exact static mode of a tip load,
    # so the damped motion settles at the full FE solution; ζ = 1 lets it settle in ~5 periods.
    face = lambda x: {"center": [x, 0, 0], "select": {"plane": {"point": [x, 0, 0], "normal": [1, 0, 0]}}}  # noqa: E731
    F = np.array([0.0, -20.0, 5.0])
    scene = scene_from_dict({
        "scene": {"t_end": 0.6, "gravity": [0, 0, 0]}, "solver": {"dt": 1e-3, "rho_inf": 0.8},
        "bodies": [{"name": "bar", "geometry": {"box": [1.0, 0.02, 0.02]},
                    "material": {"E": 7e10, "nu": 0.33, "rho": 2700.0}, "mesh": {"size": 0.02, "order": 2},
                    "reduction": {"method": "craig-bampton", "modes": 2, "frame": "root", "damping_ratio": 1.0},
                    "interfaces": {"root": face(-0.5), "tip": face(0.5)}}],
        "joints": [{"type": "fixed", "bodies": ["ground", "bar.root"], "axis": [0, 0, 1]}],
        "forces": [{"type": "force", "at": "bar.tip", "value": F.tolist()}],
        "sensors": [{"name": "tip", "body": "bar", "point": "tip"}]})
    roms = body_roms(scene, tmp_path)
    h = simulate(scene, roms)
    [fe_path] = tmp_path.glob("bar-*.fe.h5")
    fe = read_fe_body(fe_path)
    tr = build_transform(fe.nodes, fe.interfaces, fe.nodal_masses, {"root": list(COMPONENTS)})
    Kt = (tr.T.T @ fe.K @ tr.T).tocsc()
    f = np.zeros(Kt.shape[0])
    f[tr.master_cols["tip"][:3]] = F
    u = spla.spsolve(Kt, f)[tr.master_cols["tip"][:3]]          # the tip master's displacement
    got = h.sensors["tip"][-1] - np.array([0.5, 0.0, 0.0])
    assert np.abs(got - u).max() < 1e-6 * np.abs(u).max()
