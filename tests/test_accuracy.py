"""Error estimates of a run (multibody/accuracy.py) and the elastic-deflection sensor they rest on.

- The residual flexibility the ROM stores completes the modes' static response: modal part plus
  residual equals the Euler–Bernoulli closed form of the cantilever under a uniform body force
  (w(L) = ρAL⁴/(8EI) transverse, u(L) = ρL²/(2E) axial), which the modes alone miss.
- The deflection sensor is the position in the floating frame: r = R + A (x̄ + d).
- Effectivity: on the flexible pendulum (the demo), estimate / true error in [1/3, 3] for the
  time step (reference at dt/16) and for the modes (reference with 32 modes, the same dt), the
  criterion of the accuracy benchmark (bench/accuracy_effectivity.py runs the whole grid).
- Richardson with the observed order is exact for e ∝ h² and saturates where the step does not
  resolve a phase.
- Model form: on the spin-up beam the difference to the stiffened model is the true error of
  linear FFRF against a geometrically nonlinear corotational beam, within [1/3, 3].
- Against the real physics: on the soft pendulum, linear and stiffened, the estimate within
  [1/3, 3] of the distance to a geometrically nonlinear FE solution (CalculiX NLGEOM, committed
  in bench/data/calculix/).
- A target: `--accuracy` ends within it against a model refined past the final one in every
  knob; bad targets and sensors are one-line errors before anything is built; a target out of
  reach names the limiting source.
"""
import copy
import hashlib
import json
import math
import re
import sys

import h5py
import numpy as np
import pytest

from conftest import ROOT, run_ffrf, run_json
from contracts.scene import read_scene_file, scene_from_dict
from ffrf.accuracy_target import RESTATE_SHARE, _asked_next, _by_gain_per_cost, _companion_step, _stalled
from ffrf.pipeline import body_roms, companions, run_scene
from multibody.accuracy import (SKIPPED, SOURCES, SensorEstimate, combined, difference, estimate_errors,
                                 richardson_factor)
from multibody.runs import Runs
from multibody.point_location import point_rows
from multibody.results import read_sensors_csv
from multibody.simulate import simulate

PENDULUM = ROOT / "scenes" / "flexible_pendulum.toml"
E, RHO, B, L = 7.0e10, 2700.0, 0.02, 1.0          # the pendulum's bar (scenes/flexible_pendulum.toml)


def pendulum(modes=8, dt=1e-3, t_end=0.3, estimate=True):
    raw = copy.deepcopy(read_scene_file(PENDULUM))
    raw["scene"]["t_end"] = t_end
    raw["solver"]["dt"] = dt
    raw["bodies"][0]["reduction"]["modes"] = modes
    raw["accuracy"] = {"estimate": estimate}
    return scene_from_dict(raw, PENDULUM.parent, str(PENDULUM))


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    return tmp_path_factory.mktemp("build")


def test_residual_flexibility_completes_the_static_response(build):
    """Cantilever (the Craig–Bampton frame holds x = 0) under a unit acceleration field: the
    static tip displacement Φ_t Λ⁻¹ Φᵀ f + r equals beam theory to 0.5 % (shear and the 3-D
    root add ~0.2 % at L/h = 50); the residual takes it at least 4x closer than the 2 kept modes
    alone (1 % off transversally, all of it axially: they are bending modes)."""
    rom = body_roms(pendulum(modes=2), build)["rod"]
    rf = rom.residual_flexibility
    tip = np.array([L, 0.0, 0.0])
    Phi_tip = point_rows(rom.nodes, rom.cells, rom.order, rom.modes, tip)
    r_tip = point_rows(rom.nodes, rom.cells, rom.order, rf["U"], tip)
    I3 = rom.invariants["I3"]                         # ∫ρΦ dV: Φᵀ M a for a uniform field a = e_i
    want = {"acc_y": (1, -RHO * B * B * L**4 / (8 * E * B**4 / 12)), "acc_x": (0, -RHO * L**2 / (2 * E))}
    for case, (i, w) in want.items():
        c = rf["cases"].index(case)
        modal = Phi_tip[i] @ (-I3[i] / np.diag(rom.K))       # static modal response to f = −M e_i
        assert modal + r_tip[i, c] == pytest.approx(w, rel=0.005), case
        assert abs(modal + r_tip[i, c] - w) < 0.25 * abs(modal - w), case


