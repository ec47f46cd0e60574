"""`ffrf study`: the grid, the error measures, the cost columns, bad input and a given reference.

Scenes are the rigid pendulum (no FE code: each run is a fraction of a second) and a coarse
flexible pendulum (one FE model, two ROMs) for the preprocess/reduce stages.
"""
import csv
import json
import math

import numpy as np
import pytest
from scipy.special import ellipj, ellipk

from conftest import ROOT, run_ffrf
from contracts.errors import InputError
from contracts.scene import read_scene_file
from ffrf.study import expand_grid, parse_vary, pareto_mask, sensor_error

RIGID = ROOT / "scenes" / "rigid_pendulum.toml"
T_END = 1.0
DTS = (4e-3, 2e-3, 1e-3)


def _rigid_scene(tmp_path):
    """The rigid pendulum over the first second (half a period: the tip sweeps through the bottom)."""
    text = RIGID.read_text().replace("t_end = 2.0", f"t_end = {T_END}")
    assert f"t_end = {T_END}" in text
    path = tmp_path / "pendulum.toml"
    path.write_text(text)
    return path


def _read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _study(*args):
    p = run_ffrf("study", *args, "--json", "--quiet", timeout=300)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


def _pendulum_csv(path, t):
    """Exact tip track of the pendulum of scenes/rigid_pendulum.toml released from horizontal:
    θ(t) = 2 arcsin(k sn(K(k) − ω0 t | k²)), k = sin(θ0/2), θ0 = π/2 from the downward vertical,
    ω0² = m g d / I_pivot = 9.81 · 0.5 / (1/12 + 1/4) (uniform 1 m rod of 1 kg, pivot at one end);
    tip = L (sin θ, −cos θ, 0) with L = 1 m, the pivot at the origin."""
    k = math.sin(math.pi / 4)
    w0 = math.sqrt(9.81 * 0.5 / (1 / 12 + 0.25))
    sn = ellipj(ellipk(k * k) - w0 * t, k * k)[0]
    th = 2 * np.arcsin(k * sn)
    np.savetxt(path, np.column_stack([t, np.sin(th), -np.cos(th), np.zeros_like(t)]), fmt="%.17g",
               delimiter=",", header="t,tip.x,tip.y,tip.z", comments="")
    return path


# ---------------------------------------------------------------- functions

def test_parse_vary_values_and_lists():
    assert parse_vary("solver.dt=1e-3,1e-4").values == (1e-3, 1e-4)
    assert parse_vary("modes=2, 4").values == (2, 4)
    assert parse_vary("bodies.rod.rotation.axis=[0, 0, 1],[1,0,0]").values == ([0, 0, 1], [1, 0, 0])
    assert parse_vary("solver.method=explicit,generalized-alpha").values == ("explicit", "generalized-alpha")
    for bad in ("solver.dt", "solver.dt=", "=1,2", "solver..dt=1", "solver.dt=1,,2", "solver.dt=1,1"):
        with pytest.raises(InputError):
            parse_vary(bad)


def test_grid_sets_the_fields_and_modes_means_every_flexible_body():
    raw = read_scene_file(ROOT / "scenes" / "slider_crank.toml")
    knobs = [parse_vary("modes=2,6"), parse_vary("bodies.rod.mesh.size=0.008,0.004"), parse_vary("solver.dt=1e-4")]
    points = expand_grid(raw, knobs, ROOT / "scenes")
    assert len(points) == 4                                     # the product of the lists
    got = [(p.scene.body("rod")["reduction"]["modes"], p.scene.body("rod")["mesh"]["size"],
            p.scene.data["solver"]["dt"]) for p in points]
    assert got == [(2, 0.008, 1e-4), (2, 0.004, 1e-4), (6, 0.008, 1e-4), (6, 0.004, 1e-4)]
    for p in points:                                            # rigid bodies are left alone
        assert "reduction" not in p.scene.body("crank") and "reduction" not in p.scene.body("slider")
    assert raw["bodies"][1]["reduction"]["modes"] == 4          # the scene as read is not changed


