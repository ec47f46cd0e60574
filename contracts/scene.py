"""The scene file (TOML, SI units): parsing, validation against a declarative schema, defaults.

Every key of docs/design.md section 3 is declared here once, with its type, default and allowed
values. Validation errors are `InputError`s whose field is the dotted path a user would write,
with bodies named by their `name` (e.g. ``bodies.rod.material.E``), as `ffrf study --vary` does.
"""
from __future__ import annotations

import copy
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .errors import InputError, did_you_mean
from .joint_kinds import SCENE_TYPES
from .references import check_references

REQUIRED = object()


# --- schema building blocks ------------------------------------------------------------------

@dataclass
class Field:
    kind: object                      # "float" | "int" | "bool" | "str" | "vec3" | "mat3" | ... | a Table/ListOf/MapOf
    default: object = None            # REQUIRED, None (optional, absent) or a value
    check: object = None              # callable(value) -> None or a message of what is allowed
    choices: tuple = ()


@dataclass
class Table:
    fields: dict
    one_of: tuple = ()                # exactly one of these keys must be present


@dataclass
class ListOf:
    item: Table


@dataclass
class MapOf:
    """A table with free keys (names chosen by the user), each value of one schema."""
    item: object


def positive(v):
    return None if v > 0 else "must be > 0"


def non_negative(v):
    return None if v >= 0 else "must be >= 0"


def poisson(v):
    return None if -1.0 < v < 0.5 else "must lie in (-1, 0.5)"


def unit_interval(v):
    return None if 0.0 <= v <= 1.0 else "must lie in [0, 1]"


def up_to(limit: float, why: str):
    """> 0 and at most `limit` (finite arithmetic downstream: eigenvalues ~ E/ρ, stresses ~ E)."""
    return lambda v: "must be > 0" if not v > 0 else None if v <= limit else f"must be <= {limit:g} ({why})"


def at_most(limit: float, why: str):
    """|v| <= limit for a number or a vector: finite inputs whose motion the method can
    resolve, so that an absurd magnitude is named here, not met as a failing Newton iteration."""
    def check(v):
        size = math.hypot(*v) if isinstance(v, list) else abs(v)
        return None if size <= limit else f"must be at most {limit:g} in magnitude ({why})"
    return check


# An accuracy target: a fraction of a sensor's deflection signal. Below MIN_TARGET a run's own
# Newton tolerance (1e-12 of the positions a step) and round-off, summed over 1e4-1e6 steps, are
# 1e-5-1e-2 of a 0.1-1 mm deflection: the estimates would chase the solver's noise.
MIN_TARGET = 1e-4


def target_problem(v):
    return None if MIN_TARGET <= v < 1 else (f"must lie in [{MIN_TARGET:g}, 1) (a fraction of the deflection "
                                            "signal, e.g. 0.02; below that the solver's own tolerance and round-off "
                                            "are of the order of the target)")


def bounded(lo: float, hi: float, why: str):
    return lambda v: None if lo <= v <= hi else f"must lie in [{lo:g}, {hi:g}] ({why})"


# Bounds of a mechanism's numbers. Positions: doubles resolve ~1e-10 m at 1e6 m, the size of an
# elastic deflection. Speeds: above the speed of sound in steel (5.9 km/s) waves, not a few modes,
# carry the motion. Spin: an ultracentrifuge runs at 1.6e4 rad/s. Gravity: 1e4 g is a shock.
COORDINATE = at_most(1e6, "m; doubles resolve 1e-10 m deflections there")
SPEED = at_most(1e4, "m/s; above the speed of sound in steel waves carry the motion")
SPIN = at_most(1e5, "rad/s; ten times an ultracentrifuge's")
LOAD = at_most(1e12, "N or N m; a thousand times a rocket's thrust")
MATERIAL = Table({
    "E": Field("float", REQUIRED, up_to(1e20, "Pa: 1e8 times diamond's, a near-rigid limit")),
    "nu": Field("float", REQUIRED, poisson),
    "rho": Field("float", REQUIRED, up_to(1e5, "kg/m³: four times osmium's")),
})