def test_deflection_is_the_position_in_the_floating_frame(build):
    scene = pendulum()
    roms = body_roms(scene, build)
    h = simulate(scene, roms)
    R, A = h.bodies[0].R, h.bodies[0].A
    x_bar = np.array([0.5, 0.0, 0.0]) - roms["rod"].frame["origin_in_geometry"]   # the sensor point, body frame
    d = np.einsum("nji,nj->ni", A, h.sensors["tip"] - R) - x_bar
    assert np.abs(d - h.deflections["tip"]).max() <= 1e-12 * L
    assert np.abs(h.deflections["tip"]).max() > 1e-5                  # it does deflect


@pytest.mark.parametrize("dt", [1e-3, 1.25e-4])
def test_time_step_estimate_is_within_a_factor_3(build, dt):
    """dt 1e-3 leaves the 72 Hz vibration's phase unresolved (saturated); dt 1.25e-4 is close to
    the asymptotic range."""
    scene = pendulum(dt=dt)
    roms = body_roms(scene, build)
    h = simulate(scene, roms)
    est = estimate_errors(scene, roms, h)["tip"]
    ref = simulate(scene, roms, step_factor=1 / 16)
    true = np.linalg.norm(difference(ref.t, ref.deflections["tip"], h.t, h.deflections["tip"])[1], axis=1).max()
    assert true > 1e-3 * est.signal_m
    assert 1 / 3 <= est.sources["time_step"] / true <= 3


def test_modes_estimate_is_within_a_factor_3(build):
    scene = pendulum(modes=4, dt=2.5e-4)
    roms = body_roms(scene, build)
    h = simulate(scene, roms)
    est = estimate_errors(scene, roms, h, companions=companions(scene, build))["tip"]
    fine = pendulum(modes=32, dt=2.5e-4)
    ref = simulate(fine, body_roms(fine, build))
    true = np.linalg.norm(difference(ref.t, ref.deflections["tip"], h.t, h.deflections["tip"])[1], axis=1).max()
    assert true > 1e-2 * est.signal_m
    assert 1 / 3 <= est.sources["modes"] / true <= 3


def test_without_a_run_with_more_modes_the_one_with_fewer_bounds_the_error(build):
    """Where the model with 2x the modes cannot be built or its run fails (more stiffened modes
    can flutter), the modes estimate compares with half the modes: that model's error, expected
    above this one's (it leaves out a superset of its modes). On the
    pendulum with 8 modes it must be at least the true error against 32 modes, and at least the
    estimate against 16."""
    scene = pendulum(modes=8, dt=2.5e-4)
    roms = body_roms(scene, build)
    h = simulate(scene, roms)
    models = companions(scene, build, sources=("modes",))
    regular = estimate_errors(scene, roms, h, companions=models, sources=("modes",))["tip"]
    fallback = estimate_errors(scene, roms, h, companions={**models, "modes": None}, sources=("modes",))["tip"]
    fine = pendulum(modes=32, dt=2.5e-4)
    ref = simulate(fine, body_roms(fine, build))
    true = np.linalg.norm(difference(ref.t, ref.deflections["tip"], h.t, h.deflections["tip"])[1], axis=1).max()
    assert "upper estimate" in fallback.notes["modes"] and "against the run with 4 modes" in fallback.notes["modes"]
    assert fallback.sources["modes"] >= true > 1e-3 * fallback.signal_m
    assert fallback.sources["modes"] >= regular.sources["modes"]


def test_companions_at_a_longer_step_are_off_by_at_most_its_time_step_errors(build):
    """The modes and model-form companions at 2·dt, compared with this model's run at 2·dt: each
    difference carries the two runs' time-step errors at 2·dt, ~2^p e_dt each (p = 2), so it
    departs from the one at dt by at most ~2 · 4 e_dt (e_dt the run's own time-step estimate);
    and its model form is the difference of the two runs at 2·dt."""
    scene = pendulum(modes=4, dt=1.25e-4)
    roms = body_roms(scene, build)
    h = simulate(scene, roms)
    models = companions(scene, build, sources=("modes", "model_form"))
    at_dt = estimate_errors(scene, roms, h, companions=models)["tip"]
    runs = Runs()
    at_2dt = estimate_errors(scene, roms, h, companions=models, runs=runs, companion_step=lambda out: 2)["tip"]
    e_dt = at_2dt.sources["time_step"]
    assert at_2dt.sources["time_step"] == at_dt.sources["time_step"] and not at_2dt.unresolved
    for source in ("modes", "model_form"):
        assert abs(at_2dt.sources[source] - at_dt.sources[source]) <= 2 * 4 * e_dt, source
        assert "at 2·dt" in at_2dt.notes[source]
    made = runs.reused
    lin, stiff = runs.simulate(scene, roms, step_factor=2), runs.simulate(*models["model_form"], step_factor=2)
    assert runs.reused == made + 2                     # both were made at 2·dt, and the model form is theirs
    mf = np.linalg.norm(difference(lin.t, lin.deflections["tip"], stiff.t, stiff.deflections["tip"])[1], axis=1)
    assert at_2dt.sources["model_form"] == pytest.approx(mf.max(), rel=1e-12)
    put_off = estimate_errors(scene, roms, h, companions=models, runs=runs, companion_step=lambda out: 0)["tip"]
    assert put_off.sources["time_step"] == e_dt and put_off.sources["modes"] is None
    assert put_off.notes["modes"] == put_off.notes["model_form"] == SKIPPED and put_off.total_m == pytest.approx(e_dt)


