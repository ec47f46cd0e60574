"""Joint reactions and drive power (multibody/reactions.py) against closed forms and a work
balance, in 3-D and planar scenes, and as `ffrf simulate` writes them."""
import h5py
import numpy as np
import pytest

from conftest import ROOT, run_json
from contracts.scene import load_scene
from ffrf.pipeline import body_roms, run_scene
from multibody.outputs import with_outputs
from multibody.results import drive_work

G = 9.81


def _pendulum(planar=False, t_end=1.0, drive=None):
    s = load_scene(ROOT / "scenes" / "rigid_pendulum.toml")
    s.data["scene"]["t_end"] = t_end
    s.data["scene"]["planar"] = planar
    if drive is not None:
        s.data["joints"][0]["drive"] = drive
    return s


def _reactions(scene, tmp_path):
    run = run_scene(scene, tmp_path)
    return with_outputs(run.scene, body_roms(run.scene, tmp_path, build=False), run.history)


@pytest.mark.parametrize("planar", [False, True])
def test_pin_reaction_of_a_falling_rod(tmp_path, planar):
    """A uniform rod (m = 1 kg, L = 1 m) pinned at one end, released from horizontal: at release
    the pin carries m g / 4 (α = 3g/2L, a_cm = 3g/4 downwards); at the bottom m (g + ω² L/2) with
    ω² = 3g/L from energy, 2.5 m g, and no horizontal force (no angular acceleration there). The
    bottom is crossed between steps: the nearest step is at most ω dt / 2 = 2.7e-3 rad off, which
    changes the force by O(angle²) ≈ 1e-5 of it."""
    h = _reactions(_pendulum(planar), tmp_path)
    F = h.reactions["joint0"]["force"]
    assert h.reactions["joint0"]["on"] == "rod"
    assert abs(F[0, 1] - G / 4) < 1e-6 * G and abs(F[0, 0]) < 1e-6 * G
    tip = h.sensors["tip"]
    k = int(np.argmin(tip[:, 1]))                       # the step nearest the bottom
    assert 0 < k < len(h.t) - 1
    assert abs(F[k, 1] - 2.5 * G) < 1e-4 * 2.5 * G, F[k]
    assert abs(F[k, 0]) < 3e-3 * 2.5 * G                # ~ the tangential force at 2.7e-3 rad: (3/4) m g φ
    assert np.abs(h.reactions["joint0"]["torque"]).max() < 1e-9   # a revolute joint about its axis: none


def test_the_work_of_a_drive_balances_the_energy(tmp_path):
    """A rigid rod driven at 2 rad/s about its pin, under gravity: the drive's work W(t) = ∫ λᵀΦ_t
    dt is the change of kinetic + potential energy, to the method's second order: the residual
    falls 4x (3 to 5) when dt halves, and is below 1e-6 of the energy exchanged at dt 1e-3.
    (At ρ∞ = 1 the velocity projection's impulse, not in λ, makes it first order.)"""
    residual = []
    for dt in (1e-3, 5e-4):
        s = _pendulum(drive={"speed": 2.0})
        s.data["solver"].update(rho_inf=0.9, dt=dt)
        h = _reactions(s, tmp_path)
        W = drive_work(h.t, h.drive_power)
        E = h.energy["total"] - h.energy["total"][0]
        assert np.abs(W).max() > 1.0                       # the drive lifts the rod: work is done
        residual.append(np.abs(E - W).max() / np.abs(E).max())
        torque = h.reactions["joint0"]["torque"][:, 2]      # P = τ ω for a drive at constant speed
        assert np.allclose(h.drive_power["joint0"], 2.0 * torque, rtol=1e-6, atol=1e-9 * np.abs(torque).max())
    assert residual[0] < 1e-6 and 3 < residual[0] / residual[1] < 5, residual


def test_simulate_writes_named_reactions_and_multipliers(tmp_path):
    scene = tmp_path / "sc.toml"
    scene.write_text((ROOT / "scenes" / "slider_crank.toml").read_text().replace("t_end = 0.1", "t_end = 0.002")
                     + "\n[accuracy]\nestimate = false\n")
    s = run_json("simulate", scene, "--out", tmp_path / "out", "--build-dir", tmp_path / "build", cwd=tmp_path)
    assert "reactions.png" in s["outputs"]
    with h5py.File(tmp_path / "out" / "results.h5", "r") as f:
        names = [n.decode() for n in f["multiplier_names"][()]]
        assert len(names) == f["multipliers"].shape[1] and names[0] == "joint0.0"
        assert list(f["reactions"]) == ["joint0", "joint1", "joint2", "joint3"]
        assert f["reactions/joint1"].attrs["on"] == "rod" and f["reactions/joint1/force"].shape == (201, 3)
        P, lam = f["drive_power/joint0"][()], f["multipliers"][()]
    # the crank turns at 150 rad/s against the rod: the drive works, and its power is its torque's
    assert np.abs(P).max() > 0 and np.isfinite(lam).all()
