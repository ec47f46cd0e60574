"""ffrf.results.load reads a results folder as named arrays, and refuses one that is not whole."""
import numpy as np
import pytest

from conftest import ROOT, run_json
from contracts.errors import InputError
from ffrf.results import load

COROTATIONAL_PEAK_M = 0.5745       # the spin-up beam's peak tip deflection, Ω_s = 6 rad/s, from the
                                   # nonlinear corotational beam (tests/reference/, bench/RESULTS.md)


def test_the_spin_up_beams_peak_deflection_in_three_lines(tmp_path):
    """The README's number: the stiffened FFRF beam peaks within 0.34 % of the corotational beam."""
    run_json("simulate", ROOT / "scenes" / "spin_up_beam_stiffened.toml", "--out", tmp_path / "out",
             "--build-dir", tmp_path / "build", cwd=tmp_path)
    r = load(tmp_path / "out")
    peak = np.linalg.norm(r.deflections["tip"], axis=1).max()
    assert abs(peak - COROTATIONAL_PEAK_M) < 0.005 * COROTATIONAL_PEAK_M, peak
    assert r.t[-1] == pytest.approx(20.0) and r.reactions["joint0"]["on"] == "beam"
    assert set(r.multipliers) == {"joint0.0", "joint0.1", "joint0.2"}
    # the hub's drive spins the beam up: its work is the energy gained, but for the geometric
    # stiffness's energy, which the energies leave out (0.16 % of it here)
    P = r.drive_power["joint0"]
    assert np.trapz(P, r.t) == pytest.approx(r.energy["total"][-1] - r.energy["total"][0], rel=5e-3)
    assert r.estimates["tip"]["total_m"] > 0 and r.manifest["scene"].endswith("spin_up_beam_stiffened.toml")


def test_a_folder_changed_after_the_run_is_refused(tmp_path):
    scene = tmp_path / "p.toml"
    scene.write_text((ROOT / "scenes" / "rigid_pendulum.toml").read_text().replace("t_end = 2.0", "t_end = 0.1")
                     + '\n[[sensors]]\nname = "v"\nbody = "rod"\npoint = "tip"\nkind = "velocity"\n')
    run_json("simulate", scene, "--out", tmp_path / "out", "--build-dir", tmp_path / "build", cwd=tmp_path)
    r = load(tmp_path / "out")
    assert r.signals["v"].unit == "m/s" and r.signals["v"]["vy"].shape == r.t.shape
    (tmp_path / "out" / "sensors.csv").write_text("t\n0\n")
    with pytest.raises(InputError, match="sensors.csv SHA-256"):
        load(tmp_path / "out")
    with pytest.raises(InputError, match="no manifest.json"):
        load(tmp_path)