def test_companion_step_is_as_long_as_the_target_allows():
    """k = 4 while 16 e_dt ≤ target·S/8, 2 while 4 e_dt ≤ it, else 1; 0 where the step does not
    resolve the motion, 1 where its error is unknown; a later model's carried estimate counts."""
    scene = pendulum()

    def est(e_dt, unresolved=False):
        e = SensorEstimate(1.0, {"time_step": e_dt, "modes": None, "mesh": None, "model_form": None})
        e.unresolved = unresolved
        return e

    step = _companion_step(scene, {}, 0.1, 0.0)
    assert [step({"tip": est(e)}) for e in (1e-4, 2e-3, 5e-3)] == [4, 2, 1]
    assert step({"tip": est(1e-6, unresolved=True)}) == 0               # the others wait for a step that does
    assert step({"tip": est(1e-4), "mid": est(2e-3)}) == 2
    later = _companion_step(scene, {"tip": est(2e-3)}, 0.1, 0.0)
    assert later({"tip": est(None)}) == 2 and _companion_step(scene, {}, 0.1, 0.0)({"tip": est(None)}) == 1


def test_the_knob_refined_is_the_most_error_removed_per_cost():
    """A solid's mesh error, twice its step's and three times its modes', is still refined last:
    half the element size costs 8x its DOFs (0.06 · 0.5 / 7), against the modes' 0.02 · 0.5 / 0.3
    and the step's 0.03 · (1 − 1/4) / 1. Stiffening removes all of a first-order model-form error
    for little. A knob that would remove less than a quarter of the excess over the target waits.
    An unresolved step goes first whatever the rest."""
    scene = pendulum(dt=1e-4)

    def est(**sources):
        return SensorEstimate(1.0, {s: sources.get(s) for s in SOURCES})

    assert _by_gain_per_cost(scene, est(time_step=0.03, modes=0.02, mesh=0.06), 0.08) == \
        ["modes", "time_step", "mesh"]
    assert _by_gain_per_cost(scene, est(time_step=0.03, model_form=0.03), 0.02)[0] == "model_form"
    small = est(time_step=0.033, modes=0.005)          # total 0.038 against 0.005 allowed: the modes'
    assert _by_gain_per_cost(scene, small, 0.005)[0] == "time_step"    # 0.0025 is not a quarter of it
    e = est(time_step=0.01, mesh=0.5)
    e.unresolved = True
    assert _by_gain_per_cost(scene, e, 0.02) == ["time_step"]


def test_a_mesh_estimate_that_matters_is_made_again_with_new_modes_or_step():
    """The pendulum at --accuracy 0.02: its mesh estimate made with 8 modes at dt 6.25e-5 s, 3.04 %,
    carried to 16 modes at 3.125e-5 s, put the total at 4.69 % and sent the loop to a step and a
    mesh it did not need; that model's own mesh estimate is 1.26 %, its total 1.65 %
    (bench/RESULTS.md). A mesh estimate that takes more than RESTATE_SHARE of what is allowed is
    made again when the modes or the step change, one that is small is carried over; a refined
    mesh, stiffening or a step that the modes' refinement asks are as before."""
    def est(**sources):
        return SensorEstimate(1.0, {s: sources.get(s) for s in SOURCES})

    e = est(time_step=0.035, modes=0.035, mesh=0.0304)
    assert _asked_next("time_step", set(), e, 0.02) == ("time_step", "mesh")
    assert _asked_next("modes", set(), e, 0.02) == ("time_step", "modes", "mesh")
    assert _asked_next("modes", set(), e, 0.1) == ("time_step", "modes")        # 3.04 % of 10 % allowed
    assert _asked_next("time_step", set(), est(mesh=0.9 * RESTATE_SHARE * 0.02), 0.02) == ("time_step",)
    assert _asked_next("model_form", set(), e, 0.02) == ("model_form",)
    assert _asked_next("mesh", {"modes"}, e, 0.02) == ("modes", "mesh")
    assert _asked_next("time_step", set(), est(time_step=0.5), 0.02) == ("time_step",)  # no mesh estimate yet


