#!/usr/bin/env python3
"""Accuracy targets checked: `--accuracy X` (ffrf/accuracy_target.py) against the true error of
the model it ends with, and its cost against the cheapest point of a full study grid that meets
the same target.

    .venv/bin/python bench/accuracy_target.py spin-up-stiffened     # scenes/spin_up_beam_stiffened.toml
    .venv/bin/python bench/accuracy_target.py slider-crank-beam     # scenes/slider_crank_beam.toml
    .venv/bin/python bench/accuracy_target.py slider-crank          # scenes/slider_crank.toml (solid rod)
    .venv/bin/python bench/accuracy_target.py pendulum              # scenes/flexible_pendulum.toml
    .venv/bin/python bench/accuracy_target.py pendulum --targets 0.1 0.02

Per case: a reference converged beyond the grid (its own check in each knob is printed; the
reference has geometric stiffening, the physics that the linear model leaves out and the
targets' models end with); a grid of dt x modes x mesh (refinement factor f of the scene's
mesh, as bench/accuracy_effectivity.py), every point stiffened, each built and run from an
empty build cache (cost = preprocess + reduce + simulate, wall seconds); then for each target
`meet_target` from the scene's own model and an empty build cache (its cost: everything it
builds and runs, the estimates included). True error: max over t of |d − d_ref| at the
sensor, relative to the reference's deflection signal. Where an independent geometrically
nonlinear model of the case exists (the spin-up beam: tests/reference/corotational_beam.py, a
corotational beam, 40 elements, HHT dt 2.5e-3 s; the beam slider-crank's rod:
tests/reference/corotational_slider_crank.py, 40 elements, dt 5e-6 s), the error against it is
given too: the "real physics" column, the whole deflection vector in the body's frame (the stiffened FFRF's
linear modes carry no foreshortening). Prints the Markdown tables for bench/RESULTS.md. The
numba kernels are compiled beforehand (cached for every run alike).
"""
from __future__ import annotations

import argparse
import copy
import sys
import tempfile
import time
from dataclasses import dataclass

import numpy as np

from harness import ROOT, command_line, loadavg, md_head, md_row

sys.path.insert(0, str(ROOT))

from accuracy_effectivity import max_error, mesh_label, reference_checks  # noqa: E402
from contracts.progress import Progress  # noqa: E402
from contracts.scene import load_scene, scene_from_dict  # noqa: E402
from ffrf.accuracy_target import TargetNotMet, meet_target  # noqa: E402
from ffrf.pipeline import body_roms  # noqa: E402
from ffrf.variants import mesh_scaled  # noqa: E402
from multibody.accuracy import difference  # noqa: E402
from multibody.simulate import simulate  # noqa: E402


@dataclass(frozen=True)
class Case:
    scene: str
    sensor: str
    body: str
    dts: tuple
    modes: tuple
    meshes: tuple         # refinement factors f of the scene's mesh
    reference: tuple      # (dt, modes, f), stiffened
    physics: str = ""     # an independent nonlinear model of the case (PHYSICS), if any


CASES = {
    "spin-up-stiffened": Case("spin_up_beam_stiffened.toml", "tip", "beam", (3.2e-2, 1.6e-2, 8e-3, 4e-3),
                              (2, 4, 8), (0.5, 1.0, 2.0), (1e-3, 16, 4.0), "corotational"),
    "slider-crank-beam": Case("slider_crank_beam.toml", "rod_mid", "rod", (8e-5, 4e-5, 2e-5, 1e-5, 5e-6),
                              (1, 2, 4), (0.5, 1.0, 2.0), (7.8125e-7, 64, 8.0), "corotational rod"),
    "slider-crank": Case("slider_crank.toml", "rod_mid", "rod", (4e-5, 2e-5, 1e-5, 5e-6), (4, 8), (1.0, 2.0),
                         (1.5625e-6, 32, 4.0)),
    "pendulum": Case("flexible_pendulum.toml", "tip", "rod", (2.5e-4, 1.25e-4, 6.25e-5, 3.125e-5, 1.5625e-5),
                     (8, 16), (1.0, 2.0), (7.8125e-6, 32, 4.0)),
}
TARGETS = (0.1, 0.02, 0.005)