CYLINDER = Table({
    "radius": Field("float", REQUIRED, positive),
    "length": Field("float", REQUIRED, positive),
    "axis": Field("str", "x", choices=("x", "y", "z")),
})

LENGTH_UNITS = {"m": 1.0, "dm": 0.1, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "in": 0.0254, "ft": 0.3048}

GEOMETRY = Table({
    "box": Field("vec3", None, lambda v: None if min(v) > 0 else "all three edge lengths must be > 0"),
    "cylinder": Field(CYLINDER),
    "step": Field("path"),
    "iges": Field("path"),
    "brep": Field("path"),
    "msh": Field("path"),
    "unit": Field("str", None, choices=tuple(LENGTH_UNITS)),
    "allow_disjoint": Field("bool", False),
}, one_of=("box", "cylinder", "step", "iges", "brep", "msh"))

MESH = Table({
    "size": Field("float", REQUIRED, positive),
    "order": Field("int", 2, choices=(1, 2)),
    # auto: Delaunay (reproducible) for small meshes, HXT (parallel, ~10x faster, not
    # bit-reproducible run to run) from meshing.HXT_ABOVE_TETS estimated tetrahedra on
    "algorithm": Field("str", "auto", choices=("auto", "hxt", "delaunay", "frontal")),
})

PLANE = Table({"point": Field("vec3", REQUIRED), "normal": Field("direction", REQUIRED)})

SELECT = Table({
    "within": Field("float", None, positive),
    "plane": Field(PLANE),
    "group": Field("str"),
    "nset": Field("str"),                          # a node set (*NSET) of an imported FE model's .inp
}, one_of=("within", "plane", "group", "nset"))

INTERFACE = Table({
    "center": Field("vec3", REQUIRED),
    "select": Field(SELECT, REQUIRED),
    "coupling": Field("str", "rigid", choices=("rigid", "average")),
    "mesh_size": Field("float", None, positive),   # local refinement near the interface
})

REGION = Table({"material": Field(MATERIAL, REQUIRED)})

ROTATION = Table({"axis": Field("direction", [0.0, 0.0, 1.0]), "angle": Field("float", 0.0)})

REDUCTION = Table({
    "method": Field("str", "craig-bampton", choices=("craig-bampton", "free-free", "modes")),
    # an integer, or "auto": the fewest modes that carry the body's loads to modes_tolerance
    # (default 0.01; reduce/mode_selection.py)
    "modes": Field("modes", 8, lambda v: None if v == "auto" or v >= 0 else "must be >= 0"),
    "modes_tolerance": Field("float", None, lambda v: None if 0 < v < 1 else "must be > 0 and < 1"),
    "frame": Field("str"),
    "geometric_stiffening": Field("bool", False),
    "rayleigh": Field("vec2", None, lambda v: None if min(v) >= 0 else "alpha and beta must be >= 0"),
    "damping_ratio": Field("float", None, non_negative),
    "fix": Field(MapOf("strlist")),                # interface -> fixed components, e.g. ["x", "y", "z", "rx"]
})

# An FE model exported by another code instead of geometry (preprocess/fe_import): the .inp deck
# (nodes, elements, node sets) and the mass and stiffness matrices, in one consistent unit system
# named by its length unit (FE_UNIT_SYSTEMS). CalculiX's matrices default to the files
# `*FREQUENCY, SOLVER=MATRIXSTORAGE` writes beside the deck: <jobname>.mas, .sti and .dof.
FE_FORMATS = ("abaqus", "calculix", "ansys", "nastran")
# length unit -> (metre, kilogram, newton) per unit of length, mass and force of the system:
# m-kg-s-N (SI), mm-t-s-N (the usual "SI-mm": t = 1000 kg, N/mm = 1000 N/m), in-lbf-s (mass
# unit lbf s²/in = 4.4482216152605 / 0.0254 kg; lbf exact by its definition, NIST SP 811)
FE_UNIT_SYSTEMS = {"m": (1.0, 1.0, 1.0), "mm": (1e-3, 1e3, 1.0),
                   "in": (0.0254, 4.4482216152605 / 0.0254, 4.4482216152605)}
