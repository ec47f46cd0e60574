"""Scene + ROMs -> the multibody model: bodies placed in the world, markers, joints, sensors
and the initial state (before it is made consistent with the joints). Planar scenes
(`scene.planar = true`) get the x, y, θ system of multibody/planar.py."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from contracts.errors import InputError
from contracts.rom import ROM, load_cases, stiffening_interfaces
from contracts.scene import Scene

from .drives import make_drive
from .flexible_body import FlexibleBody
from .forces import KINDS as LOAD_KINDS, ForcedSystem, SpringDamper
from .joints import make_joint
from .markers import Marker
from .planar import PlanarBody, PlanarJoint, PlanarMarker, PlanarSystem, in_plane_modes
from .point_location import centerline_rows, point_rows
from .rotations import G_bar, cross, from_axis_angle, rotation_matrix
from .system import System


@dataclass
class Model:
    system: object                   # System or PlanarSystem
    roms: list                       # ROM per body, in system order (in-plane modes for planar scenes)
    sensors: dict                    # name -> Marker | PlanarMarker
    sensor_residuals: dict           # name -> (3, ncases) residual flexibility at the sensor, or None
    x0: np.ndarray
    xd0: np.ndarray
    coordinate_names: list


@dataclass
class _Site:
    """Where a joint or sensor acts: body index, body-frame point and its mode rows."""
    body: int
    x: np.ndarray
    Phi_t: np.ndarray
    Phi_r: np.ndarray
    group: int = -1                  # its interface's index among the body's load cases
    residual: np.ndarray | None = None   # (3, ncases) residual flexibility rows (contracts.rom), if any


def _site(ref: str, scene: Scene, index: dict, roms: list, where: str) -> _Site:
    """'body.interface' | 'body.point' | 'body' (its body frame origin)."""
    name, _, sub = ref.partition(".")
    if name not in index:
        raise InputError(where, ref, f"unknown body; allowed: ground, {', '.join(index)}")
    i = index[name]
    rom, body = roms[i], scene.bodies[i]
    m = rom.n_modes
    rf = rom.residual_flexibility
    if not sub:
        return _Site(i, np.zeros(3), np.zeros((3, m)), np.zeros((3, m)),
                     residual=np.zeros((3, len(rf["cases"]))) if rf else None)
    if sub in rom.interfaces:
        itf = rom.interfaces[sub]
        loaded = stiffening_interfaces(load_cases(rom))
        return _Site(i, np.asarray(itf["center"], float), np.asarray(itf["Phi_t"]), np.asarray(itf["Phi_r"]),
                     loaded.index(sub) if sub in loaded else -1, rf["interfaces"][sub] if rf else None)
    points = body.get("points", {})
    if sub in points:
        return _point_site(i, rom, points[sub], where)
    allowed = sorted(set(rom.interfaces) | set(points))
    raise InputError(where, ref, f"unknown interface or point of '{name}'; allowed: {', '.join(allowed) or 'none'}")


def _point_site(i: int, rom: ROM, p_geometry, where: str) -> _Site:
    x = np.asarray(p_geometry, float) - np.asarray(rom.frame["origin_in_geometry"], float)
    m = rom.n_modes
    if m == 0 or rom.n_nodes == 0:
        return _Site(i, x, np.zeros((3, m)), np.zeros((3, m)))
    rf = rom.residual_flexibility
    if len(rom.cells) == 0:                      # a beam: nodes along its centreline
        rows = centerline_rows(rom.nodes, rom.modes, x)
        if rows is None:
            raise InputError(where, list(p_geometry), f"is not on the centreline of beam '{rom.name}' (geometry "
                             f"frame); allowed: a point of it, or one of its points: {', '.join(rom.interfaces)}")
        return _Site(i, x, rows, np.zeros((3, m)), residual=centerline_rows(rom.nodes, rf["U"], x) if rf else None)
    rows = point_rows(rom.nodes, rom.cells, rom.order, rom.modes, x)
    if rows is None:
        raise InputError(where, list(p_geometry), f"lies outside the mesh of body '{rom.name}'")
    return _Site(i, x, rows, np.zeros((3, m)),
                 residual=point_rows(rom.nodes, rom.cells, rom.order, rf["U"], x) if rf else None)


def _placement(b: dict, rom: ROM, planar: bool):
    """Initial p (or θ), R, Ṙ, ω of the body frame from the geometry origin's placement."""
    rot = b.get("rotation", {"axis": [0.0, 0.0, 1.0], "angle": 0.0})
    where = f"bodies.{b['name']}"
    if planar:
        axis = np.asarray(rot["axis"], float)
        if rot["angle"] != 0.0 and np.linalg.norm(axis[:2]) > 1e-12 * np.linalg.norm(axis):
            raise InputError(f"{where}.rotation.axis", rot["axis"], "a planar scene rotates bodies about z only")
        w = np.asarray(b["angular_velocity"], float)
        if np.any(w[:2] != 0) or b["velocity"][2] != 0 or b["position"][2] != 0:
            raise InputError(f"{where}.angular_velocity", b["angular_velocity"],
                             "a planar scene moves in the x–y plane: z position and velocity, x–y spin must be 0")
    p0 = from_axis_angle(rot["axis"], rot["angle"])
    A0 = rotation_matrix(p0)
    origin = A0 @ np.asarray(rom.frame["origin_in_geometry"], float)
    w = np.asarray(b["angular_velocity"], float)
    return p0, A0, np.asarray(b["position"]) + origin, np.asarray(b["velocity"], float) + cross(w, origin), w