def test_a_stall_names_the_knobs_refined_since():
    """The pendulum's path at --accuracy 0.05 (its totals over the 5 % allowed): 8.34, 6.51, 6.10,
    5.45 % after the step, the step and the modes were refined, the mesh (4.5 %, the dominant
    source) not, being the dearest per unit of error. 6.51 → 5.45 is less than STALL_RATIO = 1.2
    over two refinements: a stall of the step and the modes, not of the mesh, whose knob the loop
    then refines (it met the target: 1.2 % estimated). 8.34 → 6.10 is progress."""
    path = [{"refined": "time_step"}, {"refined": "time_step"}, {"refined": "modes"}, {}]
    totals = [(8.339 / 5, 0), (6.508 / 5, 1), (6.104 / 5, 2), (5.449 / 5, 3)]
    assert _stalled(totals[:3], path[:3]) is None
    assert _stalled(totals, path) == {"time_step", "modes"}
    assert _stalled(totals[:2], path[:2]) is None                       # two totals are no window


def test_richardson_with_the_observed_order():
    """d_h(t) = sin(ω(1 + c h²) t), the phase error of a second-order method."""
    t = np.linspace(0.0, 1.0, 4001)
    w = 2 * np.pi * 5

    def d(h, c):
        return np.sin(w * (1 + c * h * h) * t)

    for c, h in ((1.0, 0.01), (20.0, 0.05), (400.0, 0.05)):    # phase error 3e-3, 0.8, 16 rad at t = 1
        D1 = np.abs(d(h, c) - d(2 * h, c)).max()
        D2 = np.abs(d(2 * h, c) - d(4 * h, c)).max()
        est, true = richardson_factor(D1, D2, 2, 1.0) * D1, np.abs(d(h, c) - d(0.0, c)).max()
        assert 1 / 3 <= est / true <= 3, (c, h, est, true)
    assert richardson_factor(0.01, 0.01, 2, 1.0) == pytest.approx(1 / 3)   # small: linear, the order assumed
    assert richardson_factor(1.0, 4.0, 2, 1.0) == pytest.approx(1 / 3)
    assert richardson_factor(1.0, 1.0, 2, 1.0) == 1.0               # saturated: the difference itself
    assert richardson_factor(1.0, None, 4, 1.0) == pytest.approx(1 / 15)  # no 4·dt run: RK4's order assumed


def test_sources_add_as_vectors_and_untrusted_phases_as_magnitudes():
    """Two sources' phase errors of opposite sign, ±φ ω cos ωt (the first-order error of
    sin(ω t ± φ)): the run that carries both is right to O(φ²), and so is the total; the sum of
    their maxima calls it 2φ. A magnitude series adds whatever the phases; a coarser series is
    interpolated onto the run's times."""
    t = np.linspace(0.0, 1.0, 2001)
    w, phi = 2 * np.pi * 3, 0.01
    e = np.column_stack([phi * np.cos(w * t), np.zeros_like(t), np.zeros_like(t)])
    tc = t[::2]
    assert combined(t, [(t, e), (tc, -e[::2])]).max() <= 1e-3 * phi          # interpolation: O((ω Δt)²)
    assert combined(t, [(t, e), (t, e)]).max() == pytest.approx(2 * phi, rel=1e-6)
    assert combined(t, [(t, e), (t, -e), (t, np.full(len(t), 0.5 * phi))]).max() == pytest.approx(0.5 * phi)