ELASTIC = Table({
    "E": MATERIAL.fields["E"],
    "nu": MATERIAL.fields["nu"],
})
FE_MODEL = Table({
    "format": Field("str", REQUIRED, choices=FE_FORMATS),
    "inp": Field("path"),                          # Abaqus, CalculiX: the deck
    "mass": Field("path"),
    "stiffness": Field("path"),
    "dof": Field("path"),                          # CalculiX: the row -> node.direction map
    "dof_map": Field("path"),                      # ANSYS: the matrix's node blocks (MatrixMarket array)
    "full": Field("path"),                         # ANSYS: K, M and their DOFs in MAPDL's binary .full instead
    "nodes": Field("path"),                        # ANSYS: the node table
    "elements": Field("path"),                     # ANSYS: the element table
    "bdf": Field("path"),                          # Nastran: GRID, CTETRA/CHEXA and the DMIG matrices
    "stiffness_dmig": Field("str", None),          # Nastran: their DMIG names (default KAAX, MAAX)
    "mass_dmig": Field("str", None),
    "op4": Field("path"),                          # Nastran: K and M in an OP4 file instead of DMIG cards
    "stiffness_op4": Field("str", None),           # their matrix names in it (default KAA, MAA)
    "mass_op4": Field("str", None),
    "unit": Field("str", "m", choices=tuple(FE_UNIT_SYSTEMS)),
    "material": Field(ELASTIC),                    # E (Pa, SI), nu of the stresses; checked against K
})
FE_MODEL_FILES = ("inp", "mass", "stiffness", "dof", "dof_map", "full", "nodes", "elements", "bdf", "op4")
FE_MODEL_NEEDS = {"abaqus": ("inp", "mass", "stiffness"), "calculix": ("inp",),
                  "ansys": ("mass", "stiffness", "dof_map", "nodes", "elements"), "nastran": ("bdf",)}
ANSYS_FULL_NEEDS = ("full", "nodes", "elements")   # format "ansys" with its binary .full: the matrices' one file

SECTION = Table({
    "rectangle": Field("vec2", None, lambda v: None if min(v) > 0 else "both sides must be > 0"),
    "circle": Field("float", None, positive),
    "tube": Field("vec2", None, lambda v: None if v[0] > v[1] >= 0 else "needs d_out > d_in >= 0"),
    "A": Field("float", None, positive),
    "Iy": Field("float", None, positive),
    "Iz": Field("float", None, positive),
    "J": Field("float", None, positive),
})

BODY = Table({
    "name": Field("str", REQUIRED),
    "type": Field("str", "flexible", choices=("rigid", "flexible")),
    "model": Field("str", "solid", choices=("solid", "beam")),
    "geometry": Field(GEOMETRY),
    "fe_model": Field(FE_MODEL),
    "material": Field(MATERIAL),
    "regions": Field(MapOf(REGION)),
    "mesh": Field(MESH),
    "position": Field("vec3", [0.0, 0.0, 0.0], COORDINATE),
    "rotation": Field(ROTATION),
    "velocity": Field("vec3", [0.0, 0.0, 0.0], SPEED),
    "angular_velocity": Field("vec3", [0.0, 0.0, 0.0], SPIN),
    "reduction": Field(REDUCTION),
    "rom": Field("path"),
    "interfaces": Field(MapOf(INTERFACE)),
    "points": Field(MapOf("vec3")),
    "mass": Field("float", None, bounded(1e-9, 1e12, "kg: a grain of sand to a hundred supertankers")),
    "center_of_mass": Field("vec3", None, COORDINATE),
    "inertia": Field("mat3"),
    "centerline": Field("points", None, lambda pts: next(filter(None, map(COORDINATE, pts)), None)),
    "section": Field(SECTION),
    # a beam's elements: the dense eigensolver is for up to ~500, the sparse one far beyond
    "elements": Field("int", None, lambda v: None if 1 <= v <= 100_000 else "must be >= 1 and <= 100000"),
    "reference_conditions": Field("str", None, choices=("clamped", "pinned-sliding", "free")),
    "initial_modes": Field("floats"),             # modal coordinates q at t = 0
    "initial_mode_rates": Field("floats"),        # q̇ at t = 0
})

