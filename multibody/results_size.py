"""The most disk a results folder can take, known before the run (at load time, once the ROMs
and so the bodies' shapes are known), so that a run that cannot fit is refused before hours of
integration, not when its last file is written.

Upper bounds: VTU frames as if not compressed (float32 points and point data, int32
connectivity, base64 text: x 4/3), results.h5 and sensors.csv from their per-step rows, the
plots at PLOT_BYTES each. The folder is written beside the previous one (multibody/results.py,
all or nothing), so the previous results' size does not count as free.
"""
from __future__ import annotations

import numpy as np

BASE64 = 4.0 / 3.0
FRAME_OVERHEAD = 4096             # XML and headers of a VTU file
PLOT_BYTES = 400_000              # a PNG plot at 110 dpi (they measure 70-120 kB)
PLOTS = 5                         # sensors, deflection, energy, reactions, constraints (multibody/results.py)
CSV_NUMBER = 25                   # a %.17g number and its comma


def frame_bytes(shape) -> float:
    """At most the bytes of one VTU frame of a multibody.shapes.Shape."""
    n, (c, k) = len(shape.points), shape.cells.shape
    values = n * (3 + 3 + (1 if shape.stress_modes is not None else 0)) * 4     # points, displacement, von Mises
    cells = c * (k + 1) * 4 + c                                                  # connectivity, offsets, types
    return BASE64 * (values + cells) + FRAME_OVERHEAD


def results_bytes(shapes: dict, frames: int, steps: int, coordinates: int, multipliers: int, sensors: int,
                  modes: dict, joints: int = 0, signal_columns: int = 0) -> float:
    """At most the bytes of a results folder: `frames` frames of every shape ({body: Shape}),
    and `steps` rows of `coordinates` coordinates and velocities, `multipliers`, `sensors`
    sensors (position and deflection), each body's frame and `modes` ({body: m}), each joint's
    reaction (force, torque) and drive power, and the sensors' `signal_columns` (other kinds)."""
    per_step = (2 * coordinates + multipliers + 8 + 6 * sensors + sum(3 + 9 + m for m in modes.values())
                + 7 * joints + signal_columns)
    animation = frames * sum(frame_bytes(s) for s in shapes.values())
    csv = CSV_NUMBER * (1 + 6 * sensors + signal_columns) * steps
    return float(animation + 8 * per_step * steps + csv + PLOTS * PLOT_BYTES
                 + 1000 * np.ceil(frames * len(shapes) / 10))                   # PVD and manifest entries