def test_sensor_error_measures():
    # a constant offset c is the error at every time: max = rms = final = c; a linear track is
    # interpolated exactly, so a coarser run of the same line has zero error
    t_ref = np.linspace(0.0, 2.0, 201)
    line = lambda t: np.column_stack([t, 2 * t, -t])  # noqa: E731
    t = np.linspace(0.0, 2.0, 21)
    e = sensor_error(t_ref, line(t_ref), t, line(t) + [0.0, 3e-3, 4e-3])
    assert e["max_err_m"] == pytest.approx(5e-3, rel=1e-12)
    assert e["rms_err_m"] == pytest.approx(5e-3, rel=1e-12)
    assert e["final_err_m"] == pytest.approx(5e-3, rel=1e-12)
    assert e["excursion_m"] == pytest.approx(2 * math.sqrt(6), rel=1e-12)
    assert e["max_err_rel"] == pytest.approx(5e-3 / (2 * math.sqrt(6)), rel=1e-12)
    assert sensor_error(t_ref, line(t_ref), t, line(t))["max_err_m"] < 1e-15
    # a sine error e(t) = a |sin(πt)| over whole periods: RMS = a/√2 (on the samples of the coarser grid)
    a = 1e-3
    run = line(t) + np.column_stack([a * np.sin(np.pi * t), 0 * t, 0 * t])
    e = sensor_error(t_ref, line(t_ref), t, run)
    assert e["rms_err_m"] == pytest.approx(a * math.sqrt(np.mean(np.sin(np.pi * t) ** 2)), rel=1e-12)
    assert e["max_err_m"] == pytest.approx(a * np.abs(np.sin(np.pi * t)).max(), rel=1e-12)


def test_pareto_mask():
    cost = [1.0, 2.0, 3.0, 2.5, 4.0, math.nan]
    err = [1e-2, 1e-3, 1e-4, 1e-2, 1e-4, 1e-9]
    # 3: as costly as 1 and no better than 0; 4: costlier than 2 at the same error; 5 failed
    assert pareto_mask(cost, err).tolist() == [True, True, True, False, False, False]


# ---------------------------------------------------------------- the command