def _modal_initial(b: dict, m: int):
    q0, qd0 = np.zeros(m), np.zeros(m)
    for key, arr in (("initial_modes", q0), ("initial_mode_rates", qd0)):
        if key in b:
            if len(b[key]) > m:
                raise InputError(f"bodies.{b['name']}.{key}", b[key], f"has more entries than the {m} modes")
            arr[:len(b[key])] = b[key]
    return q0, qd0


def build_model(scene: Scene, roms_by_name: dict) -> Model:
    """`roms_by_name`: body name -> ROM (flexible bodies) or a rigid ROM (mass properties only)."""
    data = scene.data
    planar = data["scene"]["planar"]
    names = [b["name"] for b in scene.bodies]
    index = {n: i for i, n in enumerate(names)}
    roms = [roms_by_name[n] for n in names]
    if planar:
        roms = [in_plane_modes(r) for r in roms]
    x0, xd0, coord_names, placements = [], [], [], []
    for b, rom in zip(scene.bodies, roms):
        p0, A0, R0, Rd0, w = _placement(b, rom, planar)
        q0, qd0 = _modal_initial(b, rom.n_modes)
        if planar:
            theta0 = 2 * np.arctan2(p0[3], p0[0])
            x0.append(np.concatenate([R0[:2], [theta0], q0]))
            xd0.append(np.concatenate([Rd0[:2], [w[2]], qd0]))
            coord_names += [f"{b['name']}.{c}" for c in ("x", "y", "theta")]
        else:
            x0.append(np.concatenate([R0, p0, q0]))
            xd0.append(np.concatenate([Rd0, 0.5 * G_bar(p0).T @ (A0.T @ w), qd0]))
            coord_names += [f"{b['name']}.R.{c}" for c in "xyz"] + [f"{b['name']}.p.{k}" for k in range(4)]
        coord_names += [f"{b['name']}.q.{k}" for k in range(rom.n_modes)]
        placements.append(A0)
    x0, xd0 = np.concatenate(x0), np.concatenate(xd0)
    make_marker = _planar_marker if planar else _marker
    if planar:
        system = PlanarSystem([PlanarBody(r) for r in roms], [], data["scene"]["gravity"], names)
    else:
        system = System([FlexibleBody(r) for r in roms], [], data["scene"]["gravity"], names)
    st = system.state(x0)
    joints = []
    for k, j in enumerate(data["joints"]):
        where = f"joints[{k}].bodies"
        refs = j["bodies"]
        if refs == ["ground", "ground"]:
            raise InputError(where, refs, "a joint needs at least one body")
        sites = [None if r == "ground" else _site(r, scene, index, roms, where) for r in refs]
        markers = [None if s is None else make_marker(s) for s in sites]
        for s in (0, 1):
            if markers[s] is None:   # the ground point is where the other marker is at t = 0
                markers[s] = make_marker(None, markers[1 - s].position(st))
        name = j["name"]
        drive = make_drive(j.get("drive"), f"joints[{k}]")
        if planar:
            joints.append(_planar_joint(j, name, markers, st, drive))
        else:
            A = [np.eye(3) if mk.body is None else placements[mk.body] for mk in markers]
            joints.append(make_joint(j, name, markers[0], markers[1], A[0], A[1], drive))
    sensors, residuals = {}, {}
    for s in data["sensors"]:
        where = f"sensors.{s['name']}"
        pt = s["point"]
        site = _site(f"{s['body']}.{pt}", scene, index, roms, f"{where}.point") if isinstance(pt, str) \
            else _point_site(index[s["body"]], roms[index[s["body"]]], pt, f"{where}.point")
        sensors[s["name"]] = make_marker(site)
        residuals[s["name"]] = site.residual
    system = (PlanarSystem if planar else System)(system.bodies, joints, data["scene"]["gravity"], names)
    loads = _loads(data["forces"], scene, index, roms, make_marker, st)
    if loads:
        system = ForcedSystem(system, loads)
    return Model(system, roms, sensors, residuals, x0, xd0, coord_names)


