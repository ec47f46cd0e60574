"""The ROM file (HDF5, format "ffrf-rom", schema in docs/rom-format.md): the only thing that
crosses from the FE side (preprocess, reduce) to the multibody solver. numpy and h5py only.

`write_rom` checks the ROM (check_rom, check_rom_physics) and writes it atomically (temporary
file, then rename) with a content checksum (contracts/checksum.py); `read_rom` refuses, with
one-line InputErrors naming the file and the remedy, a file that is not HDF5, of another format
or schema version, whose content does not match its checksum, truncated, of inconsistent
shapes, with non-finite values, or whose K, M and frequencies disagree. No pickle.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import h5py
import numpy as np

from .checksum import FileKind, read_checked, stamp, unusable
from .errors import InputError
from .files import atomic_path
from .tensors import second_moments

FORMAT_NAME = "ffrf-rom"
ROM_VERSION = 4                   # 2: geometric stiffening load cases; 3: residual flexibility; 4: content checksum
METHODS = ("craig-bampton", "free-free", "modes", "rigid")
COMPONENTS = ("x", "y", "z", "rx", "ry", "rz")
AXES = ("geometry",)
UNITS = ("SI",)
INVARIANT_KEYS = ("mass", "s0", "I3", "P0", "P1", "P2")

# Geometric stiffening load cases (docs/rom-format.md): each case is a unit load in the body
# frame; at run time its reduced geometric stiffness is scaled by the factor named here.
# Inertial cases: the d'Alembert body force −ρ a(x̄) of a unit body-frame acceleration field
# a(x̄) = e_i (acc_i), e_i × x̄ (angacc_i), and the centrifugal field of ω̃ω̃x̄ for the product
# ω_i ω_j (omega_ij: −ρ (e_i e_jᵀ + e_j e_iᵀ) x̄ for i < j, −ρ (e_i e_iᵀ − I) x̄ for i = j).
INERTIAL_CASES = ("acc_x", "acc_y", "acc_z", "angacc_x", "angacc_y", "angacc_z",
                  "omega_xx", "omega_xy", "omega_xz", "omega_yy", "omega_yz", "omega_zz")
INTERFACE_LOADS = ("fx", "fy", "fz", "mx", "my", "mz")    # unit force / moment at the interface center
_FACTORS = {"acc": ("body-frame acceleration of the frame origin minus gravity, Aᵀ(R̈ − g), component", "m/s^2"),
            "angacc": ("body-frame angular acceleration, component", "rad/s^2"),
            "omega": ("product of body-frame angular velocity components ω_i ω_j", "rad^2/s^2")}


def load_case_names(interfaces) -> list:
    """The 12 inertial cases, then 6 per interface (in the given order): "<interface>.fx" …"""
    return list(INERTIAL_CASES) + [f"{k}.{c}" for k in interfaces for c in INTERFACE_LOADS]


def case_factor(name: str):
    """(meaning, unit) of the run-time factor of load case `name`."""
    if name in INERTIAL_CASES:
        kind, comp = name.split("_")
        meaning, unit = _FACTORS[kind]
        return f"{meaning} {comp}", unit
    itf, _, load = name.rpartition(".")
    return (f"{'force' if load[0] == 'f' else 'moment'} on the body at interface '{itf}' (body axes), "
            f"component {load[1]}", "N" if load[0] == "f" else "N m")


def load_cases(rom) -> list:
    """A body's unit load cases: those of its geometric stiffening and of its residual
    flexibility (the same list when it has both, check_rom)."""
    return rom.geometric_stiffness.get("cases") or rom.residual_flexibility.get("cases") or []


def stiffening_interfaces(cases) -> list:
    """The interfaces that carry load cases, in case order."""
    return [c.rpartition(".")[0] for c in cases[len(INERTIAL_CASES)::len(INTERFACE_LOADS)]]


@dataclass(eq=False)
class ROM:
    """A reduced body in its body frame (SI units). Modal coordinates q: u = modes @ q."""
    name: str
    input_hash: str
    method: str                       # "craig-bampton" | "free-free" | "modes" | "rigid"
    frame: dict                       # origin_in_geometry (3,), axes, description, reference_conditions
    order: int                        # Lagrange order 1 | 2 of the cells; 0 when there is no mesh
    nodes: np.ndarray                 # (n, 3) body frame, m
    cells: np.ndarray                 # (c, 4 | 10) node indices, dolfinx order
    modes: np.ndarray                 # (3n, m), dof 3*i+k is component k of node i
    frequencies_hz: np.ndarray        # (m,)
    K: np.ndarray                     # (m, m) reduced stiffness
    M: np.ndarray                     # (m, m) reduced mass
    D: np.ndarray                     # (m, m) reduced damping
    invariants: dict                  # mass, s0 (3,), I3 (3,m), P0 (3,3), P1 (3,3,m), P2 (3,3,m,m)
    interfaces: dict                  # name -> {center (3,), coupling, Phi_t (3,m), Phi_r (3,m)}
    stress_modes: np.ndarray | None   # (m, n, 6) Voigt [xx, yy, zz, yz, xz, xy], Pa per unit q
    mass_properties: dict             # mass, center_of_mass (3,), inertia (3,3) about the COM
    # geometric stiffening (optional, {} when not built): cases (list of names, load_case_names)
    # and K_G (ncases, m, m), N/m · [Φ]² per unit factor (case_factor)
    geometric_stiffness: dict = field(default_factory=dict)
    # residual flexibility (optional, {} when not built): the static displacement per unit case
    # factor that the modes miss, U_c − Φ Λ⁻¹ Φᵀ K U_c (the mode-truncation error estimate):
    # cases (load_case_names), U (3n, ncases) m per unit factor, interfaces {name: (3, ncases)}
    # its interface-centre translation (the rigid fit of the interface's Phi_t rows)
    residual_flexibility: dict = field(default_factory=dict)
    # a beam's section strains (optional, {} for other bodies): at each node, per unit q, the
    # generalised strains in its element's axes, strains (m, n, 4) [u', v'', w'', θ'] (axial
    # strain, curvatures in the element's x–y and x–z planes, twist; planar: the last two 0),
    # frames (n, 3, 3) the element axes (columns, body frame), E and G (Pa): the section's
    # stresses follow at any fibre (multibody/sensor_signals.py)
    section: dict = field(default_factory=dict)
    units: str = "SI"
    # an imported body's word on its stresses: where they come from, or why they are not
    # available (preprocess/fe_import/elastic.py); "" for ffrf's own bodies
    stress_note: str = ""

    @property
    def n_modes(self) -> int:
        return int(self.modes.shape[1])

    @property
    def n_nodes(self) -> int:
        return int(self.nodes.shape[0])


def rigid_rom(name: str, mass: float, center_of_mass, inertia, input_hash: str = "",
              origin_in_geometry=(0.0, 0.0, 0.0), description: str = "rigid body, geometry axes",
              interfaces: dict | None = None) -> ROM:
    """A rigid ROM (no modes, no nodes) from mass properties given in the body frame; its
    invariants are m, s0 = m c, P0 = P_c + m c cᵀ with P_c = ½ tr(J) I − J."""
    c = np.asarray(center_of_mass, dtype=float)
    J = np.asarray(inertia, dtype=float)
    P0 = second_moments(J) + mass * np.outer(c, c)
    empty = np.zeros((0, 0))
    inv = {"mass": float(mass), "s0": mass * c, "I3": np.zeros((3, 0)), "P0": P0,
           "P1": np.zeros((3, 3, 0)), "P2": np.zeros((3, 3, 0, 0))}
    itfs = {k: {"center": np.asarray(v, dtype=float), "coupling": "rigid", "Phi_t": np.zeros((3, 0)),
                "Phi_r": np.zeros((3, 0))} for k, v in (interfaces or {}).items()}
    return ROM(name=name, input_hash=input_hash, method="rigid",
               frame={"origin_in_geometry": np.asarray(origin_in_geometry, dtype=float), "axes": "geometry",
                      "description": description, "reference_conditions": {}},
               order=0, nodes=np.zeros((0, 3)), cells=np.zeros((0, 4), dtype=np.int64), modes=empty,
               frequencies_hz=np.zeros(0), K=empty, M=empty.copy(), D=empty.copy(), invariants=inv,
               interfaces=itfs, stress_modes=None,
               mass_properties={"mass": float(mass), "center_of_mass": c, "inertia": J},
               geometric_stiffness={}, units="SI")


# ---------------------------------------------------------------- checks (writer and reader)

def _array(value, what: str, shape: tuple, dtype=float) -> np.ndarray:
    """`value` as a finite array of `shape` (None entries match any size); itself, not a copy,
    where it already is one of `dtype` (a 1e6-DOF ROM's arrays are 0.5 GB)."""
    try:
        a = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError):
        raise InputError(f"ROM {what}", _one_line(value), f"allowed: a numeric array of shape {_fmt(shape)}") \
            from None
    if a.ndim != len(shape) or any(s is not None and s != t for s, t in zip(shape, a.shape)):
        raise InputError(f"ROM {what} shape", a.shape, f"allowed: {_fmt(shape)}")
    if a.dtype.kind == "f" and not np.isfinite(a).all():
        raise InputError(f"ROM {what}", f"{int((~np.isfinite(a)).sum())} non-finite value(s)",
                         "allowed: finite values only")
    return a