def test_simulate_reports_the_estimate_everywhere(tmp_path, build):
    """The JSON summary, results.h5, sensors.csv and deflection.png carry the deflection and its
    estimate; a stiffened model's model form is the order of its geometric nonlinearity, S²/ℓ
    (ℓ the bar's bounding-box diagonal)."""
    scene = tmp_path / "p.toml"
    scene.write_text(PENDULUM.read_text().replace("t_end = 1.0", "t_end = 0.1")
                     .replace('frame = "pin" }', 'frame = "pin", geometric_stiffening = true }'))
    s = run_json("simulate", scene, "--out", tmp_path / "out", "--build-dir", build, cwd=tmp_path)
    a = s["accuracy"]["tip"]
    size = math.sqrt(L**2 + 2 * B**2)
    assert a["complete"] is True and a["model_form"]["m"] == pytest.approx(a["signal_m"] ** 2 / size, rel=1e-6)
    assert a["bound_m"] == pytest.approx(sum(a[k]["m"] for k in ("time_step", "modes", "mesh", "model_form")),
                                         rel=1e-12)
    assert a["model_form"]["m"] <= a["total_m"] <= a["bound_m"] * (1 + 1e-12)   # S²/ℓ is added as a magnitude
    assert a["total_rel"] == pytest.approx(a["total_m"] / a["signal_m"], rel=1e-12)
    header = (tmp_path / "out" / "sensors.csv").read_text().splitlines()[0]
    assert header == "t,tip.x,tip.y,tip.z,tip.dx,tip.dy,tip.dz"
    with h5py.File(tmp_path / "out" / "results.h5") as f:
        d = f["deflections/tip"][()]
        g = f["estimates/tip"]
        assert np.linalg.norm(d, axis=1).max() == pytest.approx(a["signal_m"], rel=1e-12)
        assert g.attrs["model_form_m"] == pytest.approx(a["model_form"]["m"]) and \
            g["band"][-1] == pytest.approx(a["total_m"], rel=1e-9)
    assert (tmp_path / "out" / "deflection.png").stat().st_size > 10_000


# ---------------------------------------------------------------- a target instead of knobs

def short_pendulum(tmp_path, extra=""):
    scene = tmp_path / "p.toml"
    scene.write_text(PENDULUM.read_text().replace("t_end = 1.0", "t_end = 0.1") + extra)
    return scene


def test_accuracy_target_is_met_against_a_finer_model(tmp_path, build):
    """--accuracy 0.1 on 0.1 s of the pendulum: the final model's estimate is within the target
    (each model after the first estimates the source it refined, the others carried over), and so
    is its true error against a model refined past it in dt (/ 4), modes (x 2) and model
    form (stiffened), on the final model's mesh (a finer one would cost minutes here; the mesh
    estimate has its own check in bench/accuracy_effectivity.py)."""
    scene = short_pendulum(tmp_path)
    s = run_json("simulate", scene, "--out", tmp_path / "out", "--build-dir", build, "--accuracy", "0.1",
                 cwd=tmp_path, timeout=900)                  # the models of the tests above are reused
    t = s["accuracy_target"]
    assert t["met"] and t["target"] == 0.1 and t["not_estimated"] == []
    assert len(t["models"]) >= 2 and t["models"][0]["total_rel"] > 0.1 >= t["models"][-1]["total_rel"]
    models = t["models"]              # a model estimates the refined source, and those no model has yet
    every = {"time_step", "modes", "mesh", "model_form"}           # (a step that does not resolve the
    assert models[0]["estimated"] in (["time_step"], sorted(every, key=SOURCES.index))   # motion puts them off)
    assert models[0]["runs_reused"] == 0
    done = set(models[0]["estimated"])
    for before, m in zip(models, models[1:]):
        again = _asked_next(before["refined"], set(), SensorEstimate(1.0, before["sources_rel"]), 0.1)
        assert before["refined"] in m["estimated"] and set(m["estimated"]) - set(again) <= every - done
        done |= set(m["estimated"])
    assert done == every
    final = t["models"][-1]
    raw = read_scene_file(scene)
    raw["solver"]["dt"] = final["dt"] / 4
    raw["bodies"][0]["reduction"].update(modes=2 * final["modes"]["rod"], geometric_stiffening=True)
    raw["bodies"][0]["mesh"]["size"] = final["mesh"]["rod"]
    raw["bodies"][0]["interfaces"]["pin"]["mesh_size"] = final["mesh"]["rod"] / 2
    ref_scene = scene_from_dict(raw, tmp_path, str(scene))
    ref = simulate(ref_scene, body_roms(ref_scene, build))
    t_run, _, defl = read_sensors_csv(tmp_path / "out" / "sensors.csv")
    true = np.linalg.norm(difference(ref.t, ref.deflections["tip"], t_run, defl["tip"])[1], axis=1).max()
    assert true <= 0.1 * np.linalg.norm(ref.deflections["tip"], axis=1).max()


