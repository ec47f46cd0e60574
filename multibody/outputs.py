"""What only a run's written results need, added to its History after the integration: joint
reactions and drive power (reactions.py), the multipliers' names, and the signals of sensors of
kinds other than position (sensor_signals.py)."""
from __future__ import annotations

from dataclasses import replace

from .history import History
from .model import build_model
from .reactions import drive_power, multiplier_names, reactions
from .sensor_signals import signals


def with_outputs(scene, roms: dict, history: History) -> History:
    """`history` with what only the written results need: its joints' reactions, the drives'
    power, the multipliers' names and the sensors' other kinds (sensor_signals.py). They cost
    about as much as the integration, so the error estimate's runs skip them."""
    model = build_model(scene, roms)
    system = model.system
    t, X, L = history.t, history.coordinates, history.multipliers
    bodies = [b.name for b in system.bodies]
    return replace(history, reactions=reactions(system, t, X, L, bodies), drive_power=drive_power(system, t, X, L),
                   multiplier_names=multiplier_names(system, bodies),
                   signals=signals(scene, model, t, X, history.velocities))
