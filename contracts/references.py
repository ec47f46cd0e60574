"""Cross-references of a scene, checked when it is loaded, before anything is meshed or reduced:
the bodies, interfaces and points that joints, forces and sensors name, a Craig–Bampton frame,
the interfaces of reference conditions, and what a planar scene allows.

A body's sites are known from the scene alone (a solid's `interfaces` and `points`; a beam's
start, end, mid and interior centreline vertices), except for a body given as a ROM file,
whose interfaces are read from that file.
"""
from __future__ import annotations

import math

from .errors import InputError, did_you_mean
from .joint_kinds import KINDS, PLANAR
from .primitives import outside


def _unknown(where: str, ref, what: str, allowed, word=None, prefix: str = "") -> InputError:
    """The error for `ref`, whose part `word` (default: all of it) names none of `allowed`;
    the suggestion is written as `prefix` + the closest allowed name."""
    allowed = sorted(allowed)
    hint = did_you_mean(ref if word is None else word, allowed).replace("'", f"'{prefix}", 1)
    return InputError(where, ref, f"unknown {what}; {hint}allowed: {', '.join(allowed) or 'none'}")


def body_sites(b: dict, resolve) -> set:
    """The interface and point names a joint, force or sensor may use on body `b`."""
    points = set(b.get("points", {}))
    if "rom" in b:
        from .rom import read_rom
        return set(read_rom(resolve(b["rom"])).interfaces) | points
    if b["type"] == "rigid" and "mass" in b:
        return points
    if b["model"] == "beam":
        inner = range(1, max(len(b.get("centerline", [])) - 1, 1))
        return {"start", "end", "mid"} | {f"vertex{i}" for i in inner} | points
    return set(b.get("interfaces", {})) | points


def check_references(data: dict, resolve):
    """Raise InputError for the first reference in `data` (a validated scene) that names
    nothing, or for a joint a planar scene cannot hold."""
    bodies = {b["name"]: b for b in data["bodies"]}
    sites = {name: body_sites(b, resolve) for name, b in bodies.items()}

    def site(ref: str, where: str, ground: bool = True):
        if ground and ref == "ground":
            return
        name, _, sub = ref.partition(".")
        if name not in bodies:
            raise _unknown(where, ref, "body", (["ground"] if ground else []) + list(bodies), word=name)
        if sub and sub not in sites[name]:
            raise _unknown(where, ref, f"interface or point of '{name}'", sites[name], word=sub, prefix=f"{name}.")

    for b in data["bodies"]:
        _check_reduction(b)
    planar = data["scene"]["planar"]
    for k, j in enumerate(data["joints"]):
        for ref in j["bodies"]:
            site(ref, f"joints[{k}].bodies")
        _check_joint_kind(j, k, planar)
    for k, f in enumerate(data["forces"]):
        if "at" in f:
            site(f["at"], f"forces[{k}].at", ground=False)
        for ref in f.get("bodies", []):
            site(ref, f"forces[{k}].bodies")
    for s in data["sensors"]:
        where = f"sensors.{s['name']}"
        if s["body"] not in bodies:
            raise _unknown(f"{where}.body", s["body"], "body", bodies)
        if isinstance(s["point"], str) and s["point"] not in sites[s["body"]]:
            raise _unknown(f"{where}.point", s["point"], f"interface or point of '{s['body']}'", sites[s["body"]])
        if not isinstance(s["point"], str):
            _check_inside(bodies[s["body"]], s["point"], f"{where}.point")
    for b in data["bodies"]:
        for name, p in b.get("points", {}).items():
            _check_inside(b, p, f"bodies.{b['name']}.points.{name}")
    _check_accuracy(data, bodies)


def _check_inside(b: dict, point, where: str):
    """A point that a flexible solid's mesh must hold (its deflection is read there) lies in its
    box or cylinder: refused here rather than after meshing and reducing."""
    if b["type"] != "flexible" or b.get("model") == "beam" or "geometry" not in b:
        return
    missed = outside(b["geometry"], point)
    if missed is not None:
        raise InputError(where, list(point), f"lies outside body '{b['name']}'; allowed: a point in {missed}")