def test_dt_study_converges_at_second_order(tmp_path):
    """Generalised-α is second order in positions (Arnold & Brüls 2007). Against the finest run
    (dt_f) the measured error of a run is e(dt) − e(dt_f) ≈ C (dt² − dt_f²) to leading order,
    so one halving of dt divides it by ((2 dt)² − dt_f²) / (dt² − dt_f²) (4.05 and 4.2 here,
    dt_f = dt_min / 4). The next term of the local error is O(dt³) relative to the leading one
    by ω dt ≤ 0.016 (ω = √(1.5 g) = 3.8 rad/s at dt = 4e-3), and the error's sampling at the
    coarser grid shifts the max by at most one step of a smooth curve, so 10 % is ample; a
    first-order method (ratio 2) or a third-order one (8) fails it."""
    scene = _rigid_scene(tmp_path)
    dt_f = DTS[-1] / 4
    out = tmp_path / "study"
    s = _study(scene, "--vary", "solver.dt=" + ",".join(map(str, DTS + (dt_f,))), "--out", out)
    rows = _read(out / "study.csv")
    assert s["runs"] == len(rows) == 4 and s["failed"] == 0
    assert [float(r["solver.dt"]) for r in rows] == list(DTS) + [dt_f]
    finest = rows[-1]
    for key in ("max_err_m", "rms_err_m", "final_err_m", "max_err_rel", "rms_err_rel", "final_err_rel"):
        assert float(finest[key]) == 0.0                          # the reference against itself
        err = [float(r[key]) for r in rows[:-1]]
        for (h, a), b in zip(zip(DTS, err), err[1:]):
            expected = ((h * h) - dt_f ** 2) / ((h / 2) ** 2 - dt_f ** 2)
            assert a / b == pytest.approx(expected, rel=0.10), (key, h, a / b)
    for r in rows:
        assert r["status"] == "ok" and int(r["steps"]) == round(T_END / float(r["solver.dt"]))
        assert float(r["preprocess_s"]) == 0.0 and float(r["reduce_s"]) == 0.0    # rigid: no FE code
        assert float(r["simulate_s"]) > 0 and float(r["peak_rss_mb"]) > 10
        assert float(r["total_s"]) == pytest.approx(float(r["simulate_s"]), rel=1e-5)
    # the flags follow the definition: no other run as cheap and as accurate, and better in one
    # (the reference is not a point of the front)
    flags = [r["pareto"] == "yes" for r in rows]
    assert [r["reference"] for r in rows] == ["", "", "", "yes"] and not flags[-1]
    assert flags == pareto_mask([float(r["total_s"]) for r in rows],
                                [float(r["max_err_rel"]) if r["reference"] != "yes" else math.nan for r in rows]).tolist()
    assert s["target"] is None
    md = (out / "study.md").read_text()
    assert all(f"\n| {r['run']} | {r['solver.dt']} | ok |" in md for r in rows)
    assert "\n| solver.dt | 0.004 | 0 |" in md and "\n| solver.dt | 0.00025 | 3 |" in md    # the knob on its own
    assert (out / "pareto.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert s["reference"].startswith("finest grid point: run 3")


def test_given_reference_csv_is_used(tmp_path):
    """Against the exact (elliptic-function) solution the errors have no reference bias: one
    halving of dt divides them by 4 (same tolerance argument as above), and none is zero."""
    scene = _rigid_scene(tmp_path)
    ref = _pendulum_csv(tmp_path / "exact.csv", np.arange(4001) * (T_END / 4000))   # the runs' times are on it
    out = tmp_path / "study"
    s = _study(scene, "--vary", "solver.dt=" + ",".join(map(str, DTS)), "--reference", ref, "--out", out,
               "--target", "0.5")
    rows = _read(out / "study.csv")
    err = [float(r["max_err_m"]) for r in rows]
    assert all(e > 0 for e in err)
    # every run meets 0.5 of the excursion (a rigid body: no deflection): the cheapest is named
    assert all(float(r["max_err_rel"]) < 0.5 for r in rows)
    assert s["target"] == {"target": 0.5, "run": min(range(len(rows)), key=lambda i: float(rows[i]["total_s"]))}
    for a, b in zip(err, err[1:]):
        assert a / b == pytest.approx(4.0, rel=0.10)
    # relative to the reference's excursion: the largest distance of the exact tip from its start
    assert float(rows[0]["max_err_m"]) / float(rows[0]["max_err_rel"]) == pytest.approx(
        np.max(np.linalg.norm(np.loadtxt(ref, delimiter=",", skiprows=1)[:, 1:] - [1.0, 0.0, 0.0], axis=1)), rel=1e-9)
    assert s["reference"] == f"file {ref}"


def test_failed_run_is_a_row_with_its_diagnosis(tmp_path):
    """Two Newton iterations per step cannot meet the tolerance at dt 1e-2 s (at 2e-3 s they do:
    Newton stops on its contraction estimate): that run fails, the study does not."""
    scene = _rigid_scene(tmp_path)
    ref = _pendulum_csv(tmp_path / "exact.csv", np.arange(4001) * (T_END / 4000))
    out = tmp_path / "study"
    s = _study(scene, "--vary", "solver.max_iterations=2,20", "--vary", "solver.dt=1e-2", "--reference", ref,
               "--out", out)
    rows = _read(out / "study.csv")
    assert s["failed"] == 1
    assert rows[0]["status"] == "failed" and "Newton did not converge" in rows[0]["diagnosis"]
    assert rows[0]["max_err_m"] == "" and rows[0]["total_s"] == ""
    assert rows[1]["status"] == "ok" and float(rows[1]["max_err_m"]) > 0
    assert "Newton did not converge" in (out / "study.md").read_text()
    assert (out / "pareto.png").is_file()


def test_flexible_study_charges_fe_and_rom_to_each_run(tmp_path):
    """A coarse flexible pendulum, 2 and 4 modes: one FE model (both runs pay it in full, the
    same number), two ROMs; the run with the most modes is the reference."""
    text = (ROOT / "scenes" / "flexible_pendulum.toml").read_text().replace("t_end = 1.0", "t_end = 0.05") \
        .replace("size = 0.01", "size = 0.04").replace("mesh_size = 0.005", "mesh_size = 0.02")
    scene = tmp_path / "flex.toml"
    scene.write_text(text)
    out = tmp_path / "study"
    s = _study(scene, "--vary", "modes=2,4", "--out", out)
    rows = _read(out / "study.csv")
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert rows[0]["preprocess_s"] == rows[1]["preprocess_s"] and float(rows[0]["preprocess_s"]) > 0
    assert rows[0]["reduce_s"] != rows[1]["reduce_s"] and min(float(r["reduce_s"]) for r in rows) > 0
    for r in rows:
        parts = sum(float(r[k]) for k in ("preprocess_s", "reduce_s", "simulate_s"))
        assert float(r["total_s"]) == pytest.approx(parts, rel=1e-5)
    assert float(rows[1]["max_err_m"]) == 0.0 and float(rows[0]["max_err_m"]) > 0
    assert len(list((out / "build").glob("rod-*.fe.h5"))) == 1
    assert len(list((out / "build").glob("rod-*.rom.h5"))) == 2
    assert s["rows"][1]["settings"] == {"modes": 4}


def test_beam_study_has_no_preprocess_stage(tmp_path):
    """The seed's beam route builds its ROM without a mesh: preprocess_s is 0, reduce_s is not,
    and a coarser element count differs from the finest (8 elements) while the finest is 0."""
    text = (ROOT / "scenes" / "slider_crank_beam.toml").read_text().replace("t_end = 0.1", "t_end = 0.005")
    scene = tmp_path / "beam.toml"
    scene.write_text(text)
    out = tmp_path / "study"
    _study(scene, "--vary", "bodies.rod.elements=4,8", "--out", out)
    rows = _read(out / "study.csv")
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert all(float(r["preprocess_s"]) == 0.0 and float(r["reduce_s"]) > 0 for r in rows)
    assert float(rows[1]["max_err_m"]) == 0.0 and float(rows[0]["max_err_m"]) > 0
    assert len(list((out / "build").glob("rod-*.rom.h5"))) == 2 and not list((out / "build").glob("*.fe.h5"))


def test_study_estimates_beside_measured_errors(tmp_path):
    """`--estimate`: each run's own estimate beside its measured error. In a dt study of the beam
    slider-crank the measured error is against the finest step, h/4 and h/2 of the two coarser
    runs, so at second order it is 15/16 and 3/4 of the error against the converged step that the
    time-step estimate estimates: their ratio lies in [1/3, 3] (the effectivity band), near 16/15
    and 4/3. The columns are in study.csv and study.md."""
    text = (ROOT / "scenes" / "slider_crank_beam.toml").read_text().replace("t_end = 0.1", "t_end = 0.02")
    scene = tmp_path / "beam.toml"
    scene.write_text(text)
    out = tmp_path / "study"
    _study(scene, "--vary", "solver.dt=4e-5,2e-5,1e-5", "--estimate", "--out", out)
    rows = _read(out / "study.csv")
    assert [r["status"] for r in rows] == ["ok"] * 3 and all(r["diagnosis"] == "" for r in rows)
    for r in rows[:2]:
        ratio = float(r["est_time_step_rel"]) / float(r["max_defl_err_rel"])
        assert 1 / 3 <= ratio <= 3
        assert float(r["est_over_true"]) == pytest.approx(float(r["est_total_rel"]) / float(r["max_defl_err_rel"]),
                                                         rel=1e-5)
        assert all(math.isfinite(float(r[f"est_{k}_rel"])) for k in ("modes", "mesh", "model_form"))
    assert "est_total_rel" in (out / "study.md").read_text()


@pytest.mark.parametrize("vary, field", [
    ("solver.dtt=1e-3,1e-4", "solver.dtt"),
    ("solver.dt=abc", "solver.dt"),
    ("solver.dt=-1e-3", "solver.dt"),
    ("bodies.nosuch.mesh.size=0.1", "bodies.nosuch.mesh.size"),
    ("modes=2,4", "modes"),
    ("solver.dt", "--vary"),
    ("solver.method=explicit,generalized-alpha", "solver.method"),     # no finest value without --reference
])
def test_bad_vary_is_one_line_exit_2_and_nothing_written(tmp_path, vary, field):
    out = tmp_path / "study"
    p = run_ffrf("study", RIGID, "--vary", vary, "--out", out)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], p.stderr
    assert not out.exists()


