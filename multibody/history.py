"""The record of a simulation run: what the solver fills in and `multibody.results` writes out.

`History` holds N output steps of the whole system (generalized coordinates, velocities,
Lagrange multipliers, energies, constraint residual, sensors) and one `BodyTrack` per body
(frame position, rotation and modal coordinates, for animation). `check_history` returns a
copy with every array coerced to float and checked for shape, raising a one-line InputError
naming the field. numpy only.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from contracts.errors import InputError

ENERGY_KEYS = ("kinetic", "potential", "elastic", "total")


@dataclass(eq=False)
class BodyTrack:            # one body's motion, for animation
    name: str
    rom: object             # contracts.rom.ROM of a flexible body (or a rigid ROM with no nodes); None if no mesh
    R: np.ndarray           # (N, 3) world position of the body frame origin
    A: np.ndarray           # (N, 3, 3) rotation matrix body -> world
    q: np.ndarray           # (N, m) modal coordinates (m = 0 for rigid)


@dataclass(eq=False)
class History:
    t: np.ndarray                     # (N,)
    coordinates: np.ndarray           # (N, n) generalized coordinates
    velocities: np.ndarray            # (N, n)
    multipliers: np.ndarray           # (N, nc) Lagrange multipliers
    coordinate_names: list            # n strings, e.g. "rod.R.x", "rod.p.0", "rod.q.3"
    energy: dict                      # "kinetic", "potential", "elastic", "total" -> (N,)
    constraint_residual: np.ndarray   # (N,) max |Φ| on positions
    sensors: dict                     # sensor name -> (N, 3) world position
    bodies: list                      # BodyTrack per body
    deflections: dict = field(default_factory=dict)   # sensor name -> (N, 3) elastic deflection, body
                                                      # axes (sensors on flexible bodies)
    rejected_steps: int = 0           # steps the step-size control took again shorter (adaptive runs)
    reactions: dict = field(default_factory=dict)     # joint name -> {"force", "torque": (N, 3) world,
                                                      # about the joint's point; "on": the body} (reactions.py)
    drive_power: dict = field(default_factory=dict)   # driven joint name -> (N,) W into the system
    multiplier_names: list = field(default_factory=list)  # nc strings "<joint>.<row>", "<body>.|p|" (or none)
    signals: dict = field(default_factory=dict)       # sensor name -> sensor_signals.Signal (kinds other
                                                      # than position)


# ---------------------------------------------------------------- checks

def _array(value, what: str, shape: tuple) -> np.ndarray:
    """`value` as a float array of `shape` (None matches any size)."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(what, f"<{type(value).__name__}>", f"allowed: a numeric array of shape {_fmt(shape)}") \
            from None
    if a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape)):
        raise InputError(f"{what} shape", a.shape, f"allowed: {_fmt(shape)}")
    return a