DRIVE = Table({
    "speed": Field("float", None, at_most(1e5, "rad/s or m/s")),
    "profile": Field("str", None, choices=("spin-up",)),
    "omega": Field("float", None, SPIN),
    "T": Field("float", None, positive),
})

JOINT = Table({
    "name": Field("str"),                          # names its reactions in the results; default joint<k>
    "type": Field("str", REQUIRED, choices=SCENE_TYPES),
    "bodies": Field("names2", REQUIRED),
    "axis": Field("direction", [0.0, 0.0, 1.0]),
    "axis2": Field("direction"),          # a universal joint's second axis
    "drive": Field(DRIVE),
})

FORCE = Table({
    "type": Field("str", REQUIRED, choices=("force", "torque", "spring-damper")),
    "at": Field("str"),                            # "body.point" | "body.interface" (force, torque)
    "value": Field("vec3", None, LOAD),            # N or N m, world frame, constant
    "bodies": Field("names2"),                     # the two ends of a spring-damper
    "anchor": Field("vec3", None, COORDINATE),     # world point of a "ground" end (default: the other end at t = 0)
    "stiffness": Field("float", 0.0, bounded(0.0, 1e15, "N/m; a steel bar of 1 m² section, 0.2 mm long")),
    "damping": Field("float", 0.0, bounded(0.0, 1e12, "N s/m")),
    "length": Field("float", None, bounded(0.0, 1e6, "m")),  # rest length; default: the distance at t = 0
})

# what a sensor reports besides its point's world position (and, on a flexible body, the point's
# elastic deflection): multibody/sensor_signals.py
SENSOR_KINDS = ("position", "velocity", "acceleration", "stress", "modes")

SENSOR = Table({
    "name": Field("str", REQUIRED),
    "body": Field("str", REQUIRED),
    "point": Field("point", REQUIRED),
    "kind": Field("str", "position", choices=SENSOR_KINDS),
    # a stress sensor on a beam: the fibre (y, z) of the section, m, in the element's axes
    # (x along the centreline, y = e_z × x, z = x × y); default the centreline
    "fibre": Field("vec2"),
})

SCENE = Table({
    "scene": Field(Table({
        "t_end": Field("float", 1.0, positive),
        "gravity": Field("vec3", [0.0, -9.81, 0.0], at_most(1e5, "m/s²; 1e4 g is a shock, not a mechanism's load")),
        "planar": Field("bool", False),
    }), {}),
    "solver": Field(Table({
        "method": Field("str", "generalized-alpha", choices=("generalized-alpha", "explicit")),
        # a steel wave crosses 1 µm in 2e-10 s: no mechanism needs a step below 1e-12 s, and the
        # iteration matrix's 1/dt² stays far inside doubles above it
        "dt": Field("float", 1e-3, bounded(1e-12, 1e6, "s")),
        "rho_inf": Field("float", 0.9, unit_interval),
        # Newton: the error left in x, θ/(1 − θ) max |Δx| (θ the contraction of the last two
        # updates), <= tol · max(1, |x|); below ~1e-15 double precision cannot resolve it
        "tol": Field("float", 1e-12, lambda v: None if 1e-15 <= v <= 1e-2 else
                     "must lie in [1e-15, 1e-2] (a relative Newton tolerance; doubles resolve ~1e-16)"),
        # a step converges when an iterate's correction is small: that takes a second iterate
        "max_iterations": Field("int", 20, bounded(2, 1000, "Newton iterations per step")),
        # stop when an elastic deflection exceeds this fraction of its body's size
        "max_deflection": Field("float", 0.1, positive),
        # step-size control on the flexible sensors' deflections (multibody/step_control.py), dt the
        # first step; step_tolerance: the share of the deflection signal the local errors may sum to;
        # dt_max (default t_end / 100) bounds the steps, and with them the rigid motion's step error,
        # which the control does not watch
        "adaptive": Field("bool", False),
        "dt_max": Field("float", None, positive),
        "step_tolerance": Field("float", 1e-3, lambda v: None if 0 < v < 1 else "must be > 0 and < 1 (a fraction "
                                                                                 "of the deflection signal)"),
    }), {}),
    # error estimates of each run's elastic deflections (multibody/accuracy.py), and a target the
    # run refines its model to meet (ffrf/accuracy_target.py): the estimated error of every named
    # sensor's deflection at most target x its deflection signal, or at most floor_m metres
    "accuracy": Field(Table({
        "estimate": Field("bool", True),
        "target": Field("float", None, target_problem),
        "sensors": Field("strlist"),                # default: every sensor on a flexible body
        "floor_m": Field("float", 0.0, non_negative),
        "max_models": Field("int", 12, lambda v: None if v >= 1 else "must be >= 1"),
    }), {}),
    # the animation's frames (multibody/results.py): at most `frames` (default 100) evenly spread
    # over the steps, or one every `frame_interval` seconds; first and last step always
    "output": Field(Table({
        "frames": Field("int", None, bounded(2, 100_000, "frames of the animation; first and last step are kept")),
        "frame_interval": Field("float", None, positive),
    }), {}),
    "bodies": Field(ListOf(BODY), REQUIRED),
    "joints": Field(ListOf(JOINT), []),
    "forces": Field(ListOf(FORCE), []),
    "sensors": Field(ListOf(SENSOR), []),
})