def test_bad_reference_and_sensor(tmp_path):
    out = tmp_path / "study"
    short = _pendulum_csv(tmp_path / "short.csv", np.linspace(0.0, 0.5, 11))
    for args, field in ((["--reference", short], "--reference"),
                        (["--reference", tmp_path / "none.csv"], "--reference"),
                        (["--sensor", "nose"], "--sensor")):
        p = run_ffrf("study", RIGID, "--vary", "solver.dt=1e-3,5e-4", *args, "--out", out)
        assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and field in p.stderr, p.stderr
        assert not out.exists()


def test_a_study_rewrites_only_a_study_folder_and_drops_an_earlier_ones_extra_runs(tmp_path):
    """--out holding anything but a study's output (another run's results, the user's files) is
    refused before any work, as simulate refuses its folder; an earlier study's folder is
    rewritten, and the run folders a larger grid left are removed with it (they were read as this
    study's)."""
    scene = _rigid_scene(tmp_path)
    out = tmp_path / "study"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    p = run_ffrf("study", scene, "--vary", "solver.dt=2e-3,1e-3", "--out", out, "--quiet")
    assert p.returncode == 2 and "holds 'notes.txt'" in p.stderr and sorted(x.name for x in out.iterdir()) == ["notes.txt"]
    (out / "runs" / "005").mkdir(parents=True)                 # the Python API refuses it too, removing nothing
    from ffrf.study_runner import run_study
    with pytest.raises(InputError, match="holds 'notes.txt'"):
        run_study(scene, [parse_vary("solver.dt=2e-3,1e-3")], out)
    assert (out / "runs" / "005").is_dir()
    (out / "notes.txt").unlink()
    _study(scene, "--vary", "solver.dt=4e-3,2e-3,1e-3", "--out", out)
    assert sorted(x.name for x in (out / "runs").iterdir()) == ["000", "001", "002"]
    s = _study(scene, "--vary", "solver.dt=2e-3,1e-3", "--out", out)
    assert s["runs"] == 2 and sorted(x.name for x in (out / "runs").iterdir()) == ["000", "001"]
    assert len(_read(out / "study.csv")) == 2


