"""Prescribed motions θ(t) of driven joints."""
from __future__ import annotations

import numpy as np


def constant_speed(speed: float):
    return lambda t: speed * t


def spin_up(omega: float, T: float):
    """Kane, Ryan & Banerjee (1987): θ = (Ω/T)[t²/2 + (T/2π)²(cos(2πt/T) − 1)] for t ≤ T,
    θ = Ω (t − T/2) after (docs/design.md section 4)."""
    def theta(t):
        if t <= T:
            return omega / T * (t * t / 2 + (T / (2 * np.pi)) ** 2 * (np.cos(2 * np.pi * t / T) - 1))
        return omega * (t - T / 2)
    return theta


def make_drive(spec: dict | None, where: str):
    from contracts.errors import InputError
    if spec is None:
        return None
    if "profile" in spec:
        if "omega" not in spec or "T" not in spec:
            raise InputError(f"{where}.drive", spec, "profile 'spin-up' needs omega (rad/s) and T (s)")
        return spin_up(spec["omega"], spec["T"])
    if "speed" in spec:
        return constant_speed(spec["speed"])
    raise InputError(f"{where}.drive", spec, "needs speed = <rad/s> or profile = 'spin-up'")