# --- validation ------------------------------------------------------------------------------

def _is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _numbers(v, n):
    return isinstance(v, list) and len(v) == n and all(_is_number(c) for c in v)


_SIMPLE = {
    "float": ("a finite number", _is_number, float),
    "int": ("an integer", lambda v: isinstance(v, int) and not isinstance(v, bool), int),
    "bool": ("true or false", lambda v: isinstance(v, bool), bool),
    "modes": ('an integer or "auto"', lambda v: v == "auto" or isinstance(v, int) and not isinstance(v, bool),
              lambda v: v),
    "str": ("a string", lambda v: isinstance(v, str), str),
    "path": ("a file path (string)", lambda v: isinstance(v, str) and v != "", str),
    "vec2": ("a list of 2 numbers", lambda v: _numbers(v, 2), lambda v: [float(c) for c in v]),
    "vec3": ("a list of 3 numbers", lambda v: _numbers(v, 3), lambda v: [float(c) for c in v]),
    # scaled to unit length on load, by hypot (no overflow or underflow on the way)
    "direction": ("a nonzero list of 3 numbers (a direction)", lambda v: _numbers(v, 3) and math.hypot(*v) > 0,
                  lambda v: [float(c) / math.hypot(*v) for c in v]),
    "mat3": ("a 3x3 list of numbers", lambda v: isinstance(v, list) and len(v) == 3
             and all(_numbers(r, 3) for r in v), lambda v: [[float(c) for c in r] for r in v]),
    "points": ("a list of at least 2 points [x, y, z]", lambda v: isinstance(v, list) and len(v) >= 2
               and all(_numbers(p, 3) for p in v), lambda v: [[float(c) for c in p] for p in v]),
    "floats": ("a list of numbers", lambda v: isinstance(v, list) and all(_is_number(c) for c in v),
               lambda v: [float(c) for c in v]),
    "strlist": ("a list of strings", lambda v: isinstance(v, list) and all(isinstance(s, str) for s in v), list),
    "names2": ("a list of 2 strings", lambda v: isinstance(v, list) and len(v) == 2
               and all(isinstance(s, str) for s in v), list),
    "point": ("a point [x, y, z] or a point name", lambda v: isinstance(v, str) or _numbers(v, 3),
              lambda v: v if isinstance(v, str) else [float(c) for c in v]),
}