def test_a_loose_target_refines_a_step_that_does_not_resolve_the_motion_until_it_does(tmp_path, build):
    """--accuracy 0.5 on the whole pendulum (1 s): the loop's first model, at 4x the scene's step,
    and the next do not resolve the motion (their estimate only says the error is at least the
    whole time-step difference): each is refined by the largest step factor, 1/8, whatever the
    target, and is no estimate to stall on; the first that resolves the motion meets the target
    (the loop had halved the step while the estimate rose, and called that a stall at 96 %)."""
    out = tmp_path / "out"
    s = run_json("simulate", PENDULUM, "--out", out, "--build-dir", build, "--accuracy", "0.5", cwd=tmp_path,
                 timeout=900)
    t = s["accuracy_target"]
    assert t["met"] and t["models"][-1]["total_rel"] <= 0.5
    for before, m in zip(t["models"], t["models"][1:]):
        if before["estimated"] == ["time_step"]:                       # unresolved: the others wait
            assert m["dt"] == pytest.approx(before["dt"] / 8, rel=1e-12)


def test_a_run_is_known_by_what_determines_it(build):
    """multibody/runs.py: the model at dt/2 run with 2x longer steps is the model at dt (fixed
    steps; with step-size control, tolerance / 4 at 2x is tolerance at 1x); the [accuracy] table
    does not change a run, another ROM does; a second call returns the first's history."""
    from multibody.runs import Runs, run_key

    raw = read_scene_file(PENDULUM)
    roms = body_roms(scene_from_dict(copy.deepcopy(raw), PENDULUM.parent, str(PENDULUM)), build)

    def at(**solver):
        r = copy.deepcopy(raw)
        r["solver"].update(solver)
        r["accuracy"] = {"target": 0.05} if solver.get("dt") == 5e-4 else {}
        return scene_from_dict(r, PENDULUM.parent, str(PENDULUM))

    assert run_key(at(dt=5e-4), roms, 2) == run_key(at(dt=1e-3), roms)
    assert run_key(at(dt=5e-4), roms, 4) != run_key(at(dt=1e-3), roms)
    adaptive = dict(adaptive=True, step_tolerance=1e-3)
    assert run_key(at(**{**adaptive, "step_tolerance": 2.5e-4}), roms, 2) == run_key(at(**adaptive), roms)
    other = {"rod": copy.copy(roms["rod"])}
    other["rod"].input_hash = "0" * 64
    assert run_key(at(dt=1e-3), other) != run_key(at(dt=1e-3), roms)
    short = copy.deepcopy(raw)
    short["scene"]["t_end"] = 0.01
    scene = scene_from_dict(short, PENDULUM.parent, str(PENDULUM))
    runs = Runs()
    first = runs.simulate(scene, roms)
    assert runs.simulate(scene, roms) is first and runs.reused == 1


@pytest.mark.parametrize("args, extra, field", [
    (["--accuracy", "1.5"], "", "--accuracy"),
    (["--accuracy", "0"], "", "--accuracy"),
    (["--accuracy", "1e-300"], "", "--accuracy"),                # below the solver's own tolerance
    ([], "\n[accuracy]\ntarget = 1e-6\n", "accuracy.target"),
    ([], "\n[accuracy]\ntarget = 1.0\n", "accuracy.target"),
    ([], "\n[accuracy]\ntarget = 0.1\nsensors = [\"tpi\"]\n", "accuracy.sensors"),
    ([], "\n[[bodies]]\nname = \"ball\"\ntype = \"rigid\"\nmass = 1.0\ncenter_of_mass = [0.0, 0.0, 0.0]\n"
         "inertia = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\n[[sensors]]\nname = \"b\"\nbody = \"ball\"\n"
         "point = [0.0, 0.0, 0.0]\n[accuracy]\ntarget = 0.1\nsensors = [\"b\"]\n", "accuracy.sensors"),
])
def test_bad_accuracy_input_is_one_line_before_any_build(tmp_path, args, extra, field):
    scene = short_pendulum(tmp_path, extra)
    p = run_ffrf("simulate", scene, "--out", tmp_path / "out", "--build-dir", tmp_path / "build", *args, cwd=tmp_path)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and field in p.stderr, p.stderr
    assert not (tmp_path / "out").exists() and not list((tmp_path / "build").glob("*.h5"))


