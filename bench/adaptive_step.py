"""Step-size control (solver.adaptive, multibody/step_control.py) against fixed steps: the max
error of a sensor's elastic deflection, relative to the reference's deflection signal, against
the steps it took (accepted + taken again), and the world position's max error in metres.

    .venv/bin/python bench/adaptive_step.py            # all cases
    .venv/bin/python bench/adaptive_step.py damped     # one case

The reference is the same scene at a fixed step ≥ 6x below the finest fixed step of the grid.
"Fixed steps for the same error" interpolates the fixed ladder's error against its steps
log-log (beyond the ladder: extrapolated at its last slope). Prints the Markdown table for
bench/RESULTS.md and writes docs/accuracy/adaptive_step.png (error against steps, log-log).
"""
from __future__ import annotations

import argparse
import copy
import sys
import time
from pathlib import Path

import numpy as np

from harness import ROOT, command_line, loadavg, md_head, md_row

sys.path.insert(0, str(ROOT))

from contracts.scene import read_scene_file, scene_from_dict  # noqa: E402
from ffrf.pipeline import body_roms  # noqa: E402
from multibody.accuracy import deflection_signal, difference  # noqa: E402
from multibody.simulate import simulate  # noqa: E402

CASES = {   # scene, sensor, t_end, fixed steps, reference step, first step, tolerances, dt_max
    "damped": ("damped_pendulum.toml", "tip", 1.0, (1e-3, 5e-4, 2.5e-4, 1.25e-4), 2e-5, 1e-4, (0.1, 0.03, 0.01), 1e-3),
    "pendulum": ("flexible_pendulum.toml", "tip", 0.3, (5e-4, 2.5e-4, 1.25e-4), 1e-5, 1e-4, (0.1, 0.03, 0.01), None),
    "spin-up": ("spin_up_beam.toml", "tip", 20.0, (2e-2, 1e-2, 5e-3), 2.5e-4, 1e-2, (1e-2, 1e-3, 1e-4), None),
}
OUT = ROOT / "docs" / "accuracy"


def scene(path: Path, raw: dict, t_end: float, **solver):
    r = copy.deepcopy(raw)
    r["scene"]["t_end"] = t_end
    r.setdefault("solver", {}).update(solver)
    r.setdefault("accuracy", {})["estimate"] = False
    return scene_from_dict(r, path.parent, str(path))


def errors(ref, h, sensor: str, signal: float) -> tuple:
    """(max |d − d_ref| / signal, max |r − r_ref| in m)."""
    _, e = difference(ref.t, ref.deflections[sensor], h.t, h.deflections[sensor])
    _, ew = difference(ref.t, ref.sensors[sensor], h.t, h.sensors[sensor])
    return float(np.linalg.norm(e, axis=1).max() / signal), float(np.linalg.norm(ew, axis=1).max())


def fixed_steps_for(err: float, steps: list, errs: list) -> float:
    """Steps a fixed step needs for `err`: log-log interpolation of the fixed ladder."""
    ls, le = np.log(steps), np.log(errs)
    order = np.argsort(le)
    ls, le = ls[order], le[order]
    if le[0] <= np.log(err) <= le[-1]:
        return float(np.exp(np.interp(np.log(err), le, ls)))
    i = (0, 1) if np.log(err) < le[0] else (-2, -1)
    slope = (ls[i[1]] - ls[i[0]]) / (le[i[1]] - le[i[0]])
    return float(np.exp(ls[i[0]] + slope * (np.log(err) - le[i[0]])))


def run_case(name: str) -> tuple[list[str], dict]:
    file, sensor, t_end, dts, ref_dt, first, tols, dt_max = CASES[name]
    path = ROOT / "scenes" / file
    raw = read_scene_file(path)
    roms = body_roms(scene(path, raw, t_end), ROOT / "build")
    ref = simulate(scene(path, raw, t_end, dt=ref_dt, adaptive=False), roms)
    signal = deflection_signal(ref.deflections[sensor])
    fixed, adaptive = [], []
    for dt in dts:
        t0 = time.perf_counter()
        h = simulate(scene(path, raw, t_end, dt=dt, adaptive=False), roms)
        fixed.append((dt, len(h.t) - 1, *errors(ref, h, sensor, signal), time.perf_counter() - t0))
    for tol in tols:
        t0 = time.perf_counter()
        h = simulate(scene(path, raw, t_end, dt=first, adaptive=True, step_tolerance=tol,
                           **({"dt_max": dt_max} if dt_max else {})), roms)
        steps = len(h.t) - 1 + h.rejected_steps
        adaptive.append((tol, steps, h.rejected_steps, *errors(ref, h, sensor, signal), time.perf_counter() - t0,
                         float(np.diff(h.t).min()), float(np.diff(h.t).max())))
    fs, fe = [r[1] for r in fixed], [r[2] for r in fixed]
    lines = [f"**{name}** (scenes/{file}, {t_end:g} s, sensor {sensor}; reference fixed dt {ref_dt:g} s, "
             f"deflection signal {signal:.3g} m)", ""]
    lines += md_head(["run", "steps (taken again)", "max defl. err / signal", "max world err (m)", "wall (s)",
                      "fixed steps for the same error", "steps / fixed"])
    for dt, n, e, ew, w in fixed:
        lines.append(md_row([f"fixed dt {dt:g} s", n, f"{e:.3g}", f"{ew:.2g}", f"{w:.2f}", "", ""]))
    for tol, n, rej, e, ew, w, hmin, hmax in adaptive:
        need = fixed_steps_for(e, fs, fe)
        lines.append(md_row([f"adaptive τ {tol:g} (h {hmin:.2g}–{hmax:.2g} s)", f"{n} ({rej})", f"{e:.3g}",
                             f"{ew:.2g}", f"{w:.2f}", f"{need:.0f}", f"{n / need:.2f}"]))
    return lines + [""], {"fixed": fixed, "adaptive": adaptive}


def plot(results: dict):
    import matplotlib
    import matplotlib.ticker
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(results), figsize=(4.6 * len(results), 4.2), squeeze=False)
    for ax, (name, r) in zip(axes[0], results.items()):
        ax.loglog([x[1] for x in r["fixed"]], [x[2] for x in r["fixed"]], "o-", label="fixed step")
        ax.loglog([x[1] for x in r["adaptive"]], [x[3] for x in r["adaptive"]], "s-", label="step-size control")
        for x in r["fixed"]:
            ax.annotate(f"{x[0]:g} s", (x[1], x[2]), textcoords="offset points", xytext=(4, 4), fontsize=7)
        for x in r["adaptive"]:
            ax.annotate(f"τ {x[0]:g}", (x[1], x[3]), textcoords="offset points", xytext=(4, -10), fontsize=7)
        ax.set_title(name)
        ax.set_xlabel("steps (with those taken again)")
        ax.set_ylabel("max deflection error / signal")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    OUT.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT / "adaptive_step.png", dpi=120)
    print(f"wrote {OUT / 'adaptive_step.png'}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cases", nargs="*", help=f"of {', '.join(CASES)} (default: all)")
    args = ap.parse_args(argv)
    names = args.cases or list(CASES)
    if set(names) - set(CASES):
        ap.error(f"unknown case(s) {sorted(set(names) - set(CASES))}: allowed {', '.join(CASES)}")
    out, results = [f"`{command_line(__file__, argv)}` (load {loadavg()})", ""], {}
    for name in names:
        lines, results[name] = run_case(name)
        out += lines
        print("\n".join(lines), flush=True)
    plot(results)
    print("\n".join(out))


if __name__ == "__main__":
    main()