def model(base, case: Case, dt: float, modes: int, f: float, stiffened: bool = True):
    data = copy.deepcopy(base.data)
    data["solver"]["dt"] = dt
    body = next(b for b in data["bodies"] if b["name"] == case.body)
    body["reduction"].update(modes=modes, geometric_stiffening=stiffened)
    if f != 1.0:
        mesh_scaled(body, 1.0 / f)
    data["accuracy"]["estimate"] = False
    return scene_from_dict(data, base.base_dir, base.source)


def corotational(base) -> tuple[np.ndarray, np.ndarray]:
    """(t, d (n, 3)) of the spin-up beam's tip by the corotational beam: its displacement in the
    hub's rotating frame (axial, transverse, 0), the frame ffrf's clamped beam deflects in."""
    sys.path.insert(0, str(ROOT / "tests"))
    from reference import corotational_beam as cb

    drive = base.data["joints"][0]["drive"]
    beam = cb.Beam(n_el=40, L=10.0, EI=1.4e4, EA=2.8e7, rhoA=1.2)
    zero = np.zeros(beam.n_free)
    t, Q, _ = cb.simulate(beam, lambda s: float(cb.spin_up_angle(s, drive["omega"], drive["T"])), zero, zero,
                          base.data["scene"]["t_end"], 2.5e-3, alpha=-0.05)
    th = cb.spin_up_angle(t, drive["omega"], drive["T"])
    x, y = beam.L + Q[:, -3], Q[:, -2]
    d = np.column_stack([np.cos(th) * x + np.sin(th) * y - beam.L, -np.sin(th) * x + np.cos(th) * y, 0 * t])
    return t, d


def corotational_rod(base) -> tuple[np.ndarray, np.ndarray]:
    """(t, d (n, 3)) of the slider-crank's rod midpoint by the corotational rod (40 elements, dt
    5e-6 s: within 1.1 % of 20 elements at 1e-5 s): its displacement in the pinned–sliding frame,
    the frame ffrf's beam rod deflects in (bench/slider_crank_nonlinear.py)."""
    sys.path.insert(0, str(ROOT / "tests"))
    from reference.corotational_slider_crank import SliderCrank, deflection, simulate as rod

    t, beam, D = rod(SliderCrank(), n_el=40, dt=5e-6, t_end=base.data["scene"]["t_end"])
    return t, np.column_stack([deflection(beam, D, beam.L / 2), np.zeros(len(t))])


PHYSICS = {"corotational": corotational, "corotational rod": corotational_rod}


def physics_error(physics, h, sensor: str) -> float:
    """max over t of |d − d_physics| relative to max |d_physics|."""
    t, d = physics
    return float(np.linalg.norm(difference(t, d, h.t, h.deflections[sensor])[1], axis=1).max()
                 / np.linalg.norm(d, axis=1).max())