def test_a_target_out_of_reach_names_the_limiting_source(tmp_path, build):
    scene = short_pendulum(tmp_path, "\n[accuracy]\ntarget = 1e-4\nmax_models = 1\n")
    scene.write_text(scene.read_text().replace("t_end = 0.1", "t_end = 0.02"))
    p = run_ffrf("simulate", scene, "--out", tmp_path / "out", "--build-dir", build, cwd=tmp_path)
    assert p.returncode == 2 and "accuracy.target" in p.stderr.splitlines()[-1]
    assert "limited by the time step error" in p.stderr and not (tmp_path / "out").exists()



def test_a_stiffened_model_whose_model_form_is_over_the_target_is_diagnosed(tmp_path):
    # the stiffened spin-up beam's S²/ℓ (5–6 % of its deflection: bench/RESULTS.md) is over a 2 %
    # target: exit 2 after one model, the diagnosis naming the model form's own share (at most the
    # total, which carries the other sources too) beside what the target allows
    scene = ROOT / "scenes" / "spin_up_beam_stiffened.toml"
    p = run_ffrf("simulate", scene, "--accuracy", "0.02", "--out", tmp_path / "out", "--build-dir", tmp_path / "b",
                 cwd=tmp_path)
    last = p.stderr.strip().splitlines()[-1]
    assert p.returncode == 2 and "model form dominates" in last and not (tmp_path / "out").exists(), p.stderr
    share, allowed, total = (float(x) for x in re.search(
        r"\(([\d.]+) % of the deflection of tip, above the ([\d.]+) % allowed, of an estimated total ([\d.]+) %",
        last).groups())
    assert allowed == pytest.approx(2.0) and allowed < share <= total

def test_model_form_estimate_against_a_nonlinear_beam(tmp_path):
    """Spin-up beam (Kane, Ryan & Banerjee 1987) at Ω_s = 3 rad/s, 0–10 s, linear FFRF: the model-form
    estimate (the difference to the stiffened model) against the true model-form error, the
    distance to the geometrically nonlinear corotational beam of tests/reference (no shared
    code), within [1/3, 3]; the time-step and modes estimates are small beside it."""
    from reference.corotational_beam import spin_up
    scene_file = ROOT / "scenes" / "spin_up_beam_stiffened.toml"
    raw = read_scene_file(scene_file)
    raw["bodies"][0]["reduction"]["geometric_stiffening"] = False
    raw["joints"][0]["drive"]["omega"] = 3.0
    raw["scene"]["t_end"] = 10.0                                        # the peak is near 6.5–7 s
    scene = scene_from_dict(raw, scene_file.parent, str(scene_file))
    roms = body_roms(scene, tmp_path)
    h = simulate(scene, roms)
    est = estimate_errors(scene, roms, h, companions=companions(scene, tmp_path))["tip"]
    tr, wr = spin_up(3.0, t_end=10.0)
    true = np.abs(np.interp(tr, h.t, h.deflections["tip"][:, 1]) - wr).max()
    assert true > 0.1 * np.abs(wr).max()                                # linear FFRF is far off here
    assert 1 / 3 <= est.sources["model_form"] / true <= 3
    assert est.sources["time_step"] + est.sources["modes"] < 0.2 * est.sources["model_form"]


@pytest.mark.slow
def test_estimates_against_a_nonlinear_slider_crank(tmp_path):
    """The beam slider-crank (Simeon 1996), 0.1 s, against its rod as the geometrically nonlinear
    corotational beam of tests/reference (no shared code; 20 elements, dt 1e-5 s: within 1.1 % of
    the signal of 40 elements at 5e-6 s, bench/RESULTS.md), the midpoint's deflection vector in
    the pinned–sliding frame. Linear FFRF: its model-form estimate (the difference to the
    stiffened model) within [1/3, 3] of its distance to the nonlinear rod. Stiffened FFRF: what
    it still leaves out is a fraction of the linear model's, and its total estimate (all four
    sources) within [1/3, 3] of it; its S²/ℓ alone falls ~5x short (bench/RESULTS.md "The
    slider-crank against a nonlinear rod")."""
    from reference.corotational_slider_crank import SliderCrank, deflection
    from reference.corotational_slider_crank import simulate as rod_simulate
    t_r, beam, D = rod_simulate(SliderCrank(), n_el=20, dt=1e-5)
    d_r = np.column_stack([deflection(beam, D, beam.L / 2), np.zeros(len(t_r))])
    signal = float(np.linalg.norm(d_r, axis=1).max())
    scene_file = ROOT / "scenes" / "slider_crank_beam.toml"
    true, est = {}, {}
    for stiff in (False, True):
        raw = read_scene_file(scene_file)
        raw["solver"]["dt"] = 5e-6
        rod = next(b for b in raw["bodies"] if b["name"] == "rod")
        rod["elements"], rod["reduction"]["modes"] = 16, 4
        rod["reduction"]["geometric_stiffening"] = stiff
        scene = scene_from_dict(raw, scene_file.parent, str(scene_file))
        roms = body_roms(scene, tmp_path)
        h = simulate(scene, roms)
        est[stiff] = estimate_errors(scene, roms, h, companions=companions(scene, tmp_path))["rod_mid"]
        true[stiff] = float(np.linalg.norm(difference(t_r, d_r, h.t, h.deflections["rod_mid"])[1], axis=1).max())
    assert true[False] > 0.1 * signal                                   # linear FFRF is 14 % off
    assert 1 / 3 <= est[False].sources["model_form"] / true[False] <= 3, (true, signal)
    assert true[True] < 0.4 * true[False]
    assert 1 / 3 <= est[True].total_m / true[True] <= 3, (est[True].total_m, true, signal)