def _fmt(shape: tuple) -> str:
    return "(" + ", ".join("any" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"


_FORBIDDEN = set('/,"\\') | {chr(c) for c in range(32)} | {"\x7f"}


def _name(value, what: str) -> str:
    """A body or sensor name: used as a CSV column prefix and an HDF5 member name."""
    if not isinstance(value, str) or not value.strip() or value in (".", "..") or _FORBIDDEN & set(value):
        raise InputError(what, value if isinstance(value, str) else f"<{type(value).__name__}>",
                         "allowed: a non-empty string without '/', ',', '\"', '\\' or control characters")
    return value


def _unique(names: list, what: str):
    seen = set()
    for n in names:
        if n in seen:
            raise InputError(what, n, "must be unique")
        seen.add(n)


def check_history(h: History) -> History:
    """A checked copy of `h`: N steps with finite, strictly increasing t; every per-step array
    with N rows; names unique. Values other than t may be non-finite (a diverged run is still
    worth looking at)."""
    if not isinstance(h, History):
        raise InputError("history", type(h).__name__, "allowed: a multibody.history.History")
    t = _array(h.t, "history.t", (None,))
    N = t.size
    if N == 0:
        raise InputError("history.t", "0 steps", "allowed: at least one step")
    if not np.isfinite(t).all():
        raise InputError("history.t", f"{int((~np.isfinite(t)).sum())} non-finite value(s)", "allowed: finite")
    if N > 1 and not (np.diff(t) > 0).all():
        raise InputError("history.t", f"decreases or repeats at step {int(np.argmin(np.diff(t) > 0)) + 1}",
                         "allowed: strictly increasing")
    coords = _array(h.coordinates, "history.coordinates", (N, None))
    n = coords.shape[1]
    names = list(h.coordinate_names)
    if len(names) != n or not all(isinstance(s, str) for s in names):
        raise InputError("history.coordinate_names", f"{len(names)} entries", f"allowed: {n} strings")
    energy = dict(h.energy) if isinstance(h.energy, dict) else None
    if energy is None:
        raise InputError("history.energy", f"<{type(h.energy).__name__}>", "allowed: a dict")
    missing = [k for k in ENERGY_KEYS if k not in energy]
    if missing:
        raise InputError("history.energy", missing[0], "required keys: " + ", ".join(ENERGY_KEYS))
    sensors = h.sensors if isinstance(h.sensors, dict) else None
    if sensors is None:
        raise InputError("history.sensors", f"<{type(h.sensors).__name__}>", "allowed: a dict")
    bodies = [_body(b, N, i) for i, b in enumerate(h.bodies)]
    multipliers = _array(h.multipliers, "history.multipliers", (N, None))
    _unique([b.name for b in bodies], "history.bodies name")
    return replace(
        h, t=t, coordinates=coords, velocities=_array(h.velocities, "history.velocities", (N, n)),
        multipliers=multipliers, coordinate_names=names, multiplier_names=_multiplier_names(h, multipliers),
        energy={_name(k, "history.energy key"): _array(v, f"history.energy.{k}", (N,)) for k, v in energy.items()},
        constraint_residual=_array(h.constraint_residual, "history.constraint_residual", (N,)),
        sensors={_name(k, "history.sensors name"): _array(v, f"history.sensors.{k}", (N, 3))
                 for k, v in sensors.items()},
        deflections=_deflections(h.deflections, sensors, N),
        reactions={_name(k, "history.reactions name"): {"force": _array(v["force"], f"history.reactions.{k}.force", (N, 3)),
                                                        "torque": _array(v["torque"], f"history.reactions.{k}.torque", (N, 3)),
                                                        "on": str(v["on"])} for k, v in dict(h.reactions).items()},
        drive_power={_name(k, "history.drive_power name"): _array(v, f"history.drive_power.{k}", (N,))
                     for k, v in dict(h.drive_power).items()},
        signals={_name(k, "history.signals name"): replace(v, values=_array(v.values, f"history.signals.{k}",
                                                                            (N, len(v.components))))
                 for k, v in dict(h.signals).items()},
        bodies=bodies)


def _multiplier_names(h: History, multipliers: np.ndarray) -> list:
    names = list(h.multiplier_names)
    if names and (len(names) != multipliers.shape[1] or not all(isinstance(s, str) for s in names)):
        raise InputError("history.multiplier_names", f"{len(names)} entries",
                         f"allowed: none or {multipliers.shape[1]} strings")
    return names


def _deflections(deflections, sensors: dict, N: int) -> dict:
    if not isinstance(deflections, dict):
        raise InputError("history.deflections", f"<{type(deflections).__name__}>", "allowed: a dict")
    for k in deflections:
        if k not in sensors:
            raise InputError("history.deflections name", k, "allowed: a sensor of history.sensors")
    return {k: _array(v, f"history.deflections.{k}", (N, 3)) for k, v in deflections.items()}


def _body(b, N: int, i: int) -> BodyTrack:
    if not isinstance(b, BodyTrack):
        raise InputError(f"history.bodies[{i}]", type(b).__name__, "allowed: a multibody.history.BodyTrack")
    name = _name(b.name, f"history.bodies[{i}].name")
    where = f"history.bodies.{name}"
    q = _array(b.q, f"{where}.q", (N, None))
    rom = b.rom
    if rom is not None:
        modes = getattr(rom, "modes", None)
        if modes is None or np.ndim(modes) != 2:
            raise InputError(f"{where}.rom", f"<{type(rom).__name__}>", "allowed: an contracts.rom.ROM or None")
        if modes.shape[1] != q.shape[1]:
            raise InputError(f"{where}.q shape", q.shape, f"allowed: ({N}, {modes.shape[1]}) (modes of its ROM)")
    return replace(b, name=name, R=_array(b.R, f"{where}.R", (N, 3)), A=_array(b.A, f"{where}.A", (N, 3, 3)), q=q)
