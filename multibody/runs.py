"""Runs remembered by what determines them, so that a chain of models integrates each distinct
run once. An accuracy target's models (ffrf/accuracy_target.py) share many: a model with dt
halved has its predecessor's run as its own run at 2·dt, a model with twice the modes is its
predecessor's modes companion, a stiffened one its model-form companion, one with half the
element size has its predecessor as its mesh estimate's 2×-coarser run.

A run is determined by the scene's data other than its [accuracy] table, at the step it runs
with (fixed steps: dt × step_factor; step-size control: its tolerance × step_factor²,
multibody/simulate.py), and by the content hashes of its ROMs.
"""
from __future__ import annotations

import copy
import json

from contracts.scene import Scene

from .history import History
from .simulate import simulate


def run_key(scene: Scene, roms: dict, step_factor: float = 1.0) -> str:
    data = copy.deepcopy({k: v for k, v in scene.data.items() if k != "accuracy"})
    solver = data["solver"]
    if solver["adaptive"]:
        solver["step_tolerance"] *= step_factor ** 2
    else:
        solver["dt"] *= step_factor
    hashes = {name: rom.input_hash for name, rom in sorted(roms.items())}
    return json.dumps([data, hashes], sort_keys=True, default=str)


class Runs:
    """simulate() through a memo of the runs done (in memory, for one process)."""

    def __init__(self):
        self._done: dict[str, History] = {}
        self.reused = 0                    # runs answered from the memo

    def simulate(self, scene: Scene, roms: dict, progress=None, step_factor: float = 1.0) -> History:
        key = run_key(scene, roms, step_factor)
        if key in self._done:
            self.reused += 1
            if progress is not None:
                progress.say("  the same run as an earlier model's: reused")
            return self._done[key]
        history = simulate(scene, roms, progress, step_factor=step_factor)
        self._done[key] = history
        return history
