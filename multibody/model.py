"""Scene + ROMs -> the multibody model: bodies placed in the world, markers, joints, sensors
and the initial state (before it is made consistent with the joints)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ffrf.errors import InputError
from ffrf.rom import ROM
from ffrf.scene import Scene

from .drives import make_drive
from .flexible_body import FlexibleBody
from .joints import make_joint
from .markers import Marker
from .point_location import point_rows
from .rotations import G_bar, cross, from_axis_angle, rotation_matrix
from .system import System


@dataclass
class Model:
    system: System
    roms: list                       # ROM per body, in system order
    sensors: dict                    # name -> Marker
    x0: np.ndarray
    xd0: np.ndarray
    coordinate_names: list


def _marker(ref: str, scene: Scene, index: dict, roms: list, placements: list, where: str) -> Marker:
    """'body.interface' | 'body.point' | 'body' (its body frame origin); 'ground' is handled by the caller."""
    name, _, sub = ref.partition(".")
    if name not in index:
        raise InputError(where, ref, f"unknown body; allowed: ground, {', '.join(index)}")
    i = index[name]
    rom, body = roms[i], scene.bodies[i]
    m = rom.n_modes
    if not sub:
        return Marker(i, np.zeros(3), np.zeros((3, m)), np.zeros((3, m)), ref)
    if sub in rom.interfaces:
        itf = rom.interfaces[sub]
        return Marker(i, np.asarray(itf["center"], float), np.asarray(itf["Phi_t"]), np.asarray(itf["Phi_r"]), ref)
    points = body.get("points", {})
    if sub in points:
        return point_marker(i, rom, points[sub], where, ref)
    allowed = sorted(set(rom.interfaces) | set(points))
    raise InputError(where, ref, f"unknown interface or point of '{name}'; allowed: {', '.join(allowed) or 'none'}")


def point_marker(i: int, rom: ROM, p_geometry, where: str, label: str) -> Marker:
    x = np.asarray(p_geometry, float) - np.asarray(rom.frame["origin_in_geometry"], float)
    m = rom.n_modes
    if m == 0 or rom.n_nodes == 0:
        return Marker(i, x, np.zeros((3, m)), np.zeros((3, m)), label)
    rows = point_rows(rom.nodes, rom.cells, rom.order, rom.modes, x)
    if rows is None:
        raise InputError(where, list(p_geometry), f"lies outside the mesh of body '{rom.name}'")
    return Marker(i, x, rows, np.zeros((3, m)), label)


def build_model(scene: Scene, roms_by_name: dict) -> Model:
    """`roms_by_name`: body name -> ROM (flexible bodies) or a rigid ROM (mass properties only)."""
    data = scene.data
    names = [b["name"] for b in scene.bodies]
    index = {n: i for i, n in enumerate(names)}
    roms = [roms_by_name[n] for n in names]
    bodies = [FlexibleBody(r) for r in roms]
    x0, xd0, coord_names, placements = [], [], [], []
    for b, rom in zip(scene.bodies, roms):
        rot = b.get("rotation", {"axis": [0.0, 0.0, 1.0], "angle": 0.0})
        p0 = from_axis_angle(rot["axis"], rot["angle"])
        A0 = rotation_matrix(p0)
        origin = A0 @ np.asarray(rom.frame["origin_in_geometry"], float)
        R0 = np.asarray(b["position"]) + origin
        w = np.asarray(b["angular_velocity"], float)
        Rd0 = np.asarray(b["velocity"], float) + cross(w, origin)
        pd0 = 0.5 * G_bar(p0).T @ (A0.T @ w)
        m = rom.n_modes
        q0 = np.zeros(m)
        qd0 = np.zeros(m)
        for key, arr in (("initial_modes", q0), ("initial_mode_rates", qd0)):
            if key in b:
                if len(b[key]) > m:
                    raise InputError(f"bodies.{b['name']}.{key}", b[key], f"has more entries than the {m} modes")
                arr[:len(b[key])] = b[key]
        x0.append(np.concatenate([R0, p0, q0]))
        xd0.append(np.concatenate([Rd0, pd0, qd0]))
        coord_names += [f"{b['name']}.R.{c}" for c in "xyz"] + [f"{b['name']}.p.{k}" for k in range(4)] \
            + [f"{b['name']}.q.{k}" for k in range(m)]
        placements.append(A0)
    joints = []
    for k, j in enumerate(data["joints"]):
        where = f"joints[{k}].bodies"
        refs = j["bodies"]
        if refs[0] == "ground" and refs[1] == "ground":
            raise InputError(where, refs, "a joint needs at least one body")
        markers = [None, None]
        for s in (0, 1):
            if refs[s] != "ground":
                markers[s] = _marker(refs[s], scene, index, roms, placements, where)
        st = System(bodies, [], data["scene"]["gravity"], names).state(np.concatenate(x0))
        for s in (0, 1):
            if markers[s] is None:   # the ground point is where the other marker is at t = 0
                markers[s] = Marker(None, markers[1 - s].position(st), np.zeros((3, 0)), np.zeros((3, 0)), "ground")
        A = [np.eye(3) if mk.body is None else placements[mk.body] for mk in markers]
        drive = make_drive(j.get("drive"), f"joints[{k}]")
        joints.append(make_joint(j, f"{k}:{j['type']} {refs[0]}–{refs[1]}", markers[0], markers[1], A[0], A[1], drive))
    sensors = {}
    for s in data["sensors"]:
        where = f"sensors.{s['name']}"
        if s["body"] not in index:
            raise InputError(f"{where}.body", s["body"], f"unknown body; allowed: {', '.join(names)}")
        i = index[s["body"]]
        pt = s["point"]
        if isinstance(pt, str):
            sensors[s["name"]] = _marker(f"{s['body']}.{pt}", scene, index, roms, placements, f"{where}.point")
        else:
            sensors[s["name"]] = point_marker(i, roms[i], pt, f"{where}.point", s["name"])
    system = System(bodies, joints, data["scene"]["gravity"], names)
    return Model(system, roms, sensors, np.concatenate(x0), np.concatenate(xd0), coord_names)
