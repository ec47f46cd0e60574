"""Read a results folder of `ffrf simulate` (docs/results-format.md) as named arrays.

    from ffrf.results import load
    r = load("results/demo")
    peak = np.linalg.norm(r.deflections["tip"], axis=1).max()      # m, body axes

The folder is checked against its manifest first (every file the one the run wrote), so a
folder edited or mixed afterwards is refused in one line rather than read.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from contracts.errors import InputError
from multibody.results import FORMAT_NAME, RESULTS_VERSION, check_manifest
from multibody.sensor_signals import Signal


@dataclass
class Body:
    R: np.ndarray                     # (N, 3) frame origin, world
    A: np.ndarray                     # (N, 3, 3) body -> world
    q: np.ndarray                     # (N, m) modal coordinates


@dataclass
class Results:
    t: np.ndarray                                     # (N,) s
    sensors: dict                                     # name -> (N, 3) world position, m
    deflections: dict                                 # name -> (N, 3) elastic deflection, body axes, m
    signals: dict                                     # name -> sensor_signals.Signal (sensors of other kinds)
    reactions: dict                                   # joint -> {"force" (N, 3) N, "torque" (N, 3) N m, "on"}
    drive_power: dict                                 # joint -> (N,) W
    energy: dict                                      # kinetic, potential, elastic, total -> (N,) J
    multipliers: dict                                 # "<joint>.<row>" | "<body>.|p|" -> (N,)
    estimates: dict                                   # sensor -> {"signal_m", "total_m", "<source>_m", ...}
    bodies: dict                                      # name -> Body
    manifest: dict = field(default_factory=dict)      # manifest.json: the run, the scene, each file


def load(folder) -> Results:
    """The results in `folder`, after checking it against its manifest.json."""
    folder = Path(folder)
    if not (folder / "manifest.json").is_file():
        raise InputError("results folder", str(folder), "has no manifest.json: not a results folder of ffrf "
                         "simulate (or one written before manifests)")
    manifest = check_manifest(folder)
    with h5py.File(folder / "results.h5", "r") as f:
        if f.attrs.get("format") != FORMAT_NAME or int(f.attrs.get("version", 0)) != RESULTS_VERSION:
            raise InputError(f"{folder}/results.h5 version", f.attrs.get("version"),
                             f"allowed: {RESULTS_VERSION} (run the scene again with this ffrf)")
        names = [n.decode() if isinstance(n, bytes) else n for n in f["multiplier_names"][()]]
        lam = f["multipliers"][()]
        return Results(
            t=f["t"][()],
            sensors=_group(f["sensors"]), deflections=_group(f["deflections"]),
            signals={k: Signal(d.attrs["kind"], d.attrs["unit"], d.attrs["components"].split(","), d[()])
                     for k, d in f["signals"].items()},
            reactions={k: {"force": g["force"][()], "torque": g["torque"][()], "on": g.attrs["on"]}
                       for k, g in f["reactions"].items()},
            drive_power=_group(f["drive_power"]), energy=_group(f["energy"]),
            multipliers={n: lam[:, i] for i, n in enumerate(names)},
            estimates={k: dict(g.attrs) for k, g in f["estimates"].items()},
            bodies={k: Body(g["R"][()], g["A"][()], g["q"][()]) for k, g in f["bodies"].items()},
            manifest=manifest)


def _group(g) -> dict:
    return {k: d[()] for k, d in g.items()}
