#!/usr/bin/env python3
"""The mesh estimate against gmsh's realisations of one element size.

The flexible pendulum (scenes/flexible_pendulum.toml) at one step and mode count, stiffened, on
a ladder of element sizes (the pin's local size half of each), each against the finest: the
mesh error as it falls with h. Then the model at h = 0.01 m x (1 + ε) for a few ε far below
anything a user would call a different mesh: gmsh meshes each differently, so each has its own
true error (against the finest run) and its own mesh estimate (multibody/accuracy.py: its own
ladder x √2 and x 2, the order observed). How much of the estimate is the realisation?

    .venv/bin/python bench/mesh_realisations.py                 # dt 3.125e-5 s, 16 modes, ~4 min

Markdown on stdout, progress on stderr.
"""
from __future__ import annotations

import argparse
import copy
import shutil
import sys
import tempfile

import numpy as np

from harness import ROOT, command_line, loadavg, md_head, md_row, say

sys.path.insert(0, str(ROOT))

from contracts.scene import load_scene, scene_from_dict  # noqa: E402
from ffrf.pipeline import run_scene  # noqa: E402
from ffrf.variants import MESH_RATIO, scaled_size  # noqa: E402
from multibody.accuracy import MESH_ORDER, difference, mesh_factor  # noqa: E402

LADDER = (0.02, 0.02 / 2 ** 0.5, 0.01, 0.01 / 2 ** 0.5, 0.005, 0.0025)     # the last: the reference
EPSILONS = (0.0, 1e-9, 1e-6, 1e-4, -1e-4)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dt", type=float, default=3.125e-5)
    p.add_argument("--modes", type=int, default=16)
    args = p.parse_args(argv)
    base = load_scene(ROOT / "scenes" / "flexible_pendulum.toml")
    build = tempfile.mkdtemp(prefix="ffrf-realisations-")

    def run(h: float) -> tuple:
        data = copy.deepcopy(base.data)
        rod = data["bodies"][0]
        rod["reduction"].update(modes=args.modes, geometric_stiffening=True)
        rod["mesh"]["size"], rod["interfaces"]["pin"]["mesh_size"] = h, h / 2
        data["solver"]["dt"], data["accuracy"]["estimate"] = args.dt, False
        say(f"h {h:.6g} m ...")
        history = run_scene(scene_from_dict(data, base.base_dir, base.source), build).history
        return history.t, history.deflections["tip"]

    def most(a: tuple, b: tuple) -> float:
        return float(np.linalg.norm(difference(*a, *b)[1], axis=1).max())

    print(f"`{command_line(__file__)}`; load average at the start {loadavg()}\n")
    print(f"dt {args.dt:g} s, {args.modes} modes, stiffened; the reference h {LADDER[-1]} m\n")
    runs = {h: run(h) for h in LADDER}
    ref = runs[LADDER[-1]]
    signal = float(np.linalg.norm(ref[1], axis=1).max())
    print("\n".join(md_head(["h (m)", "true error: max|d − d_ref| / signal", "ratio to the next finer"])))
    errors = [most(runs[h], ref) for h in LADDER[:-1]]
    for k, h in enumerate(LADDER[:-1]):
        ratio = f"{errors[k] / errors[k + 1]:.2f}" if k + 1 < len(errors) else ""
        print(md_row([f"{h:.5g}", f"{100 * errors[k] / signal:.3g} %", ratio]))
    print()
    print("\n".join(md_head(["ε (h = 0.01 m x (1 + ε))", "D1 = max|d_h − d_rh| / signal",
                             "D2 = max|d_rh − d_r²h| / signal", "observed order", "mesh estimate", "true error",
                             "estimate / true"])))
    rows = []
    for eps in EPSILONS:
        h = 0.01 * (1 + eps)
        rh = scaled_size(h, MESH_RATIO)                # the sizes of the estimate's own ladder
        ladder = [runs[h] if h in runs else run(h), run(rh), run(scaled_size(rh, MESH_RATIO))]
        D1, D2 = most(ladder[0], ladder[1]), most(ladder[1], ladder[2])
        estimate, true = mesh_factor(D1, D2, MESH_RATIO, MESH_ORDER) * D1, most(ladder[0], ref)
        rows.append((estimate, true))
        print(md_row([f"{eps:g}", f"{100 * D1 / signal:.3g} %", f"{100 * D2 / signal:.3g} %",
                      f"{np.log(D2 / D1) / np.log(MESH_RATIO):.2f}", f"{100 * estimate / signal:.3g} %",
                      f"{100 * true / signal:.3g} %", f"{estimate / true:.2f}"]), flush=True)
    est, true = np.array(rows).T
    print(f"\nover the realisations: true error {100 * true.min() / signal:.3g}–{100 * true.max() / signal:.3g} %, "
          f"mesh estimate {100 * est.min() / signal:.3g}–{100 * est.max() / signal:.3g} %, "
          f"estimate / true {np.min(est / true):.2f}–{np.max(est / true):.2f}")
    print(f"\nload average at the end {loadavg()}")
    shutil.rmtree(build, ignore_errors=True)


if __name__ == "__main__":
    main()