def cold_run(scene):
    """(history, wall s) of a scene built and run from an empty build cache."""
    with tempfile.TemporaryDirectory(prefix="ffrf-target-") as build:
        t0 = time.perf_counter()
        h = simulate(scene, body_roms(scene, build, Progress(enabled=False)))
        return h, time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("case", choices=list(CASES))
    ap.add_argument("--targets", type=float, nargs="+", default=list(TARGETS))
    args = ap.parse_args(argv)
    case = CASES[args.case]
    base = load_scene(ROOT / "scenes" / case.scene)
    print(f"`{command_line('bench/accuracy_target.py', argv)}`; "
          f"load average at the start {loadavg()}")
    t_all = time.perf_counter()
    simulate(base, body_roms(base, tempfile.mkdtemp(prefix="ffrf-target-"), Progress(enabled=False)))  # compile
    dt_ref, m_ref, f_ref = case.reference
    ref_scene = model(base, case, dt_ref, m_ref, f_ref)
    ref, ref_s = cold_run(ref_scene)
    signal = float(np.linalg.norm(ref.deflections[case.sensor], axis=1).max())
    physics = PHYSICS[case.physics](base) if case.physics else None
    if physics is not None:
        print(f"\nreal physics: {case.physics} (max |d| {np.linalg.norm(physics[1], axis=1).max():.4g} m); "
              f"the reference against it: {physics_error(physics, ref, case.sensor):.3g}")
    print(f"\nreference: dt {dt_ref:g} s, {m_ref} modes, mesh {mesh_label(ref_scene, case)}, stiffened, "
          f"t_end {base.data['scene']['t_end']:g} s ({ref_s:.0f} s); deflection signal {signal:.4g} m\n")
    for line in reference_checks(ref, signal, case, lambda *knobs: model(base, case, *knobs),
                                 lambda s: cold_run(s)[0]):
        print(line, flush=True)
    grid = []
    print("\n" + "\n".join(md_head(["mesh", "modes", "dt (s)", "true error", "cost (s)"]
                                    + (["real physics"] if physics else []))))
    for f in case.meshes:
        for m in case.modes:
            for dt in case.dts:
                s = model(base, case, dt, m, f)
                h, cost = cold_run(s)
                err = max_error(ref, h, case.sensor) / signal
                grid.append((err, cost, f"{mesh_label(s, case)}, {m} mode{'s' if m != 1 else ''}, dt {dt:g}"))
                print(md_row([mesh_label(s, case), m, f"{dt:g}", f"{err:.3g}", f"{cost:.2f}"]
                             + ([f"{physics_error(physics, h, case.sensor):.3g}"] if physics else [])), flush=True)
    print("\n" + "\n".join(md_head(["target", "met (estimate)", "models", "final model", "its estimate",
                                    "its true error", "cost (s)", "cheapest grid point that meets it",
                                    "its cost (s)", "cost ratio"] + (["real physics"] if physics else []))))
    for target in args.targets:
        data = copy.deepcopy(base.data)
        data["accuracy"].update(target=target)
        scene = scene_from_dict(data, base.base_dir, base.source)
        with tempfile.TemporaryDirectory(prefix="ffrf-target-") as build:
            t0 = time.perf_counter()
            try:
                run, report = meet_target(scene, build, Progress(enabled=False))
            except TargetNotMet as e:
                print(md_row([f"{target:g}", f"not met: {e}", "", "", "", "", f"{time.perf_counter() - t0:.1f}",
                              "", "", ""]), flush=True)
                continue
            cost = time.perf_counter() - t0
        final = report["models"][-1]
        true = max_error(ref, run.history, case.sensor) / signal
        meeting = [g for g in grid if g[0] <= target]
        best = min(meeting, key=lambda g: g[1]) if meeting else None
        label = (f"dt {final['dt']:.3g}, {final['modes'][case.body]} modes, mesh {final['mesh'][case.body]}"
                 + (", stiffened" if final["geometric_stiffening"][case.body] else ""))
        print(md_row([f"{target:g}", "yes" if report["met"] else "no", len(report["models"]), label,
                      f"{final['total_rel']:.3g}", f"{true:.3g}" + (" ✓" if true <= target else " ✗"), f"{cost:.1f}",
                      best[2] if best else "none in the grid", f"{best[1]:.2f}" if best else "",
                      f"{cost / best[1]:.1f}" if best else ""]
                     + ([f"{physics_error(physics, run.history, case.sensor):.3g}"] if physics else [])), flush=True)
    print(f"\n{time.perf_counter() - t_all:.0f} s; load average at the end {loadavg()}")


if __name__ == "__main__":
    main()