def _loads(specs: list, scene: Scene, index: dict, roms: list, make_marker, st) -> list:
    loads = []
    for k, spec in enumerate(specs):
        where = f"forces[{k}]"
        if spec["type"] in ("force", "torque"):
            for key in ("at", "value"):
                if key not in spec:
                    raise InputError(f"{where}.{key}", None, f"is required for a {spec['type']}")
            mk = make_marker(_site(spec["at"], scene, index, roms, f"{where}.at"))
            loads.append(LOAD_KINDS[spec["type"]](mk, spec["value"]))
        else:
            if "bodies" not in spec:
                raise InputError(f"{where}.bodies", None, "a spring-damper needs bodies = [end 1, end 2]")
            ends = [None if r == "ground" else make_marker(_site(r, scene, index, roms, f"{where}.bodies"))
                    for r in spec["bodies"]]
            if ends[0] is None and ends[1] is None:
                raise InputError(f"{where}.bodies", spec["bodies"], "needs at least one body")
            for s in (0, 1):
                if ends[s] is None:
                    ends[s] = make_marker(None, spec["anchor"] if "anchor" in spec else ends[1 - s].position(st))
            length = spec.get("length", float(np.linalg.norm(ends[1].position(st) - ends[0].position(st))))
            loads.append(SpringDamper(ends[0], ends[1], spec["stiffness"], spec["damping"], length))
    return loads


def _marker(site: _Site | None, ground_point=None) -> Marker:
    if site is None:
        return Marker(None, np.asarray(ground_point, float), np.zeros((3, 0)), np.zeros((3, 0)), "ground")
    return Marker(site.body, site.x, site.Phi_t, site.Phi_r, group=site.group)


def _planar_marker(site: _Site | None, ground_point=None) -> PlanarMarker:
    if site is None:
        return PlanarMarker(None, np.asarray(ground_point, float)[:2], np.zeros((2, 0)), np.zeros(0), "ground")
    return PlanarMarker(site.body, site.x[:2], site.Phi_t[:2], site.Phi_r[2], group=site.group)


def _planar_joint(j: dict, name: str, markers, st, drive) -> PlanarJoint:
    """A planar joint (its kind and axis checked with the scene: contracts.references)."""
    kind = j["type"].removeprefix("planar-")
    m1, m2 = markers
    axis = np.asarray(j["axis"], float)
    axis_local = None
    if kind == "prismatic":
        a1 = m1.angle(st)
        c, s = np.cos(a1), np.sin(a1)
        axis_local = np.array([[c, s], [-s, c]]) @ (axis[:2] / np.linalg.norm(axis[:2]))
    return PlanarJoint(name, kind, m1, m2, axis_local, m2.angle(st) - m1.angle(st), drive)
