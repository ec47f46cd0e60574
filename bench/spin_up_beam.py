"""Spin-up beam (Kane, Ryan & Banerjee 1987; docs/design.md section 4) at Ω_s = 4, 6, 10 rad/s:
linear FFRF with and without geometric stiffening against the planar corotational beam of
tests/reference/corotational_beam.py (geometrically nonlinear, shares no code with ffrf).

    .venv/bin/python bench/spin_up_beam.py          # writes docs/spin_up/spin_up_omega<Ω>.png
    .venv/bin/python bench/spin_up_beam.py --out /tmp/spin_up    # the plots elsewhere

The FFRF runs use scenes/spin_up_beam_stiffened.toml (seed's planar beam elements, 20
elements, 4 modes, dt = 1e-3 s) with only Ω_s and the stiffening knob changed, and the solid
route (scenes/spin_up_beam.toml with stiffening, P2 bar, 4 Craig–Bampton modes) at 6 rad/s.
Prints a Markdown table (peak |tip deflection| in the hub frame over 0–20 s, and the largest
difference from the reference over 0–20 s relative to its peak) for bench/RESULTS.md.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from harness import ROOT, md_head, md_row

sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from ffrf.pipeline import body_roms  # noqa: E402
from contracts.scene import load_scene  # noqa: E402
from contracts.errors import SimulationError  # noqa: E402
from multibody.simulate import simulate  # noqa: E402
from reference.corotational_beam import spin_up  # noqa: E402

OMEGAS = (4.0, 6.0, 10.0)
OUT = ROOT / "docs" / "spin_up"


def hub_frame_tip(history) -> tuple[np.ndarray, np.ndarray]:
    """Tip deflection across the hub's rotating x axis (m), from the tip sensor and θ."""
    tip, th = history.sensors["tip"], history.coordinates[:, 2]
    return history.t, -np.sin(th) * tip[:, 0] + np.cos(th) * tip[:, 1]


def ffrf_run(scene_file: str, omega: float, stiffening: bool, build: Path):
    scene = load_scene(ROOT / scene_file)
    scene.data["bodies"][0]["reduction"]["geometric_stiffening"] = stiffening
    scene.data["joints"][0]["drive"]["omega"] = omega
    if not stiffening:                    # show the divergence the run would stop at (10 % of L)
        scene.data["solver"]["max_deflection"] = 1e300
    t0 = time.perf_counter()
    try:
        t, w = hub_frame_tip(simulate(scene, body_roms(scene, build)))
    except SimulationError as e:          # a diverging run may still stop (non-finite state)
        print(f"  {scene_file} Ω = {omega} stiffening = {stiffening}: {e}")
        return None, None, time.perf_counter() - t0
    return t, w, time.perf_counter() - t0


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=OUT, help="folder of the plots (default: docs/spin_up)")
    out = p.parse_args(argv).out
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for omega in OMEGAS:
            tr, wr = spin_up(omega)
            ref_peak = np.abs(wr).max()
            fig, ax = plt.subplots(figsize=(7, 4))
            ax.plot(tr, wr, "k-", lw=2.5, alpha=0.4, label="corotational reference (nonlinear)")
            runs = [("scenes/spin_up_beam_stiffened.toml", True, "FFRF beam, with stiffening", "C0-"),
                    ("scenes/spin_up_beam_stiffened.toml", False, "FFRF beam, linear (no stiffening)", "C3--")]
            if omega == 6.0:
                runs.insert(1, ("scenes/spin_up_beam.toml", True, "FFRF solid P2, with stiffening", "C2:"))
            for k, (scene_file, stiff, label, style) in enumerate(runs):
                t, w, wall = ffrf_run(scene_file, omega, stiff, Path(tmp) / f"{omega}_{k}")
                if t is None:
                    rows.append((omega, label, "stopped", "", f"{wall:.1f}"))
                    continue
                err = np.abs(np.interp(tr, t, w) - wr).max() / ref_peak
                dev = f"{100 * err:.2f} %" if err < 1 else f"diverges: deflection > 10 × reference peak from t = " \
                    f"{t[np.argmax(np.abs(w) > 10 * ref_peak)]:.1f} s"
                rows.append((omega, label, f"{np.abs(w).max():.4g}", dev, f"{wall:.1f}"))
                ax.plot(t, np.clip(w, -5, 5), style, lw=1.2, label=label)
            rows.append((omega, "corotational reference", f"{ref_peak:.4g}", "", ""))
            ax.set_ylim(-1.5 * ref_peak - 0.05, 1.5 * ref_peak + 0.05)
            ax.set_xlabel("t (s)")
            ax.set_ylabel("tip deflection in the hub frame (m)")
            ax.set_title(f"Spin-up beam, Ω_s = {omega:g} rad/s, T_s = 15 s")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, loc="lower right")
            fig.tight_layout()
            fig.savefig(out / f"spin_up_omega{omega:g}.png", dpi=110)
            plt.close(fig)
    print("\n".join(md_head(["Ω_s (rad/s)", "model", "peak tip deflection (m)",
                              "max deviation from reference / its peak", "wall (s)"])))
    for r in rows:
        print(md_row(r))


if __name__ == "__main__":
    main()
