#!/usr/bin/env python3
"""Step cost against the size of a mechanism: a chain of k links (bench/step_cost.py's chain:
aluminium bars 1.0 x 0.02 x 0.02 m, rigid or flexible with m Craig–Bampton modes each, pinned end
to end, the first to the ground, falling from horizontal), 3-D, dt 1e-3, rho_inf 0.9 (--rho-inf), tol 1e-12.
Each chain is timed on the integrator's loop alone (`advance`, 200 steps after a 20-step warm-up
that compiles or loads the kernels), best of --rounds, with the system's size n, its constraint
count nc and Newton iterations per step. Rigid links have the 4-mode ROM's mass properties.

    .venv/bin/python bench/chain_scaling.py                    # 1, 8, 16, 32, 64 links; rigid, 4 and 16 modes
    .venv/bin/python bench/chain_scaling.py --links 8 64 --modes 4 --rounds 3    # --modes 0: rigid
    .venv/bin/python bench/chain_scaling.py --json new.json --plot bench/chain_scaling.png --compare main=old.json

--json writes the rows; --plot draws µs/step per link against links (log x), one line per link
kind, with the rows of earlier --json files (--compare LABEL=FILE, e.g. a run of another
checkout: PYTHONPATH=<it> .venv/bin/python bench/chain_scaling.py --json old.json) dashed.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from harness import machine, say  # noqa: E402
from step_cost import bar, chain_scene  # noqa: E402

STEPS = 200


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--links", type=int, nargs="+", default=[1, 8, 16, 32, 64])
    ap.add_argument("--modes", type=int, nargs="+", default=[0, 4, 16], help="modes per link (0: rigid)")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--rho-inf", type=float, default=0.9, help="> 0.99: velocities projected after each step")
    ap.add_argument("--json", help="write the rows to this file")
    ap.add_argument("--plot", help="draw µs/step per link against links into this PNG")
    ap.add_argument("--compare", nargs="*", default=[], metavar="LABEL=FILE", help="earlier --json rows, dashed")
    ap.add_argument("--label", default="this checkout", help="this run's name in the plot")
    args = ap.parse_args()

    from contracts.rom import rigid_rom
    from contracts.scene import scene_from_dict
    from ffrf.pipeline import body_roms
    from multibody.generalized_alpha import GeneralizedAlpha, consistent_initial_state
    from multibody.initial_state import project_rigid
    from multibody.model import build_model

    cache = tempfile.mkdtemp(prefix="ffrf-chain-")

    def link_rom(modes):
        link = {**bar("l0"), "reduction": {**bar("l0")["reduction"], "modes": modes}}
        return body_roms(scene_from_dict({"bodies": [link]}), cache)["l0"]

    roms = {m: link_rom(m or 4) for m in args.modes}
    say(machine())
    print("| links | modes | n | nc | µs/step | µs/step per link | it./step |")
    print("|---|---|---|---|---|---|---|")
    rows = []
    for modes, links in ((m, k) for m in args.modes for k in args.links):
        rom = roms[modes]
        if modes:
            scene = scene_from_dict(chain_scene(links, True, False, STEPS))
            model = build_model(scene, {f"l{i}": dataclasses.replace(rom, name=f"l{i}") for i in range(links)})
        else:
            mp = rom.mass_properties
            com = (np.asarray(mp["center_of_mass"]) + np.asarray(rom.frame["origin_in_geometry"])).tolist()
            props = {"mass": float(mp["mass"]), "center_of_mass": com, "inertia": np.asarray(mp["inertia"]).tolist()}
            model = build_model(scene_from_dict(chain_scene(links, False, False, STEPS, props)),
                                {f"l{i}": rigid_rom(f"l{i}", props["mass"], com, props["inertia"]) for i in range(links)})
        sys_ = model.system
        rigid = np.array([i for i, nm in enumerate(model.coordinate_names) if ".q." not in nm])
        x0, xd0 = project_rigid(sys_, model.x0, model.xd0, 0.0, rigid)
        s0 = consistent_initial_state(sys_, x0, xd0, 0.0)
        n, nc = sys_.n, sys_.n_constraints

        def run(k):
            integ = GeneralizedAlpha(sys_, 1e-3, args.rho_inf, 1e-12, 20)
            t0 = time.perf_counter()
            integ.advance(s0, k, np.empty(k), np.empty((k, n)), np.empty((k, n)), np.empty((k, nc)))
            return time.perf_counter() - t0, float(np.mean(integ.iterations))

        run(20)
        wall, its = min(run(STEPS) for _ in range(args.rounds))
        us = wall / STEPS * 1e6
        print(f"| {links} | {modes or 'rigid'} | {n} | {nc} | {us:.0f} | {us / links:.1f} | {its:.2f} |", flush=True)
        rows.append({"links": links, "modes": modes, "n": n, "nc": nc, "us_per_step": us, "iterations": its})
    if args.json:
        Path(args.json).write_text(json.dumps({"machine": machine(), "rows": rows}, indent=1))
    if args.plot:
        plot(args.plot, {args.label: rows, **{lbl: json.loads(Path(f).read_text())["rows"]
                                                   for lbl, f in (c.split("=", 1) for c in args.compare)}})


def plot(path, runs):
    """µs/step per link against links, log x: a line per link kind (colour) and run (solid: the
    first run, dashed: the others)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for r, (label, rows) in enumerate(runs.items()):
        for c, modes in enumerate(sorted({row["modes"] for row in rows})):
            pts = sorted((row["links"], row["us_per_step"] / row["links"]) for row in rows if row["modes"] == modes)
            ax.plot(*zip(*pts), "o-" if r == 0 else "s--", color=f"C{c}", alpha=1.0 if r == 0 else 0.6,
                    label=f"{f'{modes} modes' if modes else 'rigid'}, {label}")
    ax.set_xscale("log", base=2)
    links = sorted({row["links"] for rows in runs.values() for row in rows})
    ax.set_xticks(links, [str(k) for k in links])
    ax.minorticks_off()
    ax.set_xlabel("links in the chain")
    ax.set_ylabel("µs per step per link")
    ax.set_ylim(bottom=0)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("generalised-α step cost of a chain of 3-D links (dt 1e-3, 200 steps)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


if __name__ == "__main__":
    main()
