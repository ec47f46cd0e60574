"""What a sensor of a kind other than position reports, from a run's coordinates and velocities
(every point sensor reports its world position, and on a flexible body its elastic deflection):

  velocity      v = Ṙ + ω × A u + A u̇ (world, m/s), u = x̄ + Φ_t q the point in body axes,
                ω = A ω̄ with ω̄ = 2 Ḡ ṗ = 2 (e0 ė − ė0 e − e × ė) (rotations.py); planar ω = θ̇ z
  acceleration  the velocity's rate by second-order central differences over the steps
                (np.gradient; one-sided at the ends), m/s²: the integrator's accelerations are not
                recorded
  stress        σ = S(x) q (Pa, Voigt xx, yy, zz, yz, xz, xy, body axes) and its von Mises value:
                solids: S(x) the ROM's stress modes interpolated at the point like its modes
                (point_location.py); beams: from the section strains ε = [u', v'', w'', θ']
                (contracts.rom `section`) at the point (on the centreline) and the sensor's
                `fibre` η = (η_y, η_z) of the section in the element axes: σ_xx = E (u' − η_y v''
                − η_z w''), shear G θ' (e_x × η) (Saint-Venant torsion, exact for round sections)
  modes         the body's modal coordinates q (–)

numpy only.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from contracts.errors import InputError
from contracts.scene import SENSOR_KINDS as KINDS  # noqa: F401 (the kinds this module computes)

from .point_location import point_rows
from .stress import von_mises

VOIGT = ("xx", "yy", "zz", "yz", "xz", "xy")


@dataclass
class Signal:
    kind: str                 # velocity | acceleration | stress | modes
    unit: str
    components: list          # column suffixes: <sensor>.<component> in sensors.csv
    values: np.ndarray        # (N, len(components))

    def __getitem__(self, component: str) -> np.ndarray:
        return self.values[:, self.components.index(component)]


def components(kind: str, m: int) -> list:
    """The columns a sensor of `kind` adds (on a body of m modes)."""
    return {"position": [], "velocity": ["vx", "vy", "vz"], "acceleration": ["ax", "ay", "az"],
            "stress": list(VOIGT) + ["von_mises"], "modes": [f"q{k}" for k in range(m)]}[kind]


def signals(scene, model, t, X, V) -> dict:
    """{sensor name: Signal} for the scene's sensors of kinds other than position."""
    system = model.system
    planar = system.n_rigid == 3
    out = {}
    for spec in scene.data["sensors"]:
        kind, name = spec["kind"], spec["name"]
        if kind == "position":
            continue
        mk = model.sensors[name]
        i = mk.body
        where = f"sensors.{name}"
        sl = system.slices(i)
        x, v = X[:, sl], V[:, sl]
        n_rigid = system.n_rigid
        if kind == "modes":
            m = x.shape[1] - n_rigid
            if m == 0:
                raise InputError(f"{where}.kind", kind, f"body '{spec['body']}' has no modes; allowed: position, "
                                 "velocity, acceleration")
            out[name] = Signal(kind, "1", components(kind, m), x[:, n_rigid:].copy())
        elif kind == "stress":
            rows = _stress_rows(model.roms[i], spec, where)
            sigma = x[:, n_rigid:] @ rows.T
            out[name] = Signal(kind, "Pa", components(kind, 0), np.column_stack([sigma, von_mises(sigma)]))
        else:
            vel = point_velocity(planar, mk.x, mk.Phi_t, x, v, *system.frame_history(X, i)[1:])
            if kind == "velocity":
                out[name] = Signal(kind, "m/s", components(kind, 0), vel)
            else:
                acc = np.gradient(vel, t, axis=0, edge_order=2) if len(t) > 2 else np.zeros_like(vel)
                out[name] = Signal(kind, "m/s^2", components(kind, 0), acc)
    return out