def _validate(spec, value, path):
    if isinstance(spec, Table):
        if not isinstance(value, dict):
            raise InputError(path, value, "must be a table")
        unknown = sorted(set(value) - set(spec.fields))
        if unknown:
            raise InputError(f"{path}.{unknown[0]}" if path else unknown[0], value[unknown[0]],
                             f"unknown key; {did_you_mean(unknown[0], spec.fields)}allowed: {', '.join(spec.fields)}")
        if spec.one_of:
            present = [k for k in spec.one_of if k in value]
            if len(present) != 1:
                raise InputError(path, sorted(value), f"needs exactly one of: {', '.join(spec.one_of)}")
        out = {}
        for key, f in spec.fields.items():
            sub = f"{path}.{key}" if path else key
            if key in value:
                out[key] = _validate_field(f, value[key], sub)
            elif f.default is REQUIRED:
                raise InputError(sub, None, "is required")
            elif f.default is not None:
                out[key] = _validate_field(f, copy.deepcopy(f.default), sub)
        return out
    if isinstance(spec, ListOf):
        if not isinstance(value, list):
            raise InputError(path, value, "must be an array of tables ([[...]])")
        items = []
        for i, item in enumerate(value):
            name = item.get("name") if isinstance(item, dict) else None
            items.append(_validate(spec.item, item, f"{path}.{name}" if isinstance(name, str) else f"{path}[{i}]"))
        return items
    if isinstance(spec, MapOf):
        if not isinstance(value, dict):
            raise InputError(path, value, "must be a table")
        return {k: _validate_field(Field(spec.item, REQUIRED), v, f"{path}.{k}") for k, v in value.items()}
    raise TypeError(spec)


def _validate_field(f: Field, value, path):
    if not isinstance(f.kind, str):
        return _validate(f.kind, value, path)
    what, ok, convert = _SIMPLE[f.kind]
    if not ok(value):
        raise InputError(path, value, f"must be {what}")
    value = convert(value)
    if f.choices and value not in f.choices:
        raise InputError(path, value, f"allowed: {', '.join(map(str, f.choices))}")
    if f.check is not None:
        message = f.check(value)
        if message:
            raise InputError(path, value, message)
    return value


# --- the scene object ------------------------------------------------------------------------

@dataclass
class Scene:
    """A validated scene: `data` holds every key with defaults filled; paths are resolved
    relative to `base_dir` (the scene file's folder)."""
    data: dict
    base_dir: Path = field(default_factory=Path.cwd)
    source: str = "<dict>"

    @property
    def bodies(self) -> list[dict]:
        return self.data["bodies"]

    def body(self, name: str) -> dict:
        for b in self.bodies:
            if b["name"] == name:
                return b
        names = [b["name"] for b in self.bodies]
        raise InputError("--body", name, f"unknown body; {did_you_mean(name, names)}allowed: {', '.join(names)}")

    def resolve(self, path: str) -> Path:
        p = Path(path).expanduser()
        return p if p.is_absolute() else (self.base_dir / p)


# Names of bodies, their interfaces and points, joints and sensors: they name files in the build cache
# and columns of the results, so a small safe set.
NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_-]{0,63}\Z")
NAME_RULE = "1 to 64 letters, digits, '_' or '-', not starting with '-'"
MAX_STEPS = 10 ** 7          # t_end / dt: every step is recorded (a row of the history each)


def _check_names(where: str, names: list, reserved=(), keys: bool = False):
    """Each name of the list (entries' `name`, or with `keys` a table's keys) is of the NAME set,
    unique, and not reserved."""
    for i, n in enumerate(names):
        ok = isinstance(n, str) and NAME.match(n)
        field = where if keys else f"{where}.{n}.name" if ok else f"{where}[{i}].name"
        if not ok:
            raise InputError(field, n, f"allowed: {NAME_RULE}")
        if n in reserved:
            raise InputError(field, n, f"is reserved ({', '.join(reserved)}); choose another")
        if names.count(n) > 1:
            raise InputError(field, n, "must be unique")


def scene_from_dict(data: dict, base_dir=None, source="<dict>") -> Scene:
    """Validate a scene given as a dict (the Python API's entry point)."""
    checked = _validate(SCENE, data, "")
    names = [b["name"] for b in checked["bodies"]]
    if not names:
        raise InputError("bodies", [], "needs at least one [[bodies]] entry")
    _check_names("bodies", names, reserved=("ground",))
    _check_names("sensors", [s["name"] for s in checked["sensors"]])
    for k, j in enumerate(checked["joints"]):
        if j.get("name") is None:
            j["name"] = f"joint{k}"
    _check_names("joints", [j["name"] for j in checked["joints"]])
    for b in checked["bodies"]:
        _check_body(b, checked["scene"]["planar"])
    _check_steps(checked)
    if {"frames", "frame_interval"} <= set(checked["output"]):
        raise InputError("output.frame_interval", checked["output"]["frame_interval"],
                         "give output.frames or output.frame_interval, not both")
    scene = Scene(checked, Path(base_dir) if base_dir else Path.cwd(), source)
    check_references(checked, scene.resolve)
    return scene


