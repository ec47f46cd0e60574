#!/usr/bin/env python3
"""Effectivity of the run's own error estimates (multibody/accuracy.py) over a grid of
dt x modes x mesh: the estimate of the elastic deflection's error at a sensor against its true
error, measured against a reference at least 2x finer in every knob than the finest grid point.

The reference has the same physics (the same FFRF model class: linear, or stiffened where the
scene is), so the estimate compared is that of the three discretisation sources, time step +
modes + mesh; the model-form estimate is listed beside it (its check against independent
nonlinear models: tests/test_accuracy.py, bench/soft_pendulum.py).

    .venv/bin/python bench/accuracy_effectivity.py pendulum            # scenes/flexible_pendulum.toml
    .venv/bin/python bench/accuracy_effectivity.py slider-crank        # scenes/slider_crank.toml (solid rod)
    .venv/bin/python bench/accuracy_effectivity.py slider-crank-beam   # scenes/slider_crank_beam.toml
    .venv/bin/python bench/accuracy_effectivity.py spin-up-stiffened   # scenes/spin_up_beam_stiffened.toml

The mesh knob is a refinement factor f of the scene's own mesh: element size / f on a solid
(its interfaces' local sizes too), elements x f on a beam. Prints Markdown tables for
bench/RESULTS.md (the reference's own convergence in each knob, then per grid point: true
error, the estimate by source, their ratio) and writes docs/accuracy/effectivity_<case>.png
(estimate against true error, log-log, with the [1/3, 3] band). True error and estimate are
max over t of |d(t) − d_ref(t)|, relative to the reference's deflection signal max_t |d_ref(t)|.
The criterion: estimate / true in [1/3, 3] for at least 90 % of the points whose true error
exceeds 1e-3 of the signal, and never below 1/3 where it exceeds 10 %.
"""
from __future__ import annotations

import argparse
import copy
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness import ROOT, command_line, loadavg, md_head, md_row

sys.path.insert(0, str(ROOT))

from contracts.progress import Progress  # noqa: E402
from contracts.scene import load_scene, scene_from_dict  # noqa: E402
from ffrf.pipeline import body_roms, companions  # noqa: E402
from ffrf.variants import mesh_scaled  # noqa: E402
from multibody.accuracy import combined, difference, estimate_errors  # noqa: E402
from multibody.simulate import simulate  # noqa: E402

DISCRETISATION = ("time_step", "modes", "mesh")


@dataclass(frozen=True)
class Case:
    scene: str
    sensor: str
    body: str
    dts: tuple            # s
    modes: tuple
    meshes: tuple         # refinement factors f of the scene's mesh
    reference: tuple      # (dt, modes, f): at least 2x finer than the grid in each
    t_end: float          # s


CASES = {
    "pendulum": Case("flexible_pendulum.toml", "tip", "rod", (1e-3, 2.5e-4, 1.25e-4, 6.25e-5), (2, 4, 8),
                     (0.5, 1.0), (7.8125e-6, 32, 2.0), 1.0),
    "slider-crank": Case("slider_crank.toml", "rod_mid", "rod", (4e-5, 2e-5, 1e-5, 5e-6), (2, 4), (0.5, 1.0),
                         (6.25e-7, 32, 2.0), 0.1),
    "slider-crank-beam": Case("slider_crank_beam.toml", "rod_mid", "rod", (1.6e-4, 8e-5, 4e-5, 2e-5, 1e-5, 5e-6), (1, 2),
                              (0.5, 1.0), (7.8125e-7, 64, 8.0), 0.1),
    "spin-up-stiffened": Case("spin_up_beam_stiffened.toml", "tip", "beam", (3.2e-2, 1.6e-2, 8e-3, 4e-3), (2, 4),
                              (0.5, 1.0), (1e-3, 8, 2.0), 20.0),
}
OUT = ROOT / "docs" / "accuracy"


def model(base, case: Case, dt: float, modes: int, f: float):
    """The case's scene at step dt, `modes` modes of its body and mesh refinement f."""
    data = copy.deepcopy(base.data)
    data["solver"]["dt"] = dt
    data["scene"]["t_end"] = case.t_end
    body = next(b for b in data["bodies"] if b["name"] == case.body)
    body["reduction"]["modes"] = modes
    if f != 1.0:
        mesh_scaled(body, 1.0 / f)
    return scene_from_dict(data, base.base_dir, base.source)


def mesh_label(scene, case: Case) -> str:
    body = next(b for b in scene.bodies if b["name"] == case.body)
    return f"{body['elements']} el." if body["model"] == "beam" else f"h {body['mesh']['size']:.3g} m"


