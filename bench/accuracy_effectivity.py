"""Effectivity of the run's own error estimates (multibody/accuracy.py): over a grid of dt x modes,
the estimate of the elastic deflection's error at a sensor against its true error, measured
against a reference at least 2x finer in both knobs than the finest grid point (same mesh:
the reference has the same physics, linear FFRF, so the estimate compared is time step + modes;
the model-form estimate, the difference to the stiffened model, is listed beside it).

    .venv/bin/python bench/accuracy_effectivity.py pendulum        # scenes/flexible_pendulum.toml
    .venv/bin/python bench/accuracy_effectivity.py slider-crank    # scenes/slider_crank.toml
    .venv/bin/python bench/accuracy_effectivity.py pendulum-mesh   # the mesh estimate alone

Prints Markdown tables for bench/RESULTS.md (the reference's own convergence, then per grid
point: true error, the estimate by source, their ratio) and writes
docs/accuracy/effectivity_<case>.png (estimate against true error, log-log, with the [1/3, 3]
band). True error and estimate are max over t of |d(t) − d_ref(t)|, relative to the reference's
deflection signal max_t |d_ref(t)|. The criterion: estimate / true in [1/3, 3] for at least 90 %
of the points whose true error exceeds 1e-3 of the signal, and never below 1/3 where it exceeds
10 %.
"""
from __future__ import annotations

import argparse
import copy
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from harness import ROOT, command_line, loadavg, md_head, md_row

sys.path.insert(0, str(ROOT))

from contracts.progress import Progress  # noqa: E402
from contracts.scene import read_scene_file, scene_from_dict  # noqa: E402
from ffrf.pipeline import body_roms, companions  # noqa: E402
from multibody.accuracy import difference, estimate_errors  # noqa: E402
from multibody.simulate import simulate  # noqa: E402

CASES = {   # scene, sensor, flexible body, grid dt, grid modes, reference (dt, modes), t_end
    "pendulum": ("flexible_pendulum.toml", "tip", "rod", (1e-3, 2.5e-4, 1.25e-4, 6.25e-5), (2, 4, 8), (7.8125e-6, 32),
                 1.0),
    "slider-crank": ("slider_crank.toml", "rod_mid", "rod", (4e-5, 2e-5, 1e-5, 5e-6), (2, 4), (6.25e-7, 32), 0.1),
}
MESH_CASES = {   # scene, sensor, body, grid mesh sizes, reference size, dt, modes, t_end
    "pendulum-mesh": ("flexible_pendulum.toml", "tip", "rod", (0.02, 0.01, 0.005), 0.0025, 1e-4, 8, 0.3),
}
OUT = ROOT / "docs" / "accuracy"


def variant(raw: dict, body: str, dt: float, modes: int, t_end: float, path: Path):
    r = copy.deepcopy(raw)
    r["solver"]["dt"] = dt
    r["scene"]["t_end"] = t_end
    next(b for b in r["bodies"] if b["name"] == body)["reduction"]["modes"] = modes
    return scene_from_dict(r, path.parent, str(path))


def mesh_variant(raw: dict, body: str, size: float, dt: float, modes: int, t_end: float, path: Path):
    """The scene with element size `size` (interfaces at half of it, as the pendulum's pin)."""
    r = copy.deepcopy(raw)
    b = next(b for b in r["bodies"] if b["name"] == body)
    b["mesh"]["size"] = size
    for itf in b.get("interfaces", {}).values():
        itf["mesh_size"] = size / 2
    return variant(r, body, dt, modes, t_end, path)


def main_mesh(case: str):
    """The mesh estimate alone: same dt and modes, the true error against a finer mesh."""
    name, sensor, body, sizes, h_ref, dt, modes, t_end = MESH_CASES[case]
    path = ROOT / "scenes" / name
    raw = read_scene_file(path)
    build = Path(tempfile.mkdtemp(prefix="ffrf-effectivity-"))
    quiet = Progress(enabled=False)
    print(f"`{command_line('bench/accuracy_effectivity.py', [case])}`; load average at the start {loadavg()}")
    ref_scene = mesh_variant(raw, body, h_ref, dt, modes, t_end, path)
    ref = simulate(ref_scene, body_roms(ref_scene, build, quiet))
    signal = float(np.linalg.norm(ref.deflections[sensor], axis=1).max())
    print(f"\nreference: element size {h_ref:g} m (interfaces {h_ref / 2:g}), dt {dt:g} s, {modes} modes, "
          f"t_end {t_end:g} s; deflection signal {signal:.4g} m\n")
    print("\n".join(md_head(["element size (m)", "true", "mesh estimate", "estimate / true", "note"])))
    for h in sizes:
        s = mesh_variant(raw, body, h, dt, modes, t_end, path)
        roms = body_roms(s, build, quiet)
        run = simulate(s, roms)
        est = estimate_errors(s, roms, run, companions=companions(s, build, quiet))[sensor]
        true = max_error(ref, run, sensor)
        print(md_row([f"{h:g}", f"{true / signal:.3g}", f"{est.sources['mesh'] / signal:.3g}",
                      f"{est.sources['mesh'] / true:.3g}", est.notes["mesh"]]), flush=True)


