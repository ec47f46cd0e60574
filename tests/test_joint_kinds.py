"""The table of joint kinds (contracts/joint_kinds.py) and the universal (Cardan) joint it adds.

- The rows the table counts are the rows the kernels write: every kind, 3-D and planar,
  driven or not, holds Φ = 0 at its assembled initial state with a Jacobian of full row rank.
- A pendulum hung from a universal joint (ground axis x, body axis y) swings about each cardan
  axis with the compound-pendulum period T = 2π √((I_c + m l²)/(m g l)) of the moment of inertia
  about that axis, to 1e-3 (amplitude 0.05 rad: (1 + θ0²/16) = 1 + 1.6e-4; the step's period
  error (ωh)²/12 ≈ 2e-6).
- The cross carries a torque about the hanging axis: under T_z the body stays at rest (to the
  Newton tolerance), where on a spherical joint it spins up as θ = ½ (T/I_zz) t².
- Bad universal joints are one-line errors at scene load.
"""
import numpy as np
import pytest

from contracts.errors import InputError
from contracts.joint_kinds import KINDS, PLANAR, rows
from contracts.scene import scene_from_dict
from ffrf.pipeline import body_roms
from multibody.model import build_model
from multibody.simulate import simulate

M, L, G = 1.0, 0.5, 9.81                     # the bob: mass, pivot to centre of mass, gravity
I_C = np.diag([0.03, 0.08, 0.06])            # about its centre of mass (a physical tensor)


def bob(**kw):
    return {"name": "bob", "type": "rigid", "mass": M, "center_of_mass": [0.0, 0.0, 0.0], "inertia": I_C.tolist(),
            "position": [0.0, 0.0, -L], "points": {"pivot": [0.0, 0.0, L], "side": [0.1, 0.0, 0.0],
                                                     "tip": [0.0, 0.0, -L]}, **kw}


def hung(kind="universal", t_end=4.0, forces=(), **body):
    joint = {"type": kind, "bodies": ["ground", "bob.pivot"], "axis": [1.0, 0.0, 0.0]}
    if kind == "universal":
        joint["axis2"] = [0.0, 1.0, 0.0]
    return scene_from_dict({"scene": {"t_end": t_end, "gravity": [0.0, 0.0, -G]},
                            "solver": {"dt": 1e-3, "rho_inf": 0.9, "tol": 1e-12}, "bodies": [bob(**body)],
                            "joints": [joint], "forces": list(forces),
                            "sensors": [{"name": "tip", "body": "bob", "point": "tip"},
                                        {"name": "side", "body": "bob", "point": "side"}]})


def period(t, y):
    up = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    tc = t[up] - y[up] * (t[up + 1] - t[up]) / (y[up + 1] - y[up])
    return np.diff(tc).mean()


@pytest.mark.parametrize("axis, component, i", [([1.0, 0.0, 0.0], 1, 0), ([0.0, 1.0, 0.0], 0, 1)])
def test_the_pendulum_swings_about_each_cardan_axis_with_its_own_period(axis, component, i):
    scene = hung(rotation={"axis": axis, "angle": 0.05})
    h = simulate(scene, body_roms(scene))
    want = 2 * np.pi * np.sqrt((I_C[i, i] + M * L * L) / (M * G * L))
    assert period(h.t, h.sensors["tip"][:, component]) == pytest.approx(want, rel=1e-3)


def test_the_cross_carries_a_torque_about_the_hanging_axis():
    T = 0.5
    torque = [{"type": "torque", "at": "bob.pivot", "value": [0.0, 0.0, T]}]
    held = simulate(s := hung(t_end=1.0, forces=torque), body_roms(s))
    assert np.abs(held.sensors["side"] - held.sensors["side"][0]).max() < 1e-9
    free = simulate(s := hung("spherical", t_end=1.0, forces=torque), body_roms(s))
    side = free.sensors["side"]
    theta = np.unwrap(np.arctan2(side[:, 1], side[:, 0]))
    assert np.abs(theta - 0.5 * T / I_C[2, 2] * free.t**2).max() < 1e-5 * theta.max()


def _two_bodies(kind: str, planar: bool, driven: bool):
    rigid = {"type": "rigid", "mass": 1.0, "center_of_mass": [0.0, 0.0, 0.0],
             "inertia": [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]], "points": {"c": [0.0, 0.0, 0.0]}}
    joint = {"type": kind, "bodies": ["a.c", "b.c"], "axis": [0.0, 0.0, 1.0] if kind != "prismatic" or not planar
             else [1.0, 0.0, 0.0]}
    if KINDS[kind].axis2:
        joint["axis2"] = [1.0, 0.0, 0.0]
    if driven:
        joint["drive"] = {"speed": 1.0}
    return scene_from_dict({"scene": {"planar": planar, "t_end": 0.01}, "solver": {"dt": 1e-3},
                            "bodies": [{"name": "a", **rigid}, {"name": "b", "position": [0.0, 0.0, 0.0], **rigid}],
                            "joints": [{"type": "fixed", "bodies": ["ground", "a.c"]}, joint]})


@pytest.mark.parametrize("kind, planar, driven", [(k, p, d) for k in KINDS for p in (False, True) for d in (False, True)
                                                   if (not p or k in PLANAR) and (not d or KINDS[k].drivable)])
def test_the_rows_the_table_counts_are_the_rows_the_kernels_write(kind, planar, driven):
    scene = _two_bodies(kind, planar, driven)
    sys_ = build_model(scene, body_roms(scene)).system
    assert [j.n for j in sys_.joints] == [rows("fixed", planar, False), rows(kind, planar, driven)]
    phi, J = sys_.constraints(build_model(scene, body_roms(scene)).x0, 0.0)
    assert len(phi) == sys_.n_constraints and np.abs(phi).max() < 1e-14
    assert np.linalg.matrix_rank(J) == len(phi)


@pytest.mark.parametrize("joint, field", [
    ({"axis": [1.0, 0.0, 0.0]}, "axis2"),                                         # missing
    ({"axis": [1.0, 0.0, 0.0], "axis2": [1.0, 1.0, 0.0]}, "axis2"),               # not perpendicular
    ({"axis": [1.0, 0.0, 0.0], "axis2": [0.0, 1.0, 0.0], "drive": {"speed": 1.0}}, "drive"),
])
def test_bad_universal_joints_are_refused_at_load(joint, field):
    with pytest.raises(InputError, match=rf"joints\[0\]\.{field}"):
        scene_from_dict({"bodies": [bob()], "joints": [{"type": "universal", "bodies": ["ground", "bob.pivot"], **joint}]})
