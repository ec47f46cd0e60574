"""The soft pendulum (scenes/soft_pendulum.toml) against the real physics: ffrf's linear and
stiffened models, with their own error estimates (all four sources), against a geometrically
nonlinear FE solution of the same bar by CalculiX (bench/calculix_pendulum.py, NLGEOM).

    .venv/bin/python bench/soft_pendulum.py                      # 0.6 s, CalculiX at 1e-3, 5e-4, 2.5e-4 s
    .venv/bin/python bench/soft_pendulum.py --ccx-dt 1e-3 5e-4 2.5e-4 1.25e-4 --target 0.05   # RESULTS.md
    .venv/bin/python bench/soft_pendulum.py --t-end 0.1 --ccx-dt 1e-3 5e-4
    .venv/bin/python bench/soft_pendulum.py --target 0.05        # also `--accuracy 0.05`

The tip's elastic deflection d(t) is compared in the pinned face's frame (ffrf: the Craig–Bampton
frame at the pin; CalculiX: the rigid face's rotation). The CalculiX reference is its finest step;
its own time-step error is the Richardson estimate over its ladder, with the order observed,
and the distance of each ffrf model to each coarser CalculiX run is listed beside (a distance
that shrinks with CalculiX's step as its error does is CalculiX's error). The CalculiX runs of
bench/data/calculix/ are used where their decks match. "True error" is max_t |d_ffrf − d_ccx|
on CalculiX's times, relative to CalculiX's deflection signal (and its rms over t; and the
distance to CalculiX's pointwise Richardson limit of its two finest runs, which is only as good
as their differences are in their asymptotic range); "estimate" is ffrf's total over the four
sources. The criterion of the accuracy issue:
estimate / true in [1/3, 3] for the linear and for the stiffened model. Prints the Markdown
table for bench/RESULTS.md and writes docs/accuracy/soft_pendulum.png.
"""
from __future__ import annotations

import argparse
import copy
import sys
import time

import numpy as np

from harness import ROOT, command_line, loadavg, md_head, md_row

sys.path.insert(0, str(ROOT))

from calculix_pendulum import solve  # noqa: E402
from contracts.progress import Progress  # noqa: E402
from contracts.scene import read_scene_file, scene_from_dict  # noqa: E402
from ffrf.accuracy_target import TargetNotMet, meet_target  # noqa: E402
from ffrf.pipeline import run_scene  # noqa: E402
from multibody.accuracy import SOURCES, deflection_signal, difference  # noqa: E402

SCENE = ROOT / "scenes" / "soft_pendulum.toml"
OUT = ROOT / "docs" / "accuracy" / "soft_pendulum.png"


def scene(t_end: float, stiffened: bool, target: float | None = None, converged: bool = False):
    """The soft pendulum, linear or stiffened; `converged`: stiffened with 2x the modes at a
    quarter of the step and no estimate, the model class's own answer (its 2x modes again, at
    ρ∞ 0.8, moved it by 0.07 % of the signal: bench/RESULTS.md)."""
    raw = copy.deepcopy(read_scene_file(SCENE))
    raw["scene"]["t_end"] = t_end
    raw["bodies"][0]["reduction"]["geometric_stiffening"] = stiffened
    raw["accuracy"] = {"estimate": not converged, **({"target": target} if target else {})}
    if converged:
        raw["bodies"][0]["reduction"]["modes"] *= 2
        raw["solver"]["dt"] /= 4
    return scene_from_dict(raw, SCENE.parent, str(SCENE))


def reference(t_end: float, dts: list) -> tuple[dict, float, str, list, float]:
    """(the finest CalculiX run, its own time-step error estimate (m), how it was estimated, all
    the runs, coarsest first, the order of their differences)."""
    runs = [solve(dt, t_end) for dt in sorted(dts, reverse=True)]
    fine = runs[-1]
    if len(runs) < 2:
        return fine, float("nan"), "a single step: not estimated", runs, float("nan")
    D = [float(np.linalg.norm(difference(a["t"], a["deflection"], b["t"], b["deflection"])[1], axis=1).max())
         for a, b in zip(runs[1:], runs[:-1])]                     # |d_h − d_2h| on the coarser times
    order = np.log2(D[-2] / D[-1]) if len(D) > 1 and D[-1] > 0 else 2.0
    p = float(np.clip(order, 0.5, 4.0))
    how = (f"Richardson over dt {', '.join(f'{d:g}' for d in sorted(dts, reverse=True))} s: differences "
           f"{', '.join(f'{x:.3g}' for x in D)} m, order {p:.2f}")
    return fine, D[-1] / (2 ** p - 1), how, runs, p


def richardson_limit(coarse: dict, fine: dict, p: float) -> dict:
    """CalculiX's pointwise Richardson limit d + (d − d_2h) / (2^p − 1) of two runs (steps 2h,
    h) on the coarser one's times, p the order of the max-norm differences over the ladder."""
    t, e = difference(fine["t"], fine["deflection"], coarse["t"], coarse["deflection"])   # d_h − d_2h
    d = np.column_stack([np.interp(t, fine["t"], fine["deflection"][:, c]) for c in range(3)])
    return {"t": t, "deflection": d + e / (2 ** p - 1)}