def test_a_body_without_elastic_coordinates_says_why_it_has_no_estimate(tmp_path):
    # modes = 0 on a beam held at its frame end: the body is rigid, its sensor deflects by
    # nothing, so there is nothing to estimate; the run says so instead of staying silent.
    text = (ROOT / "scenes" / "spin_up_beam.toml").read_text()
    text = text.replace("modes = 4,", "modes = 0,").replace("t_end = 20.0", "t_end = 0.5")
    assert "modes = 0," in text and "t_end = 0.5" in text
    (tmp_path / "s.toml").write_text(text)
    p = run_ffrf("simulate", tmp_path / "s.toml", "--out", tmp_path / "out", "--build-dir", tmp_path / "b",
                 "--json", "--quiet")
    assert p.returncode == 0, p.stderr
    assert "no error estimate at sensor(s) tip" in p.stderr and "reduction.modes = 0" in p.stderr
    assert json.loads(p.stdout)["accuracy"] == {}


def calculix_soft_pendulum(dt: float = 6.25e-5, t_end: float = 0.6) -> dict:
    """The committed CalculiX NLGEOM solution of the soft pendulum (bench/calculix_pendulum.py,
    bench/data/calculix/), checked against the deck this gmsh builds and its data checksum."""
    sys.path.insert(0, str(ROOT / "bench"))
    from calculix_pendulum import ALPHA, SHIPPED, dynamic_deck, increments, load, mesh
    deck, _ = dynamic_deck(mesh(0.01), dt, t_end, ALPHA)
    sha = hashlib.sha256(deck.encode()).hexdigest()
    result = load(SHIPPED / f"pendulum-{sha[:16]}.csv", sha, increments(dt, t_end) + 1)
    assert result is not None, f"no committed CalculiX result for deck {sha[:16]} (another gmsh mesh?)"
    return result


def test_estimates_against_a_nonlinear_fe_solution_of_the_soft_pendulum(tmp_path):
    """The soft pendulum (E = 7 GPa, 16 modes, dt 1e-4 s, 0.6 s) against CalculiX NLGEOM at
    6.25e-5 s, whose own step error is ~1.4 % of the deflection signal (first order over its
    ladder of five steps: bench/RESULTS.md): linear FFRF is a third off, and both its estimate
    and the stiffened model's lie within [1/3, 3] of their distance to it. The stiffened
    estimate's modes part compares with 32 stiffened modes, which must run: with the
    angular-acceleration cases in the stiffening they fluttered at 1.0–1.25 kHz and the estimate fell
    back to the quasi-static part (3e-5 of the signal against ~0.5 % true)."""
    ccx = calculix_soft_pendulum()
    signal = np.linalg.norm(ccx["deflection"], axis=1).max()
    for stiffened in (False, True):
        raw = read_scene_file(ROOT / "scenes" / "soft_pendulum.toml")
        raw["bodies"][0]["reduction"]["geometric_stiffening"] = stiffened
        scene = scene_from_dict(raw, ROOT / "scenes", "soft_pendulum.toml")
        run = run_scene(scene, tmp_path / "build")
        est = run.estimates["tip"]
        true = np.linalg.norm(difference(run.history.t, run.history.deflections["tip"], ccx["t"],
                                         ccx["deflection"])[1], axis=1).max()
        assert 1 / 3 <= est.total_m / true <= 3, (stiffened, est.total_m / signal, true / signal)
        assert "failed" not in est.notes["modes"], est.notes["modes"]
        if not stiffened:
            assert true > 0.3 * signal                    # the stiffening linear FFRF leaves out