def reference_checks(ref, signal: float, case, scene_at, run):
    """The reference's own convergence, as Markdown lines: max |d − d_ref| / signal of the runs
    with dt x 2, modes / 2 and the mesh 2x coarser (scene_at(dt, modes, f) -> scene, run(scene)
    -> history); case.reference = (dt, modes, f), case.sensor."""
    dt, m, f = case.reference
    yield from md_head(["reference check", "max |d − d_ref| / signal"])
    for label, knobs in (("dt x 2", (2 * dt, m, f)), ("modes / 2", (dt, m // 2, f)), ("mesh 2x coarser", (dt, m, f / 2))):
        s = scene_at(*knobs)
        err = max_error(ref, run(s), case.sensor)
        yield md_row([f"{label} (dt {knobs[0]:g}, {knobs[1]} modes, {mesh_label(s, case)})", f"{err / signal:.3g}"])


def max_error(ref, h, sensor: str) -> float:
    return float(np.linalg.norm(difference(ref.t, ref.deflections[sensor], h.t, h.deflections[sensor])[1],
                                axis=1).max())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("case", choices=list(CASES))
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    case = CASES[args.case]
    base = load_scene(ROOT / "scenes" / case.scene)
    build = Path(tempfile.mkdtemp(prefix="ffrf-effectivity-"))
    quiet = Progress(enabled=False)
    print(f"`{command_line('bench/accuracy_effectivity.py', [args.case])}`; load average at the start {loadavg()}")
    t0 = time.perf_counter()
    dt_ref, m_ref, f_ref = case.reference
    ref_scene = model(base, case, dt_ref, m_ref, f_ref)
    ref = simulate(ref_scene, body_roms(ref_scene, build, quiet))
    signal = float(np.linalg.norm(ref.deflections[case.sensor], axis=1).max())
    print(f"\nreference: dt {dt_ref:g} s, {m_ref} modes, mesh {mesh_label(ref_scene, case)}, t_end {case.t_end:g} s; "
          f"deflection signal max|d_ref| = {signal:.4g} m\n")
    for line in reference_checks(ref, signal, case, lambda *knobs: model(base, case, *knobs),
                                 lambda s: simulate(s, body_roms(s, build, quiet))):
        print(line, flush=True)
    rows = []
    print()
    print("\n".join(md_head(["mesh", "modes", "dt (s)", "true", "estimate", "sum of sources", "time step", "modes est.",
                              "mesh est.", "estimate / true", "sum / true", "model form est."])))
    for f in case.meshes:
        for m in case.modes:
            for dt in case.dts:
                s = model(base, case, dt, m, f)
                roms = body_roms(s, build, quiet)
                h = simulate(s, roms)
                est = estimate_errors(s, roms, h, companions=companions(s, build, quiet))[case.sensor]
                true = max_error(ref, h, case.sensor)
                parts = [est.sources[k] for k in DISCRETISATION]
                total = float(combined(est.t, [p for k in DISCRETISATION for p in est.series.get(k, [])]).max())
                bound = sum(p for p in parts if p is not None)               # the sources' maxima
                rows.append((mesh_label(s, case), m, dt, true / signal, total / signal, bound / signal))
                mf = est.sources["model_form"]
                print(md_row([mesh_label(s, case), m, f"{dt:g}", f"{true / signal:.3g}", f"{total / signal:.3g}",
                              f"{bound / signal:.3g}"]
                             + ["–" if p is None else f"{p / signal:.3g}" for p in parts]
                             + [f"{total / true:.3g}", f"{bound / true:.3g}",
                                "–" if mf is None else f"{mf / signal:.3g}"]), flush=True)
    true, est, bound = (np.array([r[k] for r in rows]) for k in (3, 4, 5))
    counted = true > 1e-3
    inside = _inside(true, est)
    print(f"\n{int(inside[counted].sum())} of {int(counted.sum())} points with a true error above 1e-3 of the signal "
          f"have estimate / true in [1/3, 3]; below 1/3 where the true error exceeds 10 %: "
          f"{int(((est < true / 3) & (true > 0.1)).sum())}. The sum of the sources' maxima instead: "
          f"{int(_inside(true, bound)[counted].sum())} of {int(counted.sum())}. {time.perf_counter() - t0:.0f} s; "
          f"load average at the end {loadavg()}")
    plot(args.out / f"effectivity_{args.case}.png", rows,
         f"{case.scene}: sensor {case.sensor}, {case.t_end:g} s; reference dt {dt_ref:g} s, {m_ref} modes, "
         f"mesh {mesh_label(ref_scene, case)}")


def _inside(true, est):
    return (est >= true / 3) & (est <= 3 * true)


def plot(path: Path, rows: list, title: str):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path.parent.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(7.5, 6.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    true, est = np.array([r[3] for r in rows]), np.array([r[4] for r in rows])
    lo, hi = min(true.min(), est.min()) / 2, max(true.max(), est.max()) * 2
    line = np.array([lo, hi])
    ax.fill_between(line, line / 3, line * 3, color="0.88", label="estimate / true in [1/3, 3]")
    ax.loglog(line, line, "k-", lw=0.8)
    ax.axvline(1e-3, color="0.5", ls=":", lw=0.8)
    meshes = list(dict.fromkeys(r[0] for r in rows))
    modes = sorted({r[1] for r in rows})
    for i, r in enumerate(rows):
        ax.loglog(true[i], est[i], "os^Dv"[meshes.index(r[0]) % 5], color=f"C{modes.index(r[1])}",
                  mfc="none" if meshes.index(r[0]) else None, ms=6)
    for j, m in enumerate(modes):
        ax.plot([], [], "o", color=f"C{j}", label=f"{m} mode{'s' if m != 1 else ''}")
    for k, mesh in enumerate(meshes):
        ax.plot([], [], "os^Dv"[k % 5], color="0.3", mfc="none" if k else None, label=f"mesh {mesh}")
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_xlabel("true error of the deflection / deflection signal (dotted: 1e-3, below it not counted)")
    ax.set_ylabel("estimated error (time step + modes + mesh) / deflection signal")
    ax.set_title(title, fontsize="small")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper left", fontsize="small")
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