def true_error(run, ref: dict) -> np.ndarray:
    """|d_ffrf(t) − d_ccx(t)| on CalculiX's times."""
    t2, e = difference(run.history.t, run.history.deflections["tip"], ref["t"], ref["deflection"])
    return t2, np.linalg.norm(e, axis=1)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=0.6)
    ap.add_argument("--ccx-dt", type=float, nargs="+", default=[1e-3, 5e-4, 2.5e-4])
    ap.add_argument("--target", type=float, default=None, help="also run --accuracy TARGET and check it")
    args = ap.parse_args(argv)
    ref, ref_err, how, ladder, order = reference(args.t_end, args.ccx_dt)
    steps = sorted(args.ccx_dt, reverse=True)
    signal = deflection_signal(ref["deflection"])
    lines = [f"`{command_line(__file__, argv)}` (load {loadavg()})", "",
             f"CalculiX reference: dt {min(args.ccx_dt):g} s, {ref['dofs']} DOFs, {ref['seconds']:.0f} s; deflection "
             f"signal {signal:.4g} m; its own time-step error {ref_err:.3g} m ({100 * ref_err / signal:.2g} % of the "
             f"signal; {how}).", ""]
    limit = richardson_limit(ladder[-2], ladder[-1], order) if len(ladder) > 2 else None
    lines += md_head(["ffrf model", "true error (m)", "true / signal", "rms true / signal",
                      "vs the Richardson limit / signal (rms)", "estimate total / signal",
                      *[f"{s.replace('_', ' ')} / signal" for s in SOURCES], "estimate / true"]
                     + [f"vs CalculiX at dt {dt:g} / signal" for dt in steps[:-1]] + ["simulate + estimate (s)"])
    curves = {}
    progress = Progress(enabled=True)
    for name, stiff, converged in (("linear", False, False), ("stiffened", True, False),
                                   ("stiffened, 2x modes, dt / 4 (no estimate)", True, True)):
        run = run_scene(scene(args.t_end, stiff, converged=converged), ROOT / "build", progress)
        est = run.estimates.get("tip")
        t2, e = true_error(run, ref)
        true = float(e.max())
        if not converged:
            curves[name] = (run, t2, e, est)
        rel = lambda v: "–" if v is None else f"{v / signal:.3g}"   # noqa: E731
        vs_coarser = [f"{true_error(run, r)[1].max() / signal:.3g}" for r in ladder[:-1]]
        rms = float(np.sqrt(np.mean(e ** 2)))
        lim = true_error(run, limit)[1] if limit else None
        lim = "–" if lim is None else f"{lim.max() / signal:.3g} ({np.sqrt(np.mean(lim ** 2)) / signal:.3g})"
        estimated = [rel(est.total_m), *[rel(est.sources.get(s)) for s in SOURCES], f"{est.total_m / true:.2f}"] \
            if est else ["–"] * (len(SOURCES) + 2)
        lines.append(md_row([name, f"{true:.3g}", f"{true / signal:.3g}", f"{rms / signal:.3g}", lim, *estimated,
                             *vs_coarser, f"{run.simulate_s:.1f} + {run.estimate_s:.1f}"]))
    if args.target:
        t0 = time.perf_counter()
        try:
            run, report = meet_target(scene(args.t_end, False, args.target), ROOT / "build", progress)
            t2, e = true_error(run, ref)
            path = "; ".join(f"{m['total_rel']:.3g}" for m in report["models"])
            lines += ["", f"`--accuracy {args.target:g}`: {len(report['models'])} models (estimates {path}), "
                          f"{time.perf_counter() - t0:.0f} s; the final model's true error {e.max():.3g} m = "
                          f"{e.max() / signal:.3g} of the signal (target {args.target:g})."]
            same = next((k for k, c in curves.items() if np.array_equal(c[0].history.deflections["tip"],
                                                                      run.history.deflections["tip"])), None)
            if same:                              # the target ended at one of the models above
                curves[f"{same} (where --accuracy {args.target:g} ends)"] = curves.pop(same)
            else:
                curves[f"--accuracy {args.target:g}"] = (run, t2, e, run.estimates["tip"])
        except TargetNotMet as err:
            lines += ["", f"`--accuracy {args.target:g}`: not met: {err}"]
    plot(ref, curves, signal, min(args.ccx_dt))
    print("\n".join(lines))


def plot(ref: dict, curves: dict, signal: float, ccx_dt: float):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    a1.plot(ref["t"], 1e3 * ref["deflection"][:, 1], "k-", lw=2.2,
            label=f"CalculiX NLGEOM (full nonlinear FE), dt {ccx_dt:g} s")
    for (name, (run, t2, e, est)), c in zip(curves.items(), ("C0", "C1", "C2")):
        h = run.history
        a1.plot(h.t, 1e3 * h.deflections["tip"][:, 1], color=c, lw=1.0, label=f"ffrf, {name}")
        a2.plot(t2, 1e3 * e, color=c, lw=1.0, label=f"{name}: |d − d_CalculiX|")
        a2.plot(est.t, 1e3 * est.band, color=c, lw=1.0, ls="--", label=f"{name}: its own estimate")
    a1.set_ylabel("tip deflection d_y (mm, pinned-face axes)")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    a2.set_yscale("log")
    a2.set_ylim(1e-4 * signal * 1e3, 3 * signal * 1e3)
    a2.set_xlabel("t (s)")
    a2.set_ylabel("error of the deflection (mm)")
    a2.legend(fontsize=8, ncol=2)
    a2.grid(alpha=0.3, which="both")
    fig.suptitle("soft pendulum (E = 7 GPa): linear FFRF, stiffened, and a geometrically nonlinear FE solution")
    fig.tight_layout()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, dpi=120)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
