"""Step-size control of generalised-α (multibody/step_control.py, solver.adaptive).

- The local error estimate is exact where the Taylor series ends: for a cubic motion, one step of
  the generalised-α update from exact data misses x(t + h) by c h² (a_{n+1} − a_n), c the
  estimator's factor, for every ρ∞; for Newmark's trapezoidal rule c is Zienkiewicz & Xie's 1/12.
- The step sizes: a rejected step is taken again strictly shorter (no loop at a ratio just over
  1), steps are held HOLD steps, change by at most GROW, and stay within their bounds.
- On the damped pendulum (scenes/damped_pendulum.toml, 0.3 s) the controlled run meets its
  tolerance against a fine fixed-step reference, and matches the error of a fixed step with
  at most 0.6x its steps: the claim of bench/adaptive_step.py, which runs the whole second.
- Bad input: step-size control with the explicit method or without a flexible sensor, and a
  tolerance outside (0, 1), are one-line errors when the scene is read.
"""
import copy

import numpy as np
import pytest

from conftest import ROOT, run_ffrf
from contracts.errors import InputError
from contracts.scene import read_scene_file, scene_from_dict
from ffrf.pipeline import body_roms
from multibody.accuracy import deflection_signal, difference
from multibody.generalized_alpha import alpha_parameters
from multibody.simulate import simulate
from multibody.step_control import GROW, HOLD, SHRINK, StepSizes, local_error_factor

DAMPED = ROOT / "scenes" / "damped_pendulum.toml"


@pytest.mark.parametrize("rho_inf", [1.0, 0.9, 0.5, 0.0])
def test_local_error_is_exact_for_a_cubic(rho_inf):
    am, af, gamma, beta = alpha_parameters(rho_inf)
    x, v, acc = (lambda t: 2 * t**3 - t**2 + 3), (lambda t: 6 * t**2 - 2 * t), (lambda t: 12 * t - 2)
    t, h = 0.7, 0.05
    shift = (am - af) * h                     # a is ẍ at t + (α_m − α_f) h: exact for a linear ẍ
    a0, a1 = acc(t + shift), acc(t + h + shift)
    x1 = x(t) + h * v(t) + h * h * ((0.5 - beta) * a0 + beta * a1)
    assert x1 - x(t + h) == pytest.approx(local_error_factor(am, af, beta) * h * h * (a1 - a0), rel=1e-9)


def test_newmark_factor_is_zienkiewicz_xie():
    assert local_error_factor(0.0, 0.0, 0.25) == pytest.approx(1 / 12)


def test_step_sizes_reject_shorter_hold_and_bound():
    s = StepSizes(1e-3, 1e-4, 1e-2)
    for ratio in (1.0001, 1.5, 1e3, np.inf):   # taken again strictly shorter, never below SHRINK x
        h = s.h
        assert not s.after(ratio)
        assert SHRINK * h - 1e-15 <= s.h <= 0.9 * h
    s = StepSizes(1e-3, 1e-4, 1e-2)
    seen = [s.h]
    for _ in range(80):                        # a tiny error: growth, held HOLD steps at a time
        assert s.after(1e-9)
        seen.append(s.h)
    changes = [i for i in range(1, len(seen)) if seen[i] != seen[i - 1]]
    assert all(b - a >= HOLD for a, b in zip(changes, changes[1:]))
    assert all(seen[i] / seen[i - 1] <= GROW * (1 + 1e-12) for i in changes)
    assert max(seen) == pytest.approx(1e-2)
    s = StepSizes(1e-4, 1e-4, 1e-2)            # at h_min a step over the tolerance stands, counted
    assert s.after(5.0) and s.forced == 1


def _damped(t_end=0.3, **solver):
    raw = copy.deepcopy(read_scene_file(DAMPED))
    raw["scene"]["t_end"] = t_end
    raw["solver"].update(solver)
    raw["accuracy"] = {"estimate": False}
    return scene_from_dict(raw, DAMPED.parent, str(DAMPED))


def test_controlled_run_meets_its_tolerance_with_fewer_steps(tmp_path):
    """τ = 0.03: the max deflection error against a fixed-step reference at 2e-5 s (second order:
    its own error is ~(2e-5 / 2.5e-4)² < 1 % of the 2.5e-4 s run's) is below τ x the signal, and
    about that of fixed steps at 2.5e-4 s (0.44 % against 0.48 % here; 25 % margin) with at most
    0.6x their 1200 steps, those taken again included (674 here)."""
    scene = _damped()
    roms = body_roms(scene, tmp_path)
    ref = simulate(_damped(dt=2e-5, adaptive=False), roms)
    fixed = simulate(_damped(dt=2.5e-4, adaptive=False), roms)
    run = simulate(scene, roms)
    signal = deflection_signal(ref.deflections["tip"])

    def err(h):
        return np.linalg.norm(difference(ref.t, ref.deflections["tip"], h.t, h.deflections["tip"])[1], axis=1).max()

    steps = len(run.t) - 1 + run.rejected_steps
    assert err(run) <= 0.03 * signal
    assert err(run) <= 1.25 * err(fixed)
    assert steps <= 0.6 * (len(fixed.t) - 1)
    assert np.diff(run.t).max() <= 1e-3 * (1 + 1e-12)         # the scene's dt_max
    assert run.t[-1] == pytest.approx(0.3, abs=1e-12)


@pytest.mark.parametrize("solver,field,allowed", [
    ({"method": "explicit"}, "solver.adaptive", "generalized-alpha"),
    ({"step_tolerance": 0.0}, "solver.step_tolerance", "must be > 0 and < 1"),
    ({"step_tolerance": 1.5}, "solver.step_tolerance", "must be > 0 and < 1"),
])
def test_bad_step_control(solver, field, allowed):
    with pytest.raises(InputError) as e:
        _damped(**solver)
    assert field in str(e.value) and allowed in str(e.value)


def test_step_control_needs_a_flexible_sensor():
    raw = copy.deepcopy(read_scene_file(DAMPED))
    raw["sensors"] = []
    with pytest.raises(InputError, match="solver.adaptive.*sensors.*flexible body"):
        scene_from_dict(raw, DAMPED.parent, str(DAMPED))


def test_a_warning_is_said_once_though_the_estimate_runs_the_model_again(tmp_path):
    """The damped pendulum's controlled run forces steps at its shortest allowed step, and so do
    the error estimate's runs of the same model (at 2·dt, with more modes, stiffened, coarser):
    the warning is one line, where it was four identical ones."""
    p = run_ffrf("simulate", ROOT / "scenes" / "damped_pendulum.toml", "--out", tmp_path / "out", "--build-dir",
                 tmp_path / "build", "--quiet", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    warned = [ln for ln in p.stderr.splitlines() if "at the shortest step allowed" in ln]
    assert len(warned) == 1 and warned[0].startswith("ffrf: warning: step-size control:"), p.stderr