def _check_accuracy(data: dict, bodies: dict):
    """The sensors an accuracy target names exist and sit on flexible bodies (a rigid body has
    no elastic deflection to estimate); step-size control, which watches those deflections,
    has such a sensor and an implicit method."""
    acc = data["accuracy"]
    sensors = {s["name"]: s for s in data["sensors"]}
    flexible = [n for n, s in sensors.items() if bodies[s["body"]]["type"] == "flexible"]
    for name in acc.get("sensors", []):
        if name not in sensors:
            raise _unknown("accuracy.sensors", name, "sensor", sensors)
        if name not in flexible:
            raise InputError("accuracy.sensors", name, f"is on the rigid body '{sensors[name]['body']}', which has "
                             f"no elastic deflection; allowed: sensors on flexible bodies: "
                             f"{', '.join(flexible) or 'none'}")
    if "target" in acc and not flexible:
        raise InputError("accuracy.target", acc["target"], "needs a [[sensors]] entry on a flexible body (the "
                         "target is on its elastic deflection)")
    solver = data["solver"]
    if solver["adaptive"] and solver["method"] != "generalized-alpha":
        raise InputError("solver.adaptive", True, f"allowed with solver.method = \"generalized-alpha\" only, "
                                                  f"not \"{solver['method']}\"")
    if solver["adaptive"] and not flexible:
        raise InputError("solver.adaptive", True, "needs a [[sensors]] entry on a flexible body (the step is "
                                                  "controlled on the sensors' elastic deflections)")


def _check_reduction(b: dict):
    """A solid's Craig–Bampton frame and reference conditions name its interfaces."""
    red = b.get("reduction")
    if red is None or "rom" in b or b["type"] != "flexible" or b["model"] != "solid":
        return
    where, interfaces = f"bodies.{b['name']}.reduction", b.get("interfaces", {})
    if red["method"] == "craig-bampton" and red.get("frame") not in interfaces:
        raise _unknown(f"{where}.frame", red.get("frame"), "frame interface", interfaces)
    for name in (red.get("fix") or {}) if red["method"] == "modes" else ():
        if name not in interfaces:
            raise _unknown(f"{where}.fix.{name}", name, "interface", interfaces)


def _check_joint_kind(j: dict, k: int, planar: bool):
    kind, axis = j["type"], j["axis"]
    spec = KINDS[kind.removeprefix("planar-")]
    if "drive" in j and not spec.drivable:
        raise InputError(f"joints[{k}].drive", j["drive"], f"a {kind} joint has no angle to drive; allowed on: "
                         f"{', '.join(n for n, s in KINDS.items() if s.drivable)}")
    if spec.axis2 != ("axis2" in j):
        raise InputError(f"joints[{k}].axis2", j.get("axis2"), f"a {kind} joint needs a second axis, perpendicular "
                         f"to axis" if spec.axis2 else f"only a {' or '.join(n for n, s in KINDS.items() if s.axis2)} "
                         f"joint has a second axis")
    if spec.axis2:
        b = j["axis2"]
        if abs(sum(p * q for p, q in zip(axis, b))) > 1e-9 * math.hypot(*axis) * math.hypot(*b):
            raise InputError(f"joints[{k}].axis2", b, f"must be perpendicular to axis = {axis}")
    if not planar:
        if kind.startswith("planar-"):
            raise InputError(f"joints[{k}].type", kind, "planar joints need scene.planar = true")
        return
    kind = kind.removeprefix("planar-")
    if kind not in PLANAR:
        raise InputError(f"joints[{k}].type", j["type"], f"allowed in a planar scene: {', '.join(PLANAR)}")
    in_plane = (axis[0] ** 2 + axis[1] ** 2) ** 0.5
    if kind == "revolute" and in_plane > 1e-12 * sum(c * c for c in axis) ** 0.5:
        raise InputError(f"joints[{k}].axis", axis, "a planar revolute joint turns about z: [0, 0, 1]")
    if kind == "prismatic" and in_plane == 0:
        raise InputError(f"joints[{k}].axis", axis, "a planar prismatic joint slides in the plane")
