"""The time-step error's observed order on the flexible pendulum: one model (the scene's mesh,
`--modes` Craig–Bampton modes, linear or stiffened), run at dt = 2.5e-4 s / 2^k, k = 0..7, each
against the finest (dt / 128 of the coarsest), for the tip's elastic deflection (max over t,
relative to the finest run's deflection signal) and for each modal coordinate, in frequency bands
of the coordinate's motion (its max over t > 0.2 s in each band, per run: what each band holds,
and whether that converges).

    .venv/bin/python bench/step_order.py                      # 8 modes, linear, rho_inf 0.9
    .venv/bin/python bench/step_order.py --stiffened --rho-inf 1.0

Prints the Markdown tables for bench/RESULTS.md.
"""
from __future__ import annotations

import argparse
import copy
import sys
import tempfile
import time

import numpy as np

from harness import ROOT, command_line, loadavg, md_head, md_row

sys.path.insert(0, str(ROOT))

from contracts.progress import Progress  # noqa: E402
from contracts.scene import read_scene_file, scene_from_dict  # noqa: E402
from ffrf.pipeline import body_roms  # noqa: E402
from multibody.accuracy import deflection_signal, difference  # noqa: E402
from multibody.simulate import simulate  # noqa: E402

SCENE = ROOT / "scenes" / "flexible_pendulum.toml"
BANDS = ((50, 100), (180, 300), (400, 600), (1000, 1600), (1600, np.inf))     # Hz: the bar's kept modes' bands


def band_max(t, x, lo, hi, after=0.2) -> float:
    """max over t > after of x's part with frequencies in [lo, hi] Hz (uniform steps, FFT mask)."""
    X = np.fft.rfft(x - x.mean())
    f = np.fft.rfftfreq(len(x), t[1] - t[0])
    X[(f < lo) | (f > hi)] = 0.0
    return float(np.abs(np.fft.irfft(X, len(x))[t > after]).max())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--modes", type=int, default=8)
    ap.add_argument("--stiffened", action="store_true")
    ap.add_argument("--rho-inf", type=float, default=0.9)
    args = ap.parse_args(argv)
    print(f"`{command_line('bench/step_order.py', argv)}`; load average at the start {loadavg()}\n")
    raw = read_scene_file(SCENE)
    raw["bodies"][0]["reduction"].update(modes=args.modes, geometric_stiffening=args.stiffened)
    raw["solver"]["rho_inf"] = args.rho_inf
    raw["accuracy"] = {"estimate": False}
    dts = [2.5e-4 / 2**k for k in range(8)]
    runs = {}
    with tempfile.TemporaryDirectory(prefix="ffrf-step-order-") as build:
        for dt in dts:
            data = copy.deepcopy(raw)
            data["solver"]["dt"] = dt
            scene = scene_from_dict(data, SCENE.parent, str(SCENE))
            t0 = time.perf_counter()
            runs[dt] = simulate(scene, body_roms(scene, build, Progress(enabled=False)))
            print(f"dt {dt:.4g} s: {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
    ref = runs[dts[-1]]
    d_ref, q_ref = ref.deflections["tip"], ref.bodies[0].q
    signal = deflection_signal(d_ref)
    print("kept modes (Hz): " + ", ".join(f"{f:.4g}" for f in ref.bodies[0].rom.frequencies_hz) + "\n")
    print("\n".join(md_head(["dt (s)", "tip: max|d − d_finest| / signal", "ratio to the step 2x longer"]
                            + [f"q{j} error / max|q{j}|" for j in range(0, q_ref.shape[1], 2)])))
    prev = None
    for dt in dts[:-1]:
        h = runs[dt]
        e = float(np.linalg.norm(difference(ref.t, d_ref, h.t, h.deflections["tip"])[1], axis=1).max()) / signal
        q = [np.abs(np.interp(h.t, ref.t, q_ref[:, j]) - h.bodies[0].q[:, j]).max() / np.abs(q_ref[:, j]).max()
             for j in range(0, q_ref.shape[1], 2)]
        print(md_row([f"{dt:.4g}", f"{e:.3g}", f"{prev / e:.2f}" if prev else "", *[f"{x:.2g}" for x in q]]))
        prev = e
    print("\nThe first modal coordinate's motion by band, max over t > 0.2 s (its units):\n")
    print("\n".join(md_head(["dt (s)"] + [f"{lo:g}–{hi:g} Hz" for lo, hi in BANDS])))
    for dt in dts:
        h = runs[dt]
        print(md_row([f"{dt:.4g}"] + [f"{band_max(h.t, h.bodies[0].q[:, 0], lo, hi):.3g}" for lo, hi in BANDS]))


if __name__ == "__main__":
    main()