def point_velocity(planar: bool, xbar, Phi_t, x, v, A) -> np.ndarray:
    """World velocity (N, 3) of a body point: x̄ (body frame), Φ_t its mode rows, x and v the
    body's coordinates and rates (N, n_rigid + m), A (N, 3, 3) its rotation."""
    n_rigid = 3 if planar else 7
    q, qd = x[:, n_rigid:], v[:, n_rigid:]
    dim = 2 if planar else 3
    u = np.zeros((len(x), 3))
    u[:, :dim] = np.asarray(xbar, float)[:dim] + q @ np.asarray(Phi_t, float)[:dim].T
    ud = np.zeros((len(x), 3))
    ud[:, :dim] = qd @ np.asarray(Phi_t, float)[:dim].T
    if planar:
        Rd = np.column_stack([v[:, :2], np.zeros(len(v))])
        omega = np.zeros((len(v), 3))
        omega[:, 2] = v[:, 2]
    else:
        Rd = v[:, :3]
        e0, e, e0d, ed = x[:, 3], x[:, 4:7], v[:, 3], v[:, 4:7]
        omega_body = 2.0 * (e0[:, None] * ed - e0d[:, None] * e - np.cross(e, ed))
        omega = np.einsum("nij,nj->ni", A, omega_body)
    Au = np.einsum("nij,nj->ni", A, u)
    return Rd + np.cross(omega, Au) + np.einsum("nij,nj->ni", A, ud)


def _stress_rows(rom, spec: dict, where: str) -> np.ndarray:
    """(6, m): the ROM's stress modes (or a beam's section stresses) at the sensor's point."""
    if rom.section:
        point = spec["point"]
        if isinstance(point, str):
            raise InputError(f"{where}.point", point, "a stress sensor needs coordinates [x, y, z] (geometry frame)")
        return beam_stress_rows(rom.nodes, rom.section, np.asarray(point, float) - rom.frame["origin_in_geometry"],
                                spec.get("fibre") or [0.0, 0.0])
    if spec.get("fibre") is not None:
        raise InputError(f"{where}.fibre", spec["fibre"], "is for stress sensors on beams; a solid's point is the fibre")
    if rom.stress_modes is None or rom.n_nodes == 0 or len(rom.cells) == 0:
        why = rom.stress_note or "a solid body's ROM has them"
        raise InputError(f"{where}.kind", "stress", f"body '{spec['body']}' has no stress modes in its ROM ({why}); "
                         "allowed: position, velocity, acceleration, modes")
    point = spec["point"]
    if isinstance(point, str):
        raise InputError(f"{where}.point", point, "a stress sensor needs coordinates [x, y, z] (geometry frame)")
    x = np.asarray(point, float) - np.asarray(rom.frame["origin_in_geometry"], float)
    S = np.asarray(rom.stress_modes, float)                            # (m, n, 6)
    halves = [np.ascontiguousarray(S[:, :, k:k + 3].transpose(1, 2, 0).reshape(-1, S.shape[0])) for k in (0, 3)]
    rows = [point_rows(rom.nodes, rom.cells, rom.order, h, x) for h in halves]
    if rows[0] is None:
        raise InputError(f"{where}.point", list(point), f"lies outside the mesh of body '{rom.name}'")
    return np.vstack(rows)


def beam_stress_rows(nodes: np.ndarray, section: dict, x: np.ndarray, fibre) -> np.ndarray:
    """(6, m) Voigt stress rows (body axes) at fibre (y, z) of the section at x (body frame, on
    the centreline: its nearest segment between two nodes, the strains linear along it)."""
    a, b = nodes[:-1], nodes[1:]
    d = b - a
    s = np.clip(np.einsum("ij,ij->i", x - a, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
    c = a + s[:, None] * d
    k = int(np.argmin(np.linalg.norm(c - x, axis=1)))
    eps = (1 - s[k]) * section["strains"][:, k] + s[k] * section["strains"][:, k + 1]     # (m, 4)
    C = section["frames"][k]
    eta = np.array([0.0, *fibre])
    E, G = section["E"], section["G"]
    local = np.zeros((eps.shape[0], 3, 3))
    local[:, 0, 0] = E * (eps[:, 0] - eta[1] * eps[:, 1] - eta[2] * eps[:, 2])
    local[:, 0, 1] = local[:, 1, 0] = -G * eps[:, 3] * eta[2]
    local[:, 0, 2] = local[:, 2, 0] = G * eps[:, 3] * eta[1]
    body = np.einsum("ij,mjk,lk->mil", C, local, C)
    return np.stack([body[:, 0, 0], body[:, 1, 1], body[:, 2, 2], body[:, 1, 2], body[:, 0, 2], body[:, 0, 1]])