def _check_steps(data: dict):
    """Fixed steps reach t_end exactly (dt divides it); no run records more than MAX_STEPS."""
    t_end, dt = data["scene"]["t_end"], data["solver"]["dt"]
    n = t_end / dt
    if n < 1 - 1e-9:
        raise InputError("scene.t_end", t_end, f"is shorter than one step (solver.dt = {dt:g} s); allowed: at least dt")
    if not n <= MAX_STEPS:
        raise InputError("solver.dt", dt, f"with scene.t_end = {t_end:g} s makes {n:.3g} steps; allowed: at most "
                                          f"{MAX_STEPS:.0e} (every step is recorded): a larger dt or a shorter t_end")
    if not data["solver"]["adaptive"] and abs(n - round(n)) > 1e-9 * max(n, 1.0):
        near = t_end / max(round(n), 1)
        raise InputError("solver.dt", dt, f"must divide scene.t_end = {t_end:g} s (the run ends at t_end exactly): "
                                          f"for example {near:.6g} s ({max(round(n), 1)} steps)")


def _check_body(b: dict, planar: bool):
    where = f"bodies.{b['name']}"
    _check_names(f"{where}.interfaces", list(b.get("interfaces", {})), keys=True)
    _check_names(f"{where}.points", list(b.get("points", {})), keys=True)
    both = sorted(set(b.get("interfaces", {})) & set(b.get("points", {})))
    if both:
        raise InputError(f"{where}.points.{both[0]}", both[0], "is also an interface's name: a body's interfaces "
                                                               "and points need distinct names")
    if "inertia" in b:
        _check_inertia(f"{where}.inertia", b["inertia"], planar)
    if "fe_model" in b:
        _check_fe_model(b, where)
    elif b["type"] == "flexible" and b["model"] == "solid" and "rom" not in b:
        for key in ("geometry", "material", "mesh"):
            if key not in b:
                raise InputError(f"{where}.{key}", None, "is required for a flexible solid body")
    if b["type"] == "rigid" and "geometry" not in b and "fe_model" not in b and "mass" not in b:
        raise InputError(f"{where}.mass", None, "a rigid body needs either geometry+material, fe_model or mass")
    if b["type"] == "rigid" and "mass" in b and "rom" not in b:
        missing = next((k for k in ("center_of_mass", "inertia") if k not in b), None)
        if missing:
            raise InputError(f"{where}.{missing}", None, "a rigid body with mass needs center_of_mass and inertia")
    if "geometry" in b and "material" not in b:
        raise InputError(f"{where}.material", None, "is required with geometry")
    if "geometry" in b and "mesh" not in b:
        raise InputError(f"{where}.mesh", None, "is required with geometry (mesh = { size = ... })")


