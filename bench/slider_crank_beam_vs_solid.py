"""Flexible slider-crank (Simeon 1996; docs/design.md section 4): the rod as the seed's beam elements
(scenes/slider_crank_beam.toml) against the rod as a P2 solid (scenes/slider_crank.toml), side by
side in one run: ROM build time, integration wall time, midpoint deflection.

    .venv/bin/python bench/slider_crank_beam_vs_solid.py            # full 0.1 s, appends to bench/RESULTS.md
    .venv/bin/python bench/slider_crank_beam_vs_solid.py --t-end 0.01 --no-results   # a quick look

Both scenes run through ffrf.simulation.simulate_scene with a fresh build directory each (so the
ROM build is timed cold). The deflection is model-independent: the distance of the rod's
midpoint from the chord through its joints A and B (sensors rod_A, rod_mid, rod_B, world frame),
positive to the left of A→B. A short warm-up run of each scene first keeps one-off start-up
costs (imports, JIT compilation in multibody) out of the integration times. Writes
bench/slider_crank_beam_vs_solid.png and, unless --no-results, replaces or appends its own
section of bench/RESULTS.md (other sections untouched).
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from harness import ROOT, command_line, machine, write_section

sys.path.insert(0, str(ROOT))

from contracts.files import atomic_path  # noqa: E402
from ffrf.pipeline import body_roms  # noqa: E402
from ffrf.simulation import simulate_scene  # noqa: E402
from contracts.scene import load_scene  # noqa: E402

SECTION = "## Slider-crank: beam vs solid rod"
MODELS = {"solid": ("scenes/slider_crank.toml", "A", "B"), "beam": ("scenes/slider_crank_beam.toml", "start", "end")}


def scene_for(model: str, t_end: float, elements: int | None = None):
    path, a, b = MODELS[model]
    scene = load_scene(ROOT / path)
    scene.data["scene"]["t_end"] = t_end
    if elements is not None:
        scene.body("rod")["elements"] = elements
    scene.data["sensors"] += [{"name": "rod_A", "body": "rod", "point": a},
                              {"name": "rod_B", "body": "rod", "point": b}]
    return scene


def read_sensors(csv: Path) -> dict:
    with open(csv) as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
    out = {"t": data[:, 0]}
    for j, name in enumerate(header[1:], start=1):
        s, c = name.rsplit(".", 1)
        out.setdefault(s, np.zeros((len(data), 3)))[:, "xyz".index(c)] = data[:, j]
    return out


def deflection(s: dict) -> np.ndarray:
    """Signed distance of rod_mid from the chord rod_A -> rod_B (x–y plane)."""
    d = s["rod_B"][:, :2] - s["rod_A"][:, :2]
    r = s["rod_mid"][:, :2] - s["rod_A"][:, :2]
    return (d[:, 0] * r[:, 1] - d[:, 1] * r[:, 0]) / np.linalg.norm(d, axis=1)


def run(model: str, t_end: float, tmp: Path, warmup_steps: int, elements: int | None = None, rounds: int = 1) -> dict:
    tag = model + ("" if elements is None else f"_{elements}")
    build, out = tmp / f"build_{tag}", tmp / f"out_{tag}"
    t0 = time.perf_counter()
    roms = body_roms(scene_for(model, t_end, elements), build)
    t_rom = time.perf_counter() - t0
    warm = scene_for(model, t_end, elements)
    warm.data["scene"]["t_end"] = warmup_steps * warm.data["solver"]["dt"]
    t0 = time.perf_counter()
    if warmup_steps:
        simulate_scene(warm, tmp / f"warm_{tag}", build)
    t_warm = time.perf_counter() - t0
    best = None
    for _ in range(rounds):                                  # the fastest of `rounds` identical runs
        summary = simulate_scene(scene_for(model, t_end, elements), out, build)
        best = summary if best is None or summary["simulate_s"] < best["simulate_s"] else best
    summary = best
    s = read_sensors(out / "sensors.csv")
    from multibody.planar import in_plane_modes
    rom = roms["rod"]
    return {"model": model, "rom_s": t_rom, "warmup_s": t_warm, "wall_s": summary["wall_s"],
            "simulate_s": summary["simulate_s"], "steps": summary["steps"],
            "max_constraint_violation": summary["max_constraint_violation"],
            "modes_3d": rom.n_modes, "in_plane_hz": in_plane_modes(rom).frequencies_hz.tolist(),
            "rom_nodes": rom.n_nodes, "elements": warm.body("rod").get("elements"), "dt": warm.data["solver"]["dt"],
            "t": s["t"], "deflection": deflection(s), "slider_x": s["slider"][:, 0]}


def plot(path: Path, runs: dict, stats: dict):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    for model, style in (("solid", "-"), ("beam", "--")):
        r = runs[model]
        label = (f"{model}: {r['modes_in_plane']} in-plane modes "
                 f"({', '.join(f'{f:.0f}' for f in r['in_plane_hz'])} Hz), sim {r['simulate_s']:.1f} s")
        ax.plot(r["t"], 1e3 * r["deflection"], style, lw=1.2, label=label)
    ax.set_ylabel("rod midpoint deflection (mm)")
    ax.set_title("Flexible slider-crank (Simeon 1996): rod as beam elements vs P2 solid")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax2.plot(runs["beam"]["t"], 1e3 * (runs["beam"]["deflection"] - runs["solid"]["deflection"]), "k-", lw=0.8)
    ax2.set_ylabel("beam − solid (mm)")
    ax2.set_xlabel("t (s)")
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)


def compare(runs: dict) -> dict:
    b, s = runs["beam"], runs["solid"]
    assert np.allclose(b["t"], s["t"])
    diff = b["deflection"] - s["deflection"]
    peak = np.max(np.abs(s["deflection"]))
    return {"max_deflection_solid_mm": 1e3 * peak, "max_deflection_beam_mm": 1e3 * np.max(np.abs(b["deflection"])),
            "max_diff_mm": 1e3 * np.max(np.abs(diff)), "max_diff_rel": float(np.max(np.abs(diff)) / peak),
            "rms_diff_rel": float(np.sqrt(np.mean(diff**2)) / np.sqrt(np.mean(s["deflection"] ** 2))),
            "max_slider_diff_m": float(np.max(np.abs(b["slider_x"] - s["slider_x"]))),
            "sim_ratio": b["simulate_s"] / s["simulate_s"], "rom_ratio": b["rom_s"] / s["rom_s"]}


def report(runs: dict, stats: dict, info: dict, command: str, t_end: float, warmup: int, sweep: dict,
           rounds: int) -> str:
    load = ", ".join(f"{x:.2f}" for x in info["load"])
    lines = [SECTION, "",
             f"- date: {datetime.now(timezone.utc).isoformat(timespec='seconds')}",
             f"- machine: {info['nproc']} cores, {info['model']}, Linux {info['kernel']}, Python {info['python']}; "
             f"repo at `{info['commit']}`; load average before: {load}",
             f"- command: `{command}`",
             f"- scenes: `scenes/slider_crank.toml` (rod: P2 solid, h = 4 mm) and `scenes/slider_crank_beam.toml` "
             f"(rod: {runs['beam']['elements']} planar beam elements), both generalised-α, dt = "
             f"{runs['beam']['dt']:g} s, t = 0…{t_end:g} s, same in-plane mode content; fresh build directory each "
             f"(ROM build timed cold)",
             f"- times: ROM build cold; warm-up = the first {warmup} steps in a fresh build of the scene's multibody "
             "model (the first scene of the process pays the one-off compilation of multibody's kernels there); "
             f"integration and total wall (simulate_scene: ROM check, model, integration, results) are the fastest "
             f"of {rounds} identical runs",
             "- deflection: distance of the rod midpoint from the chord through its joints A, B (world sensors)",
             "- plot: `bench/slider_crank_beam_vs_solid.png`", "",
             "| rod model | ROM build s | in-plane modes (Hz) | ROM nodes | steps | warm-up s | integration s "
             "| total wall s | max constraint violation m | max deflection mm |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for model in ("solid", "beam"):
        r = runs[model]
        lines.append(f"| {model} | {r['rom_s']:.2f} | {', '.join(f'{f:.2f}' for f in r['in_plane_hz'])} | "
                     f"{r['rom_nodes']} | {r['steps']} | {r['warmup_s']:.1f} | {r['simulate_s']:.2f} | {r['wall_s']:.2f} | "
                     f"{r['max_constraint_violation']:.1e} | {abs(r['max_abs_deflection_mm']):.4f} |")
    lines += ["",
              f"Beam / solid: ROM build **{stats['rom_ratio']:.3f}x**, integration **{stats['sim_ratio']:.2f}x** "
              f"(same multibody code and number of in-plane modes, so the same work per step). Midpoint deflection: max |beam − solid| = **{stats['max_diff_mm']:.4f} mm** = "
              f"{100 * stats['max_diff_rel']:.2f} % of the solid's peak {stats['max_deflection_solid_mm']:.4f} mm "
              f"(RMS difference {100 * stats['rms_diff_rel']:.2f} % of the solid's RMS); slider positions differ "
              f"by at most {stats['max_slider_diff_m']:.2e} m.", ""]
    fb, fs = runs["beam"]["in_plane_hz"][0], runs["solid"]["in_plane_hz"][0]
    lines += [f"Reading: the difference oscillates at the first mode's period with an envelope growing linearly "
              f"in time, a phase drift: the beam's first in-plane frequency is {100 * (fb / fs - 1):.3f} % above the "
              f"solid's (Euler–Bernoulli has no shear and no rotary inertia of bending; the solid has both)."]
    if sweep:
        finest = max(sweep)
        f_fine = sweep[finest]["in_plane_hz"][0]
        lines[-1] += (f" That is the model, not the discretisation: {runs['beam']['elements']} elements are "
                      f"within {100 * abs(fb / f_fine - 1):.4f} % of {finest} elements in f1.")
    lines.append("")
    if sweep:
        peak = np.max(np.abs(runs["solid"]["deflection"]))
        lines += ["The price in accuracy, beam elements (same scene, 2 in-plane modes; the last column against "
                  "the solid rod):", "",
                  "| beam elements | in-plane modes (Hz) | ROM build s | integration s | max deflection mm "
                  "| max abs(beam − solid) mm | % of the solid's peak |", "|---|---|---|---|---|---|---|"]
        for n, r in sorted(sweep.items()):
            d = np.max(np.abs(r["deflection"] - runs["solid"]["deflection"]))
            lines.append(f"| {n} | {', '.join(f'{f:.2f}' for f in r['in_plane_hz'])} | {r['rom_s']:.3f} | "
                         f"{r['simulate_s']:.1f} | {1e3 * np.max(np.abs(r['deflection'])):.4f} | {1e3 * d:.4f} | "
                         f"{100 * d / peak:.2f} |")
        lines.append("")
    return "\n".join(lines) + "\n"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--t-end", type=float, default=0.1)
    p.add_argument("--warmup-steps", type=int, default=100)
    p.add_argument("--rounds", type=int, default=3, help="integrations of each scene; the fastest is reported")
    p.add_argument("--png", default=str(ROOT / "bench" / "slider_crank_beam_vs_solid.png"))
    p.add_argument("--no-results", action="store_true", help="do not write bench/RESULTS.md")
    p.add_argument("--json", help="also write the numbers to this JSON file")
    p.add_argument("--elements", default="2,4,16", help="beam element counts of the accuracy sweep besides "
                   "the scene's (comma-separated; '' for none)")
    args = p.parse_args(argv)
    info = machine()
    runs = {}
    with tempfile.TemporaryDirectory(prefix="ffrf-sc-bench-") as tmp:
        for model in ("solid", "beam"):
            print(f"{model}: building the ROM and integrating 0…{args.t_end:g} s", file=sys.stderr, flush=True)
            runs[model] = run(model, args.t_end, Path(tmp), args.warmup_steps, rounds=args.rounds)
            r = runs[model]
            r["modes_in_plane"] = len(r["in_plane_hz"])
            r["max_abs_deflection_mm"] = 1e3 * float(np.max(np.abs(r["deflection"])))
            print(f"  ROM {r['rom_s']:.2f} s, integration {r['simulate_s']:.1f} s, max deflection "
                  f"{r['max_abs_deflection_mm']:.4f} mm", file=sys.stderr, flush=True)
        sweep = {runs["beam"]["elements"]: runs["beam"]}
        for n in [int(x) for x in args.elements.split(",") if x.strip()]:
            print(f"beam, {n} elements", file=sys.stderr, flush=True)
            sweep[n] = run("beam", args.t_end, Path(tmp), 0, n)
    stats = compare(runs)
    plot(Path(args.png), runs, stats)
    command = command_line(__file__, argv)
    text = report(runs, stats, info, command, args.t_end, args.warmup_steps, sweep, args.rounds)
    print(text)
    if not args.no_results:
        write_section(ROOT / "bench" / "RESULTS.md", text)
    if args.json:
        slim = {m: {k: v for k, v in r.items() if not isinstance(v, np.ndarray)} for m, r in runs.items()}
        slim["sweep"] = {n: {k: v for k, v in r.items() if not isinstance(v, np.ndarray)} for n, r in sweep.items()}
        Path(args.json).write_text(json.dumps({"runs": slim, "stats": stats, "machine": info}, indent=1))


if __name__ == "__main__":
    main()