def max_error(ref, h, sensor: str) -> float:
    return float(np.linalg.norm(difference(ref.t, ref.deflections[sensor], h.t, h.deflections[sensor])[1],
                                axis=1).max())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("case", choices=list(CASES) + list(MESH_CASES))
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    if args.case in MESH_CASES:
        return main_mesh(args.case)
    name, sensor, body, dts, modes, (dt_ref, m_ref), t_end = CASES[args.case]
    path = ROOT / "scenes" / name
    raw = read_scene_file(path)
    build = Path(tempfile.mkdtemp(prefix="ffrf-effectivity-"))
    quiet = Progress(enabled=False)
    print(f"`{command_line('bench/accuracy_effectivity.py', [args.case])}`; load average at the start {loadavg()}")
    t0 = time.perf_counter()
    ref_scene = variant(raw, body, dt_ref, m_ref, t_end, path)
    ref = simulate(ref_scene, body_roms(ref_scene, build, quiet))
    signal = float(np.linalg.norm(ref.deflections[sensor], axis=1).max())
    print(f"\nreference: dt {dt_ref:g} s, {m_ref} modes; deflection signal max|d_ref| = {signal:.4g} m\n")
    print("\n".join(md_head(["reference check", "max |d − d_ref| / signal"])))
    for label, (dt, m) in (("dt x 2", (2 * dt_ref, m_ref)), ("modes / 2", (dt_ref, m_ref // 2))):
        s = variant(raw, body, dt, m, t_end, path)
        print(md_row([f"{label} (dt {dt:g}, {m} modes)", f"{max_error(ref, simulate(s, body_roms(s, build, quiet)), sensor) / signal:.3g}"]))
    rows = []
    print()
    print("\n".join(md_head(["dt (s)", "modes", "true", "estimate", "time step", "modes est.", "estimate / true",
                              "model form est."])))
    for m in modes:
        for dt in dts:
            s = variant(raw, body, dt, m, t_end, path)
            roms = body_roms(s, build, quiet)
            h = simulate(s, roms)
            est = estimate_errors(s, roms, h, companions=companions(s, build, quiet))[sensor]
            true = max_error(ref, h, sensor)
            total = est.sources["time_step"] + est.sources["modes"]
            rows.append((dt, m, true / signal, total / signal))
            mf = est.sources["model_form"]
            print(md_row([f"{dt:g}", m, f"{true / signal:.3g}", f"{total / signal:.3g}",
                          f"{est.sources['time_step'] / signal:.3g}", f"{est.sources['modes'] / signal:.3g}",
                          f"{total / true:.3g}", "" if mf is None else f"{mf / signal:.3g}"]), flush=True)
    true, est = np.array([r[2] for r in rows]), np.array([r[3] for r in rows])
    counted = true > 1e-3
    inside = (est >= true / 3) & (est <= 3 * true)
    print(f"\n{int(inside[counted].sum())} of {int(counted.sum())} points with a true error above 1e-3 of the signal "
          f"have estimate / true in [1/3, 3]; below 1/3 where the true error exceeds 10 %: "
          f"{int(((est < true / 3) & (true > 0.1)).sum())}. {time.perf_counter() - t0:.0f} s; load average at the "
          f"end {loadavg()}")
    plot(args.out / f"effectivity_{args.case}.png", rows, f"{name}: sensor {sensor}, reference dt {dt_ref:g} s, "
         f"{m_ref} modes")


def plot(path: Path, rows: list, title: str):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path.parent.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(7.0, 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    true, est = np.array([r[2] for r in rows]), np.array([r[3] for r in rows])
    lo, hi = min(true.min(), est.min()) / 2, max(true.max(), est.max()) * 2
    line = np.array([lo, hi])
    ax.fill_between(line, line / 3, line * 3, color="0.85", label="estimate / true in [1/3, 3]")
    ax.loglog(line, line, "k-", lw=0.8)
    for j, m in enumerate(sorted({r[1] for r in rows})):
        sel = [i for i, r in enumerate(rows) if r[1] == m]
        ax.loglog(true[sel], est[sel], "o", color=f"C{j}", label=f"{m} modes")
        for i in sel:
            ax.annotate(f"dt {rows[i][0]:g}", (true[i], est[i]), textcoords="offset points", xytext=(4, 3), fontsize=7)
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_xlabel("true error of the deflection / deflection signal")
    ax.set_ylabel("estimated error (time step + modes) / deflection signal")
    ax.set_title(title, fontsize="small")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper left", fontsize="small")
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