def _one_line(value) -> str:
    """A value for an error message: itself if short text, else its type (arrays print on many lines)."""
    return value if isinstance(value, str) else f"<{type(value).__name__}>"


def _fmt(shape: tuple) -> str:
    return "(" + ", ".join("any" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"


def _scalar(value, what: str) -> float:
    try:
        v = float(np.asarray(value, dtype=float).reshape(()))
    except (TypeError, ValueError):
        raise InputError(f"ROM {what}", _one_line(value), "allowed: a finite number") from None
    if not math.isfinite(v):
        raise InputError(f"ROM {what}", v, "allowed: a finite number")
    return v


def _string(value, what: str, choices=None) -> str:
    if not isinstance(value, str):
        raise InputError(f"ROM {what}", _one_line(value), "allowed: a string")
    if choices is not None and value not in choices:
        raise InputError(f"ROM {what}", value, "allowed: " + ", ".join(choices))
    return value


def _name(value, what: str) -> str:
    """A key stored as an HDF5 group member name."""
    if not isinstance(value, str) or not value or "/" in value or value == ".":
        raise InputError(f"ROM {what} name", value, "allowed: a non-empty string without '/'")
    return value


def _dict(value, what: str) -> dict:
    if not isinstance(value, dict):
        raise InputError(f"ROM {what}", _one_line(value), "allowed: a dict")
    return value


def check_rom(rom: ROM) -> ROM:
    """A new ROM of `rom`'s fields, every array as its dtype, after checking types, shapes
    (n nodes, m modes) and finiteness. Raises a one-line InputError naming the field."""
    if not isinstance(rom, ROM):
        raise InputError("ROM", type(rom).__name__, "allowed: an contracts.rom.ROM")
    order = rom.order
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or int(order) not in (0, 1, 2):
        raise InputError("ROM order", order, "allowed: 0 (no mesh), 1 or 2")
    order = int(order)
    nodes = _array(rom.nodes, "nodes", (None, 3))
    n = nodes.shape[0]
    cells = _array(rom.cells, "cells", (None, 10 if order == 2 else 4), np.int64)
    if order == 0 and len(cells):
        raise InputError("ROM cells shape", cells.shape, "allowed: (0, 4) when order = 0 (no mesh)")
    if len(cells) and (cells.min() < 0 or cells.max() >= n):
        raise InputError("ROM cells", f"node index {cells.min()}..{cells.max()}", f"allowed: 0..{n - 1}")
    modes = _array(rom.modes, "modes", (3 * n, None))
    m = modes.shape[1]
    frame = _dict(rom.frame, "frame")
    missing = {"origin_in_geometry", "axes", "description", "reference_conditions"} ^ set(frame)
    if missing:
        raise InputError("ROM frame", sorted(map(str, missing))[0],
                         "allowed keys: origin_in_geometry, axes, description, reference_conditions")
    refc = {}
    for k, comps in _dict(frame["reference_conditions"], "frame.reference_conditions").items():
        if not isinstance(comps, (list, tuple)) or not all(isinstance(c, str) and c in COMPONENTS for c in comps):
            raise InputError(f"ROM frame.reference_conditions.{k}", comps,
                             "allowed: a list of " + ", ".join(COMPONENTS))
        refc[_name(k, "frame.reference_conditions")] = list(comps)
    frame = {"origin_in_geometry": _array(frame["origin_in_geometry"], "frame.origin_in_geometry", (3,)),
             "axes": _string(frame["axes"], "frame.axes", AXES),
             "description": _string(frame["description"], "frame.description"),
             "reference_conditions": refc}
    inv = _dict(rom.invariants, "invariants")
    extra = set(INVARIANT_KEYS) ^ set(inv)
    if extra:
        raise InputError("ROM invariants", sorted(map(str, extra))[0], "allowed keys: " + ", ".join(INVARIANT_KEYS))
    shapes = {"s0": (3,), "I3": (3, m), "P0": (3, 3), "P1": (3, 3, m), "P2": (3, 3, m, m)}
    inv = {"mass": _scalar(inv["mass"], "invariants.mass"),
           **{k: _array(inv[k], f"invariants.{k}", s) for k, s in shapes.items()}}
    interfaces = {}
    for k, itf in _dict(rom.interfaces, "interfaces").items():
        _name(k, "interface")
        itf = _dict(itf, f"interfaces.{k}")
        if set(itf) != {"center", "coupling", "Phi_t", "Phi_r"}:
            raise InputError(f"ROM interfaces.{k}", sorted(itf), "allowed keys: center, coupling, Phi_t, Phi_r")
        interfaces[k] = {"center": _array(itf["center"], f"interfaces.{k}.center", (3,)),
                         "coupling": _string(itf["coupling"], f"interfaces.{k}.coupling"),
                         "Phi_t": _array(itf["Phi_t"], f"interfaces.{k}.Phi_t", (3, m)),
                         "Phi_r": _array(itf["Phi_r"], f"interfaces.{k}.Phi_r", (3, m))}
    mp = _dict(rom.mass_properties, "mass_properties")
    if set(mp) != {"mass", "center_of_mass", "inertia"}:
        raise InputError("ROM mass_properties", sorted(map(str, mp)), "allowed keys: mass, center_of_mass, inertia")
    mp = {"mass": _scalar(mp["mass"], "mass_properties.mass"),
          "center_of_mass": _array(mp["center_of_mass"], "mass_properties.center_of_mass", (3,)),
          "inertia": _array(mp["inertia"], "mass_properties.inertia", (3, 3))}
    if mp["mass"] <= 0:
        raise InputError("ROM mass_properties.mass", mp["mass"], "allowed: > 0")
    stress = None if rom.stress_modes is None else _array(rom.stress_modes, "stress_modes", (m, n, 6))
    gs = _check_geometric_stiffness(_dict(rom.geometric_stiffness, "geometric_stiffness"), interfaces, m)
    rf = _check_residual(_dict(rom.residual_flexibility, "residual_flexibility"), interfaces, n)
    if gs and rf and gs["cases"] != rf["cases"]:
        raise InputError("ROM residual_flexibility.cases", ",".join(rf["cases"])[:80],
                         "allowed: the cases of geometric_stiffness")
    section = _check_section(_dict(rom.section, "section"), m, n)
    return replace(
        rom, name=_string(rom.name, "name"), input_hash=_string(rom.input_hash, "input_hash"),
        method=_string(rom.method, "method", METHODS), frame=frame, order=order, nodes=nodes, cells=cells,
        modes=modes, frequencies_hz=_array(rom.frequencies_hz, "frequencies_hz", (m,)),
        K=_array(rom.K, "K", (m, m)), M=_array(rom.M, "M", (m, m)), D=_array(rom.D, "D", (m, m)),
        invariants=inv, interfaces=interfaces, stress_modes=stress, mass_properties=mp,
        geometric_stiffness=gs, residual_flexibility=rf, section=section,
        units=_string(rom.units, "units", UNITS))


def _check_section(sec: dict, m: int, n: int) -> dict:
    if not sec:
        return {}
    if set(sec) != {"strains", "frames", "E", "G"}:
        raise InputError("ROM section", sorted(map(str, sec)), "allowed keys: strains, frames, E, G")
    out = {"strains": _array(sec["strains"], "section.strains", (m, n, 4)),
           "frames": _array(sec["frames"], "section.frames", (n, 3, 3)),
           "E": _scalar(sec["E"], "section.E"), "G": _scalar(sec["G"], "section.G")}
    if out["E"] <= 0 or out["G"] <= 0:
        raise InputError("ROM section.E", out["E"], "allowed: E > 0 and G > 0 (Pa)")
    return out


def _check_cases(cases, interfaces: dict, what: str) -> list:
    """The 12 inertial cases, then 6 per interface of the ROM."""
    if not isinstance(cases, (list, tuple)) or not all(isinstance(c, str) for c in cases):
        raise InputError(f"ROM {what}.cases", _one_line(cases), "allowed: a list of case names")
    cases = list(cases)
    itfs = stiffening_interfaces(cases)
    if cases != load_case_names(itfs) or not set(itfs) <= set(interfaces):
        raise InputError(f"ROM {what}.cases", ",".join(cases)[:80],
                         "allowed: " + ", ".join(INERTIAL_CASES) + ", then <interface>." + "/".join(INTERFACE_LOADS)
                         + " for interfaces of the ROM")
    return cases


def _check_geometric_stiffness(gs: dict, interfaces: dict, m: int) -> dict:
    """{} or {cases, K_G}: the 12 inertial cases, then 6 per interface, K_G (ncases, m, m) symmetric."""
    if not gs:
        return {}
    if set(gs) != {"cases", "K_G"}:
        raise InputError("ROM geometric_stiffness", sorted(map(str, gs)), "allowed keys: cases, K_G")
    cases = _check_cases(gs["cases"], interfaces, "geometric_stiffness")
    K_G = _array(gs["K_G"], "geometric_stiffness.K_G", (len(cases), m, m))
    asym = np.abs(K_G - K_G.transpose(0, 2, 1)).max(initial=0.0)
    if asym > 1e-9 * max(np.abs(K_G).max(initial=0.0), 1e-300):
        raise InputError("ROM geometric_stiffness.K_G", f"asymmetry {asym:.3g}", "allowed: symmetric matrices")
    return {"cases": cases, "K_G": K_G}


def _check_residual(rf: dict, interfaces: dict, n: int) -> dict:
    """{} or {cases, U (3n, ncases), interfaces {every interface: (3, ncases)}}."""
    if not rf:
        return {}
    if set(rf) != {"cases", "U", "interfaces"}:
        raise InputError("ROM residual_flexibility", sorted(map(str, rf)), "allowed keys: cases, U, interfaces")
    cases = _check_cases(rf["cases"], interfaces, "residual_flexibility")
    rows = _dict(rf["interfaces"], "residual_flexibility.interfaces")
    if set(rows) != set(interfaces):
        raise InputError("ROM residual_flexibility.interfaces", sorted(map(str, rows)),
                         "allowed: one entry per interface: " + ", ".join(interfaces))
    return {"cases": cases, "U": _array(rf["U"], "residual_flexibility.U", (3 * n, len(cases))),
            "interfaces": {k: _array(v, f"residual_flexibility.interfaces.{k}", (3, len(cases)))
                           for k, v in rows.items()}}


# Tolerances of the physics checks, from floating point: the reduction writes K = diag(λ),
# M = I and f = sqrt(λ)/2π, exact to a few ulps; a reduced basis transformed in floating point
# (Φ V) keeps K and M symmetric to ~m ulps of their largest entry.
SYMMETRY_RTOL = 1e-9              # max |A − Aᵀ| / max |A|
FREQUENCY_RTOL = 1e-6             # |(2πf)² − λ| / |λ| of each generalized eigenvalue λ of (K, M)
EIGEN_ATOL = 1e-9                 # × the largest |λ|: round-off of λ near zero (and of f = 0 for λ ≈ 0)


def asymmetry(A: np.ndarray) -> float:
    """max |A − Aᵀ| relative to max |A| (0 for a zero matrix)."""
    top = np.abs(A).max(initial=0.0)
    return float(np.abs(A - A.T).max(initial=0.0) / top) if top > 0 else 0.0


def generalized_eigenvalues(K: np.ndarray, M: np.ndarray) -> np.ndarray:
    """The eigenvalues λ of K φ = λ M φ, ascending (numpy only: L⁻¹ K L⁻ᵀ with M = L Lᵀ);
    raises numpy.linalg.LinAlgError when M is not positive definite."""
    L = np.linalg.cholesky(0.5 * (M + M.T))
    A = np.linalg.solve(L, np.linalg.solve(L, 0.5 * (K + K.T)).T)
    return np.linalg.eigvalsh(0.5 * (A + A.T))


def check_rom_physics(rom: ROM):
    """Refuse (one-line InputError naming the field) a ROM whose reduced M is not symmetric
    positive definite, whose K is not symmetric positive semidefinite, or whose frequencies
    are not those of (K, M). Every ROM coordinate is elastic (the rigid motion is the frame's),
    and `frequencies_hz` are the generalized eigenvalues of the whole reduced (K, M): for
    Craig–Bampton those of the Rayleigh–Ritz on normal and constraint modes together, the
    frame interface held. Compared sorted, so the coordinates may be in any basis."""
    if rom.n_modes == 0:
        return
    for key in ("K", "M"):
        a = asymmetry(getattr(rom, key))
        if a > SYMMETRY_RTOL:
            raise InputError(f"ROM {key}", f"asymmetry {a:.3g} of its largest entry",
                             f"allowed: symmetric to {SYMMETRY_RTOL:g}")
    try:
        lam = generalized_eigenvalues(rom.K, rom.M)
    except np.linalg.LinAlgError:
        raise InputError("ROM M", "not positive definite", "allowed: a symmetric positive definite reduced mass") \
            from None
    atol = EIGEN_ATOL * max(np.abs(lam).max(), np.finfo(float).tiny)
    if lam[0] < -atol:
        raise InputError("ROM K", f"eigenvalue {lam[0]:.6g} of (K, M)", "allowed: positive semidefinite")
    w2 = np.sort((2 * np.pi * rom.frequencies_hz) ** 2)
    off = np.abs(w2 - lam) - FREQUENCY_RTOL * np.abs(lam) - atol
    if off.max() > 0:
        j = int(np.argmax(off))
        raise InputError("ROM frequencies_hz", f"{np.sort(rom.frequencies_hz)[j]:.9g} Hz",
                         f"allowed: the frequencies of K and M, sqrt(λ)/2π = {np.sqrt(max(lam[j], 0)) / (2 * np.pi):.9g} Hz "
                         f"(to {FREQUENCY_RTOL:g} in λ)")


# ---------------------------------------------------------------- writing

def write_rom(path, rom: ROM) -> Path:
    """Check `rom` and write it to `path` atomically; returns the path."""
    path = Path(path)
    rom = check_rom(rom)
    check_rom_physics(rom)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            _write_root(f, rom)
            _write_arrays(f, rom)
            _write_interfaces(f, rom)
            stamp(f)
    return path


def _write_root(f, rom: ROM):
    f.attrs.update({"format": FORMAT_NAME, "version": ROM_VERSION, "name": rom.name, "input_hash": rom.input_hash,
                    "method": rom.method, "order": rom.order, "units": rom.units,
                    "n_nodes": rom.n_nodes, "n_modes": rom.n_modes,
                    "dof_layout": "dof 3*i+k of modes is displacement component k (x, y, z) of node i",
                    "schema": "docs/rom-format.md"})
    if rom.stress_note:
        f.attrs["stress_note"] = rom.stress_note
    g = f.create_group("frame")
    g.attrs.update({"origin_in_geometry": rom.frame["origin_in_geometry"], "axes": rom.frame["axes"],
                    "description": rom.frame["description"],
                    "reference_conditions": json.dumps(rom.frame["reference_conditions"])})


def _write_arrays(f, rom: ROM):
    f.create_dataset("nodes", data=rom.nodes)
    f.create_dataset("cells", data=rom.cells).attrs["node_order"] = "dolfinx"
    f.create_dataset("modes", data=rom.modes)
    for key in ("frequencies_hz", "K", "M", "D"):
        f.create_dataset(key, data=getattr(rom, key))
    g = f.create_group("invariants")
    for key in INVARIANT_KEYS:
        g.create_dataset(key, data=rom.invariants[key])
    if rom.stress_modes is not None:
        f.create_dataset("stress_modes", data=rom.stress_modes).attrs["voigt"] = "xx, yy, zz, yz, xz, xy"
    g = f.create_group("mass_properties")
    for key in ("mass", "center_of_mass", "inertia"):
        g.create_dataset(key, data=rom.mass_properties[key])
    g = f.create_group("geometric_stiffness")
    cases = rom.geometric_stiffness.get("cases", [])
    g.attrs["cases"] = json.dumps(cases)
    g.attrs["factors"] = _factors(cases)
    if cases:
        g.create_dataset("K_G", data=rom.geometric_stiffness["K_G"])
    rf = rom.residual_flexibility
    if rf:
        g = f.create_group("residual_flexibility")
        g.attrs["cases"] = json.dumps(rf["cases"])
        g.attrs["factors"] = _factors(rf["cases"])
        g.attrs["unit"] = "m per unit case factor"
        g.create_dataset("U", data=rf["U"])
        gi = g.create_group("interfaces", track_order=True)
        for name, rows in rf["interfaces"].items():
            gi.create_dataset(name, data=rows)
    sec = rom.section
    if sec:
        g = f.create_group("section")
        g.attrs.update({"E": sec["E"], "G": sec["G"], "strains": "u', v'', w'', theta' per unit q, element axes"})
        g.create_dataset("strains", data=sec["strains"])
        g.create_dataset("frames", data=sec["frames"])


def _factors(cases: list) -> str:
    """JSON of each load case's run-time factor {meaning, unit} (informative: the names define them)."""
    return json.dumps([dict(zip(("meaning", "unit"), case_factor(c))) for c in cases])


def _write_interfaces(f, rom: ROM):
    gi = f.create_group("interfaces", track_order=True)
    for name, itf in rom.interfaces.items():
        g = gi.create_group(name)
        g.attrs["coupling"] = itf["coupling"]
        for key in ("center", "Phi_t", "Phi_r"):
            g.create_dataset(key, data=itf[key])


# ---------------------------------------------------------------- reading

ROM_FILE = FileKind("ROM file", "a ROM file (.rom.h5)", FORMAT_NAME, ROM_VERSION, "name",
                    "ffrf reduce <scene> --body {name} -o {path}")


def read_rom(path) -> ROM:
    """Read and check a ROM file: its format and version, its content against its checksum
    (contracts/checksum.py read_checked), shapes and values (check_rom), and K, M and
    frequencies (check_rom_physics). Every refusal is one line naming the file, what is wrong
    and how to rebuild it (UnusableFile)."""
    rom = read_checked(path, ROM_FILE, _read)
    try:
        rom = check_rom(rom)
        check_rom_physics(rom)
    except InputError as e:
        raise unusable(ROM_FILE, Path(path), f"it is inconsistent: {e}", rom.name) from None
    return rom


def _attr_str(attrs, key) -> str:
    v = attrs[key]
    return v.decode() if isinstance(v, bytes) else v


def _read(f) -> ROM:
    fr = f["frame"].attrs
    frame = {"origin_in_geometry": np.asarray(fr["origin_in_geometry"], dtype=float),
             "axes": _attr_str(fr, "axes"), "description": _attr_str(fr, "description"),
             "reference_conditions": json.loads(_attr_str(fr, "reference_conditions"))}
    gi, gm = f["invariants"], f["mass_properties"]
    invariants = {k: gi[k][()] for k in INVARIANT_KEYS}
    invariants["mass"] = float(invariants["mass"])
    interfaces = {name: {"center": g["center"][()], "coupling": _attr_str(g.attrs, "coupling"),
                         "Phi_t": g["Phi_t"][()], "Phi_r": g["Phi_r"][()]} for name, g in f["interfaces"].items()}
    return ROM(name=_attr_str(f.attrs, "name"), input_hash=_attr_str(f.attrs, "input_hash"),
               method=_attr_str(f.attrs, "method"), frame=frame, order=int(f.attrs["order"]),
               nodes=f["nodes"][()], cells=f["cells"][()], modes=f["modes"][()],
               frequencies_hz=f["frequencies_hz"][()], K=f["K"][()], M=f["M"][()], D=f["D"][()],
               invariants=invariants, interfaces=interfaces,
               stress_modes=f["stress_modes"][()] if "stress_modes" in f else None,
               mass_properties={"mass": float(gm["mass"][()]), "center_of_mass": gm["center_of_mass"][()],
                                "inertia": gm["inertia"][()]},
               geometric_stiffness=_read_geometric_stiffness(f["geometric_stiffness"]),
               residual_flexibility=_read_residual(f["residual_flexibility"]) if "residual_flexibility" in f else {},
               section=_read_section(f["section"]) if "section" in f else {},
               units=_attr_str(f.attrs, "units"),
               stress_note=_attr_str(f.attrs, "stress_note") if "stress_note" in f.attrs else "")


def _read_geometric_stiffness(g) -> dict:
    cases = json.loads(_attr_str(g.attrs, "cases"))
    return {"cases": cases, "K_G": g["K_G"][()]} if cases else {}


def _read_section(g) -> dict:
    return {"strains": g["strains"][()], "frames": g["frames"][()], "E": float(g.attrs["E"]),
            "G": float(g.attrs["G"])}


def _read_residual(g) -> dict:
    return {"cases": json.loads(_attr_str(g.attrs, "cases")), "U": g["U"][()],
            "interfaces": {name: d[()] for name, d in g["interfaces"].items()}}