def _check_fe_model(b: dict, where: str):
    """An imported FE model stands in for geometry, material and mesh; its matrix files are
    named (Abaqus; ANSYS: MatrixMarket files and a DOF map, or MAPDL's one binary .full) or
    default to CalculiX's beside the deck. Its mesh is given, so no local
    mesh sizes. Whether its stresses (and so geometric stiffening) are available is known once
    K is read (preprocess/fe_import/elastic.py)."""
    fe = b["fe_model"]
    for key in ("geometry", "material", "regions", "mesh", "rom"):
        if key in b:
            raise InputError(f"{where}.{key}", b[key], "give either fe_model or geometry/material/mesh/rom, not both")
    if b["model"] != "solid":
        raise InputError(f"{where}.model", b["model"], "allowed: solid with fe_model")
    kind = fe["format"]
    needs = ANSYS_FULL_NEEDS if kind == "ansys" and "full" in fe else FE_MODEL_NEEDS[kind]
    other = "; or full, nodes, elements" if kind == "ansys" and "full" not in fe else ""
    for key in needs:
        if key not in fe:
            raise InputError(f"{where}.fe_model.{key}", None, f"is required with format '{kind}' (needs: "
                             f"{', '.join(needs)}{other})")
    if kind == "calculix":
        stem = fe["inp"][:-4] if fe["inp"].lower().endswith(".inp") else fe["inp"]
        for key, ext in (("mass", ".mas"), ("stiffness", ".sti"), ("dof", ".dof")):
            fe.setdefault(key, stem + ext)
    _matrix_names(fe, kind, where)
    allowed = set(needs) | ({"mass", "stiffness", "dof"} if kind == "calculix" else set()) \
        | ({"op4"} if kind == "nastran" else set())
    for key in sorted(set(FE_MODEL_FILES) - allowed):
        if key in fe:
            with_full = " with full (the .full holds K, M and their DOFs)" if needs is ANSYS_FULL_NEEDS else ""
            raise InputError(f"{where}.fe_model.{key}", fe[key], f"is not a file of format '{kind}'{with_full}; "
                             f"allowed: {', '.join(sorted(allowed))}")
    for name, itf in b.get("interfaces", {}).items():
        if "mesh_size" in itf:
            raise InputError(f"{where}.interfaces.{name}.mesh_size", itf["mesh_size"],
                             "has no meaning with fe_model (the mesh is imported); remove it")


def _matrix_names(fe: dict, kind: str, where: str):
    """Nastran's K and M by name: DMIG cards of the deck (default KAAX, MAAX), or with `op4` the
    matrices of that OP4 file (default KAA, MAA, the a-set names of Nastran's OUTPUT4)."""
    source = "op4" if "op4" in fe else "dmig"
    for other in ("dmig", "op4"):
        for key in (f"stiffness_{other}", f"mass_{other}"):
            if key in fe and (kind != "nastran" or other != source):
                allowed = "is for format 'nastran' only" if kind != "nastran" else \
                    ("names a DMIG card, but op4 is given; allowed with op4: stiffness_op4, mass_op4" if other == "dmig"
                     else "names a matrix of an op4 file; give op4 = \"FILE.op4\" with it, or stiffness_dmig")
                raise InputError(f"{where}.fe_model.{key}", fe[key], allowed)
    if kind == "nastran":
        defaults = {"dmig": ("KAAX", "MAAX"), "op4": ("KAA", "MAA")}[source]
        fe.setdefault(f"stiffness_{source}", defaults[0])
        fe.setdefault(f"mass_{source}", defaults[1])


def _check_inertia(where: str, inertia, planar: bool):
    """A physical inertia tensor: symmetric, positive definite, each principal moment at most the
    sum of the other two (the triangle inequality of a mass distribution's moments). A planar
    scene uses only the moment about z; the others need only be positive there."""
    import numpy as np

    J = np.asarray(inertia, float)
    scale = float(np.abs(J).max()) if np.isfinite(J).all() else float("nan")
    if not scale > 0 or np.abs(J - J.T).max() > 1e-9 * scale:
        raise InputError(where, inertia, "must be a symmetric 3x3 matrix (kg m², about the centre of mass)")
    m = np.linalg.eigvalsh(J)
    if m[0] <= 0 or not planar and m[2] > (m[0] + m[1]) * (1 + 1e-9):
        raise InputError(where, inertia, f"principal moments {', '.join(f'{v:.4g}' for v in m)} kg m²: must be "
                                         "positive" + ("" if planar else ", each at most the sum of the other two"))


def read_scene_file(path) -> dict:
    """The TOML scene file as written (not validated, no defaults): what `ffrf study` varies."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:                     # missing, a folder, no permission, a symlink loop, ...
        raise InputError("SCENE", str(path), f"cannot be read ({(e.strerror or str(e)).lower()})") from None
    except UnicodeDecodeError as e:
        raise InputError("SCENE", str(path), f"is not UTF-8 text (byte {e.start}): TOML files are UTF-8") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise InputError("SCENE", str(path), f"is not valid TOML ({e})") from None


def load_scene(path) -> Scene:
    """Read and validate a TOML scene file."""
    path = Path(path)
    return scene_from_dict(read_scene_file(path), base_dir=path.resolve().parent, source=str(path))