@pytest.mark.parametrize("body, said", [
    ("", "has 0 row(s) of numbers; allowed: at least 2"),
    ("0,1,2,3\n", "has 1 row(s) of numbers; allowed: at least 2"),
    ("0,1,2,3\n0.1,1,2\n", "has a row that is not 4 numbers separated by commas"),
    ("0,1,2,3\n0.1,nan,2,3\n0.2,1,2,3\n", "row 3 holds a value that is not finite"),
], ids=["header only", "one row", "a row cut short", "a nan"])
def test_a_broken_reference_csv_is_named_in_one_line_of_ffrfs_own(tmp_path, body, said):
    # numpy's loadtxt had warned on stderr (an empty file) or lent its own advice ("use
    # usecols"); a nan was reported as too few rows
    from multibody.results import read_sensors_csv
    (tmp_path / "r.csv").write_text("t,tip.x,tip.y,tip.z\n" + body)
    import warnings
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(InputError) as e:
            read_sensors_csv(tmp_path / "r.csv", "--reference")
    assert said in str(e.value) and "usecols" not in str(e.value) and not caught


def test_a_knob_of_one_value_is_at_its_finest(tmp_path):
    """`--vary scene.t_end=X` of one value (a knob with no finer direction) sets the scene for
    every run; it had been refused as having "no finest value". The finest point is then the
    smallest dt, at that t_end."""
    scene = _rigid_scene(tmp_path)
    out = tmp_path / "study"
    s = _study(scene, "--vary", "solver.dt=2e-3,1e-3", "--vary", "scene.t_end=0.5", "--out", out)
    rows = _read(out / "study.csv")
    assert s["runs"] == 2 and [r["reference"] for r in rows] == ["", "yes"], rows
    assert all(float(r["scene.t_end"]) == 0.5 for r in rows)
