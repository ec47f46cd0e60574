"""Write a simulation `History` as the results folder of `ffrf simulate` (docs/design.md section 3):

  sensors.csv        t, then per sensor <s>.x,<s>.y,<s>.z (world position, m), on a flexible
                     body <s>.dx,<s>.dy,<s>.dz (elastic deflection, body axes, m), and by its
                     kind <s>.vx.. (m/s), <s>.ax.. (m/s²), <s>.xx..<s>.von_mises (Pa) or
                     <s>.q0.. (sensor_signals.py); one row per step, %.17g (round-trips)
  results.h5         format "ffrf-results", version 3: every array of the History (schema below)
  sensors.png        x, y, z of each sensor against t
  deflection.png     each flexible sensor's elastic deflection, with its error estimate as a band
  energy.png         kinetic, potential, elastic, total, the drives' work; the work balance's residual
  reactions.png      each joint's force and torque (world axes), when the scene has joints
  constraints.png    max |Φ| against t, log axis, the round-off level of the mechanism's size marked
  animation.pvd      ParaView collection (one part per body, timestep = t) of
  animation/<body>_<frame:04d>.vtu   each body's shape (multibody/shapes.py: a solid's mesh, a beam's
                     swept centreline, a rigid body's bar or box) in world coordinates,
                     x = R + A (X + u), u = (modes @ q).reshape(n, 3), with point data
                     `displacement` (A u, world frame) and `von_mises` (when the ROM has stress
                     modes); float32, zlib-compressed binary. The PVD notes the suggested warp factor.
                     Frames: at most `max_frames` (default DEFAULT_FRAMES) evenly spread over the
                     steps, or one every `frame_interval` seconds; first and last step always
  manifest.json      the run that wrote the folder: its id (also results.h5's `run`), the scene,
                     ffrf's version, the time, and each file's size and SHA-256

All or nothing: everything is written into a new folder beside `out_dir`, which then replaces
`out_dir` whole in one rename (contracts/files.py atomic_folder). Until then `out_dir` keeps
the previous run's results; after it, only this run's. A killed run leaves the previous results,
and a temporary folder the next run removes. An existing `out_dir` that holds anything but
results is refused, not replaced.

results.h5 layout:
  attrs: format, version, run, units, n_steps, n_coordinates, n_multipliers
  t (N,), coordinates (N, n), coordinate_names (n,) strings, velocities (N, n),
  multipliers (N, nc), multiplier_names (nc,) strings "<joint>.<row>", "<body>.|p|" (empty when
  not known), constraint_residual (N,), animation_frames (F,) step indices,
  energy/<kinetic|potential|elastic|total|…> (N,), sensors/<name> (N, 3),
  deflections/<name> (N, 3) (body axes), signals/<name> (N, k) with attrs kind, unit,
  components (sensors of kinds other than position), reactions/<joint>/{force, torque} (N, 3) (world axes,
  torque about the joint's point) with attr on (the body), drive_power/<joint> (N,) W,
  estimates/<name>/band (N,) (m) with attrs signal_m,
  total_m, <source>_m (NaN where not estimated) and <source>_note (multibody/accuracy.py),
  bodies/<name>/{R (N, 3), A (N, 3, 3), q (N, m)} with attrs rom, rom_input_hash, animated,
  suggested_scale (the warp factor that draws its largest deflection at SCALE_SHARE of its size;
  NaN for a body that does not deform); root attr suggested_scale: the animation's (the smallest).

VTU files are written with meshio when it can be imported, else with a small built-in ASCII
writer (multibody depends only on numpy, scipy and h5py). Plots use matplotlib's Agg canvas
(no pyplot state, no display needed).
"""
from __future__ import annotations

import datetime
import hashlib
import json
import math
import uuid
import warnings
from pathlib import Path
from xml.sax.saxutils import quoteattr

import h5py
import numpy as np

from contracts.errors import InputError
from contracts.files import atomic_folder, fault_point

from .history import ENERGY_KEYS, History, check_history
from .shapes import Shape, file_stem, rom_shape
from .stress import modal_stress, von_mises

FORMAT_NAME = "ffrf-results"
MANIFEST_FORMAT = "ffrf-results-manifest"
RESULTS_VERSION = 3                # 2: deflections, estimates; 3: reactions, drive power, multiplier names
ANIMATION_DIR = "animation"

VTK_CELL_TYPES = {"triangle": 5, "tetra": 10, "tetra10": 24}
ROUNDOFF_ULPS = 10           # the constraint plot's round-off level: this many ulp of the mechanism's size
DEFAULT_FRAMES = 100               # frames of the animation when the scene names none
SCALE_SHARE = 0.1                  # the suggested warp factor draws the largest deflection at this
                                   # share of the body's size


# ---------------------------------------------------------------- the entry point

def write_results(out_dir, history: History, max_frames: int = DEFAULT_FRAMES, estimates: dict | None = None,
                  run_info: dict | None = None, frame_interval: float | None = None,
                  shapes: dict | None = None) -> dict:
    """Write the results of `history` (and the error `estimates` of multibody.accuracy) into
    `out_dir`, replacing the whole folder at once (contracts/files.py atomic_folder). Returns
    {output name: Path}: "sensors.csv", "results.h5", "sensors.png", "energy.png",
    "constraints.png", "manifest.json", "deflection.png" when a body has modes, "reactions.png"
    when the scene has joints, and "animation.pvd" + "animation" (the frame folder) when a body
    has a shape. `shapes`: {body name: multibody.shapes.Shape} (multibody.shapes.scene_shapes);
    by default each body's from its ROM alone, none for a body without a ROM. Frames: at most
    `max_frames`, or with `frame_interval` (s) one every that long. `run_info` (what ran: scene,
    version) goes into the manifest."""
    h = check_history(history)
    check_frames(max_frames, frame_interval)
    out_dir = Path(out_dir)
    meshes = _meshes(h, shapes)
    frames = frame_indices(len(h.t), int(max_frames)) if frame_interval is None else \
        interval_indices(h.t, float(frame_interval))
    run = uuid.uuid4().hex
    with atomic_folder(out_dir) as folder:
        files = _write_all(folder, h, meshes, frames, estimates or {}, run)
        write_manifest(folder, files, run, run_info or {})
    out = {name: out_dir / name for name in files if "/" not in name}
    out["manifest.json"] = out_dir / "manifest.json"
    if meshes:
        out[ANIMATION_DIR] = out_dir / ANIMATION_DIR
    return out


def _write_all(folder: Path, h: History, meshes: dict, frames: np.ndarray, estimates: dict, run: str) -> list:
    """Every output into `folder`; returns their paths relative to it."""
    files, scales = [], {}
    if meshes:
        (folder / ANIMATION_DIR).mkdir()
        scales = suggested_scales(h, meshes, frames)
        files += write_animation(folder, h, meshes, frames, warp_factor(scales))
        files.append("animation.pvd")
        fault_point("results:animation-written")
    write_sensors_csv(folder / "sensors.csv", h.t, h.sensors, h.deflections, h.signals)
    write_results_h5(folder / "results.h5", h, frames if meshes else np.zeros(0, dtype=np.int64), meshes,
                     estimates, run)
    if meshes:
        write_scales_h5(folder / "results.h5", h, scales)
    plot_sensors(folder / "sensors.png", h.t, h.sensors)
    largest = largest_deflections(h)
    if h.deflections or largest:
        plot_deflections(folder / "deflection.png", h.t, h.deflections, estimates, largest)
        files.append("deflection.png")
    plot_energy(folder / "energy.png", h.t, h.energy, h.drive_power)
    plot_constraints(folder / "constraints.png", h.t, h.constraint_residual, size_of(h))
    if h.reactions:
        plot_reactions(folder / "reactions.png", h.t, h.reactions, size_of(h))
        files.append("reactions.png")
    return files + ["sensors.csv", "results.h5", "sensors.png", "energy.png", "constraints.png"]


def write_manifest(folder: Path, files: list, run: str, run_info: dict):
    """manifest.json: the run that wrote the folder (its id is also results.h5's `run`
    attribute), what ran, and each file's size and SHA-256, so a folder can be checked whole."""
    listing = {name: {"bytes": (folder / name).stat().st_size, "sha256": file_sha256(folder / name)}
               for name in sorted(files)}
    manifest = {"format": MANIFEST_FORMAT, "version": 1, "run": run,
                "written_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                **run_info, "files": listing}
    (folder / "manifest.json").write_text(json.dumps(manifest, indent=1) + "\n")


def file_sha256(path: Path) -> str:
    """The hex SHA-256 of a file's bytes, read in blocks of 1 MiB."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def check_manifest(out_dir) -> dict:
    """The manifest of a results folder, after checking that the folder holds exactly the files
    it lists, with their sizes and SHA-256, and that results.h5 names the same run."""
    out_dir = Path(out_dir)
    try:
        manifest = json.loads((out_dir / "manifest.json").read_text())
        manifest["files"], manifest["run"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise InputError(f"{out_dir}/manifest.json", type(e).__name__, "allowed: the manifest a run wrote") from None
    present = {str(p.relative_to(out_dir)) for p in out_dir.rglob("*") if p.is_file()} - {"manifest.json"}
    if present != set(manifest["files"]):
        raise InputError(f"{out_dir} files", sorted(present ^ set(manifest["files"])),
                         "differ from its manifest.json")
    for name, entry in manifest["files"].items():
        if file_sha256(out_dir / name) != entry["sha256"]:
            raise InputError(f"{out_dir / name} SHA-256", entry["sha256"], "differs from its manifest.json")
    with h5py.File(out_dir / "results.h5", "r") as f:
        if f.attrs.get("run") != manifest["run"]:
            raise InputError(f"{out_dir}/results.h5 run", f.attrs.get("run"), f"allowed: {manifest['run']} (the manifest's)")
    return manifest


# ---------------------------------------------------------------- arrays

def check_frames(max_frames, frame_interval=None, field: str = "max_frames"):
    """Refuse a frame count that is not an integer >= 2 or an interval that is not > 0 (s)."""
    if isinstance(max_frames, bool) or not isinstance(max_frames, (int, np.integer)) or max_frames < 2:
        raise InputError(field, max_frames, "allowed: an integer >= 2 (first and last step are kept)")
    if frame_interval is not None and not (isinstance(frame_interval, (int, float, np.floating))
                                           and not isinstance(frame_interval, bool)
                                           and math.isfinite(frame_interval) and frame_interval > 0):
        raise InputError("frame_interval", frame_interval, "allowed: a time > 0 (s)")


def frame_indices(n_steps: int, max_frames: int) -> np.ndarray:
    """At most `max_frames` step indices, evenly spread over 0..n_steps-1, first and last included."""
    if n_steps <= max_frames:
        return np.arange(n_steps)
    return np.round(np.linspace(0.0, n_steps - 1, max_frames)).astype(np.int64)   # step > 1: distinct


def interval_indices(t, interval: float) -> np.ndarray:
    """The step nearest each time t[0] + k * interval up to t[-1], and the last step (distinct,
    increasing): one frame every `interval` seconds on any step sequence (adaptive ones too)."""
    t = np.asarray(t, dtype=float)
    if len(t) < 2:
        return np.arange(len(t))
    targets = t[0] + interval * np.arange(int(math.floor((t[-1] - t[0]) / interval * (1 + 1e-12))) + 1)
    right = np.clip(np.searchsorted(t, targets), 1, len(t) - 1)
    nearest = np.where(np.abs(t[right - 1] - targets) <= np.abs(t[right] - targets), right - 1, right)
    return np.unique(np.append(nearest, len(t) - 1)).astype(np.int64)


def frame_count(n_steps: int, max_frames: int, t_span: float, frame_interval: float | None = None) -> int:
    """How many frames a run of `n_steps` steps over `t_span` seconds writes (the size check's
    count, before the run: an interval's frames are at most t_span / interval + 2)."""
    if frame_interval is None:
        return min(n_steps, max_frames)
    return min(n_steps, int(math.floor(t_span / frame_interval * (1 + 1e-12))) + 2)


def deformed_points(nodes, modes, R, A, q):
    """World positions x = R + A (X + u) and world displacements A u, u = (modes @ q).reshape(n, 3),
    for body-frame nodes X (n, 3), modes (3n, m), R (3,), A (3, 3), q (m,)."""
    nodes = np.asarray(nodes, dtype=float)
    u = (np.asarray(modes, dtype=float) @ np.asarray(q, dtype=float)).reshape(nodes.shape)
    A = np.asarray(A, dtype=float)
    return np.asarray(R, dtype=float) + (nodes + u) @ A.T, u @ A.T


def energy_scale(energy: dict) -> float:
    """The energy scale of a run: the largest finite |kinetic|, |potential|, |elastic| over time."""
    vals = [np.abs(np.asarray(energy[k], dtype=float)) for k in ("kinetic", "potential", "elastic") if k in energy]
    vals = np.concatenate(vals) if vals else np.zeros(0)
    vals = vals[np.isfinite(vals)]
    return float(vals.max()) if vals.size else 0.0


def relative_drift(total, scale: float) -> np.ndarray:
    """(E(t) − E(0)) / max(|E(0)|, scale), the denominator 1 J if both are zero."""
    total = np.asarray(total, dtype=float)
    den = max(abs(float(total[0])), float(scale))
    return (total - total[0]) / (den if den > 0 and np.isfinite(den) else 1.0)


# ---------------------------------------------------------------- the animation

def _meshes(h: History, shapes: dict | None) -> dict:
    """{body index: (file stem, Shape)} of each body drawn: its Shape in `shapes`, or by default
    the one of its ROM (none for a body without a ROM); checked against its modal coordinates."""
    out, stems = {}, {}
    for i, b in enumerate(h.bodies):
        where = f"history.bodies.{b.name}.rom"
        if shapes is not None:
            shape = shapes.get(b.name)
        else:
            shape = None if b.rom is None else rom_shape(b.rom, where=where)
        if shape is None:
            continue
        if not isinstance(shape, Shape):
            raise InputError(f"shapes.{b.name}", f"<{type(shape).__name__}>", "allowed: a multibody.shapes.Shape")
        if shape.modes.shape != (3 * len(shape.points), b.q.shape[1]):
            raise InputError(f"{where}.modes shape", shape.modes.shape,
                             f"allowed: ({3 * len(shape.points)}, {b.q.shape[1]})")
        stem = file_stem(b.name)
        if stem in stems:
            raise InputError(f"history.bodies.{b.name}.name", b.name,
                             f"gives the same animation file name as body '{stems[stem]}'")
        stems[stem] = b.name
        out[i] = (stem, shape)
    return out


def max_deflection(modes, q) -> float:
    """The largest |u| of a point over the rows of `q` (F, m), u = (modes @ q_k).reshape(n, 3)."""
    top = 0.0
    for qk in np.asarray(q, dtype=float):
        top = max(top, float(np.linalg.norm((modes @ qk).reshape(-1, 3), axis=1).max(initial=0.0)))
    return top


def suggested_scales(h: History, meshes: dict, frames: np.ndarray) -> dict:
    """{body index: warp factor} of each drawn body: SCALE_SHARE x its size / its largest
    deflection over the frames, NaN for a body that does not deform."""
    out = {}
    for i, (_, shape) in meshes.items():
        top = max_deflection(shape.modes, h.bodies[i].q[frames]) if shape.modes.shape[1] else 0.0
        out[i] = SCALE_SHARE * shape.size / top if top > 0 and math.isfinite(top) else math.nan
    return out


def warp_factor(scales: dict) -> float:
    """The animation's warp factor: the smallest of the bodies' (none over-drawn), 1 without deformation."""
    finite = [v for v in scales.values() if math.isfinite(v)]
    return min(finite) if finite else 1.0


def write_animation(folder: Path, h: History, meshes: dict, frames: np.ndarray, warp: float = 1.0) -> list:
    """The VTU frames of every drawn body and the PVD listing them; returns the frame paths
    relative to `folder` (the PVD is folder/animation.pvd). `warp`: the suggested warp factor,
    noted in the PVD."""
    entries, files = [], []
    for part, (i, (stem, shape)) in enumerate(meshes.items()):
        b = h.bodies[i]
        for k, step in enumerate(frames):
            x, d = deformed_points(shape.points, shape.modes, b.R[step], b.A[step], b.q[step])
            data = {"displacement": d}
            if shape.stress_modes is not None:
                data["von_mises"] = von_mises(modal_stress(shape.stress_modes, b.q[step]))
            rel = f"{ANIMATION_DIR}/{stem}_{k:04d}.vtu"
            write_vtu(folder / rel, x, shape.kind, shape.cells, data)
            entries.append((float(h.t[step]), part, rel))
            files.append(rel)
    write_pvd(folder / "animation.pvd", entries, warp)
    return files


def write_scales_h5(path: Path, h: History, scales: dict):
    """The suggested warp factors into results.h5: attr suggested_scale of bodies/<name> (NaN
    for a body not drawn or not deforming) and of the file (the animation's)."""
    with h5py.File(path, "a") as f:
        f.attrs["suggested_scale"] = warp_factor(scales)
        for i, b in enumerate(h.bodies):
            f["bodies"][b.name].attrs["suggested_scale"] = scales.get(i, math.nan)


def _import_meshio():
    try:
        import meshio
    except ImportError:
        return None
    return meshio


def write_vtu(path: Path, points, kind: str, cells, point_data: dict):
    """An unstructured-grid VTU of one cell kind ("triangle" | "tetra" | "tetra10", VTK node
    order). float32 values and int32 connectivity, zlib-compressed binary (VTK's
    vtkZLibDataCompressor): a visualisation copy, results.h5 keeps float64. lzma stores the
    demo's 100 frames in 17 MB against zlib's 20 MB but took 6.0 s against ~1 s to write them,
    half of the demo's time."""
    meshio = _import_meshio()
    if meshio is not None:
        mesh = meshio.Mesh(np.asarray(points, dtype=np.float32), [(kind, np.asarray(cells, dtype=np.int32))],
                           point_data={k: np.asarray(v, dtype=np.float32) for k, v in point_data.items()})
        meshio.write(str(path), mesh, file_format="vtu", binary=True, compression="zlib")
    else:
        _write_vtu_ascii(path, points, kind, cells, point_data)


def _numbers(a, fmt: str) -> str:
    a = np.asarray(a).ravel()
    return " ".join(fmt % v for v in a)


def _write_vtu_ascii(path: Path, points, kind: str, cells, point_data: dict):
    """The fallback VTU writer (ASCII, %.17g, no dependencies)."""
    points, cells = np.asarray(points, dtype=float), np.asarray(cells, dtype=np.int64)
    c, k = cells.shape
    arrays = []
    for name, v in point_data.items():
        v = np.asarray(v, dtype=float)
        ncomp = "" if v.ndim == 1 else f' NumberOfComponents="{v.shape[1]}"'          # scalars: none
        arrays.append(f'<DataArray type="Float64" Name={quoteattr(name)}{ncomp} '
                      f'format="ascii">{_numbers(v, "%.17g")}</DataArray>')
    text = "\n".join([
        '<?xml version="1.0"?>',
        '<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">',
        "<UnstructuredGrid>",
        f'<Piece NumberOfPoints="{len(points)}" NumberOfCells="{c}">',
        f'<Points><DataArray type="Float64" NumberOfComponents="3" format="ascii">'
        f'{_numbers(points, "%.17g")}</DataArray></Points>',
        "<Cells>",
        f'<DataArray type="Int64" Name="connectivity" format="ascii">{_numbers(cells, "%d")}</DataArray>',
        f'<DataArray type="Int64" Name="offsets" format="ascii">{_numbers(k * np.arange(1, c + 1), "%d")}'
        "</DataArray>",
        f'<DataArray type="UInt8" Name="types" format="ascii">'
        f'{_numbers(np.full(c, VTK_CELL_TYPES[kind]), "%d")}</DataArray>',
        "</Cells>",
        "<PointData>", *arrays, "</PointData>",
        "</Piece>", "</UnstructuredGrid>", "</VTKFile>", ""])
    path.write_text(text)


def write_pvd(path: Path, entries: list, warp: float = 1.0):
    """A ParaView collection of (time, part, relative file) entries, with a note of the
    suggested warp factor."""
    lines = ['<?xml version="1.0"?>',
             f"<!-- elastic deflections are small: in ParaView apply Warp By Vector, vector displacement, "
             f"scale factor {warp:.3g} (the largest deflection drawn at {SCALE_SHARE:g} of its body's size; "
             f"also results.h5's attribute suggested_scale) -->",
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">', "  <Collection>"]
    lines += [f'    <DataSet timestep="{t!r}" group="" part="{part}" file={quoteattr(rel)}/>'
              for t, part, rel in entries]
    lines += ["  </Collection>", "</VTKFile>", ""]
    path.write_text("\n".join(lines))


# ---------------------------------------------------------------- tables

POSITION, DEFLECTION = ("x", "y", "z"), ("dx", "dy", "dz")


def write_sensors_csv(path: Path, t, sensors: dict, deflections: dict | None = None, signals: dict | None = None):
    """t, then each sensor's world x, y, z, (where given) its elastic deflection dx, dy, dz and
    its signal's components (sensor_signals.py: vx.., ax.., xx..von_mises, q0..), one row per
    step, %.17g (exact float round trip)."""
    deflections, signals = deflections or {}, signals or {}
    header, cols = ["t"], [np.asarray(t, dtype=float)]
    for s, v in sensors.items():
        header += [f"{s}.{c}" for c in POSITION]
        cols.append(np.asarray(v, dtype=float))
        if s in deflections:
            header += [f"{s}.{c}" for c in DEFLECTION]
            cols.append(np.asarray(deflections[s], dtype=float))
        if s in signals:
            header += [f"{s}.{c}" for c in signals[s].components]
            cols.append(np.asarray(signals[s].values, dtype=float))
    np.savetxt(path, np.column_stack(cols), fmt="%.17g", delimiter=",", header=",".join(header), comments="")


def _sensor_columns(cols: list) -> dict | None:
    """{sensor: (first column, has deflection)} of a sensors.csv header, or None if it is not one."""
    out, i = {}, 1
    while i < len(cols):
        name = cols[i].rpartition(".")[0]
        if not name or name in out or cols[i:i + 3] != [f"{name}.{c}" for c in POSITION]:
            return None
        defl = cols[i + 3:i + 6] == [f"{name}.{c}" for c in DEFLECTION]
        out[name] = (i, defl)
        i += 6 if defl else 3
        while i < len(cols) and cols[i].rpartition(".")[0] == name:     # its signal's columns
            i += 1
    return out


def read_sensors_csv(path, field: str = "sensors.csv") -> tuple[np.ndarray, dict, dict]:
    """The times (N,), {sensor: (N, 3) world positions} and {sensor: (N, 3) elastic deflections}
    (sensors on flexible bodies) of a sensors.csv (the format above); errors name `field` (the
    option or file the user gave)."""
    path = Path(path)
    try:
        header = path.read_text().splitlines()[0] if path.stat().st_size else ""
    except (FileNotFoundError, IsADirectoryError, PermissionError) as e:
        raise InputError(field, str(path), f"cannot be read ({e.strerror.lower()})") from None
    cols = header.split(",")
    layout = _sensor_columns(cols) if cols[0] == "t" else None
    if layout is None:
        raise InputError(field, str(path), "is not a sensors.csv: the header must be t, then per sensor "
                                           "<sensor>.x,<sensor>.y,<sensor>.z[,<sensor>.dx,<sensor>.dy,<sensor>.dz]")
    with warnings.catch_warnings():              # numpy's own words on an empty file: said below instead
        warnings.simplefilter("ignore")
        try:
            data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        except ValueError:
            data = None
    if data is not None and data.size == 0:      # a header alone
        data = np.empty((0, len(cols)))
    if data is None or data.shape[1] != len(cols):
        raise InputError(field, str(path), f"has a row that is not {len(cols)} numbers separated by commas "
                                           "(one per column of its header)")
    if data.shape[0] < 2:
        raise InputError(field, str(path), f"has {data.shape[0]} row(s) of numbers; allowed: at least 2")
    bad = np.flatnonzero(~np.isfinite(data).all(axis=1))
    if bad.size:
        raise InputError(field, str(path), f"row {bad[0] + 2} holds a value that is not finite (nan or inf); "
                                           "allowed: finite numbers")
    t = data[:, 0]
    if np.any(np.diff(t) <= 0):
        raise InputError(field, str(path), "times must increase from row to row")
    return (t, {n: data[:, i:i + 3] for n, (i, _) in layout.items()},
            {n: data[:, i + 3:i + 6] for n, (i, d) in layout.items() if d})


def write_results_h5(path: Path, h: History, frames: np.ndarray, meshes: dict, estimates: dict, run: str):
    with h5py.File(path, "w", track_order=True) as f:
        f.attrs.update({"format": FORMAT_NAME, "version": RESULTS_VERSION, "run": run,
                        "units": "SI (m, kg, s, N, J, rad); multipliers in the units of their constraint forces",
                        "n_steps": len(h.t), "n_coordinates": h.coordinates.shape[1],
                        "n_multipliers": h.multipliers.shape[1]})
        f.create_dataset("t", data=h.t)
        f.create_dataset("coordinates", data=h.coordinates).attrs["names"] = "coordinate_names"
        f.create_dataset("coordinate_names", data=np.array(h.coordinate_names, dtype=object),
                         dtype=h5py.string_dtype())
        f.create_dataset("velocities", data=h.velocities)
        f.create_dataset("multipliers", data=h.multipliers).attrs["names"] = "multiplier_names"
        f.create_dataset("multiplier_names", data=np.array(h.multiplier_names, dtype=object),
                         dtype=h5py.string_dtype())
        f.create_dataset("constraint_residual", data=h.constraint_residual).attrs["definition"] = \
            "max |Phi| over the position constraints"
        f.create_dataset("animation_frames", data=np.asarray(frames, dtype=np.int64))
        g = f.create_group("energy", track_order=True)
        g.attrs["scale"] = energy_scale(h.energy)
        for k, v in h.energy.items():
            g.create_dataset(k, data=v)
        g = f.create_group("sensors", track_order=True)
        g.attrs["frame"] = "world"
        for k, v in h.sensors.items():
            g.create_dataset(k, data=v)
        g = f.create_group("deflections", track_order=True)
        g.attrs["frame"] = "body axes: displacement relative to the floating frame"
        for k, v in h.deflections.items():
            g.create_dataset(k, data=v)
        g = f.create_group("estimates", track_order=True)
        for k, e in estimates.items():
            ge = g.create_group(k)
            ge.attrs.update({"signal_m": e.signal_m, "total_m": e.total_m, "bound_m": e.bound_m})
            for src, v in e.sources.items():
                ge.attrs[f"{src}_m"] = np.nan if v is None else v
                if src in e.notes:
                    ge.attrs[f"{src}_note"] = e.notes[src]
            ge.create_dataset("band", data=e.band).attrs["definition"] = \
                "max_{s<=t} e(s), e the sources' signed errors summed (docs/theory.md eq. 10.4), m"
        g = f.create_group("signals", track_order=True)
        for k, sig in h.signals.items():
            d = g.create_dataset(k, data=sig.values)
            d.attrs.update({"kind": sig.kind, "unit": sig.unit, "components": ",".join(sig.components)})
        g = f.create_group("reactions", track_order=True)
        g.attrs["definition"] = ("force (N) and torque (N m) the joint applies to body `on` (its second end, "
                                 "or its first when that is ground), world axes, torque about the joint's point")
        for k, r in h.reactions.items():
            gr = g.create_group(k)
            gr.attrs["on"] = r["on"]
            gr.create_dataset("force", data=r["force"])
            gr.create_dataset("torque", data=r["torque"])
        g = f.create_group("drive_power", track_order=True)
        g.attrs["definition"] = "power (W) the driven joint puts into the system, lambda^T dPhi/dt"
        for k, v in h.drive_power.items():
            g.create_dataset(k, data=v)
        gb = f.create_group("bodies", track_order=True)
        for i, b in enumerate(h.bodies):
            g = gb.create_group(b.name)
            g.attrs.update({"rom": "" if b.rom is None else str(b.rom.name),
                            "rom_input_hash": "" if b.rom is None else str(b.rom.input_hash),
                            "animated": i in meshes})
            for k in ("R", "A", "q"):
                g.create_dataset(k, data=getattr(b, k))


# ---------------------------------------------------------------- plots

def _figure(rows: int, height: float, columns: int = 1, width: float = 8.0):
    """An Agg figure and its (rows,) axes, or (rows, columns) axes with columns > 1, sharing x."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, columns, sharex=True, squeeze=False)
    return fig, axes[:, 0] if columns == 1 else axes


def _save_figure(fig, path: Path):
    fig.savefig(path, format="png", dpi=110)


def _shown(v: np.ndarray) -> list:
    """The components (columns) of `v` worth a panel: not round-off against the largest (a
    planar scene's z)."""
    top = np.abs(v).max(initial=0.0)
    return [c for c in range(v.shape[1]) if np.abs(v[:, c]).max(initial=0.0) > 1e-9 * top] or [0]


def plot_sensors(path: Path, t, sensors: dict):
    comps = sorted({c for v in sensors.values() for c in _shown(np.asarray(v))}) if sensors else [0, 1, 2]
    fig, axes = _figure(len(comps), 1.0 + 2.0 * len(comps))
    for ax, c in zip(axes, comps):
        for name, v in sensors.items():
            ax.plot(t, v[:, c], label=name)
        ax.set_ylabel(f"{'xyz'[c]} (m)")
        ax.grid(True, alpha=0.3)
    axes[0].set_title("sensor positions (world frame)" + ("" if len(comps) == 3 else
                                                          f"; {', '.join('xyz'[c] for c in range(3) if c not in comps)}"
                                                          " stays 0"))
    if sensors:
        axes[0].legend(loc="best", fontsize="small")
    else:
        axes[0].text(0.5, 0.5, "no sensors in the scene", transform=axes[0].transAxes, ha="center")
    axes[-1].set_xlabel("t (s)")
    _save_figure(fig, path)


def plot_reactions(path: Path, t, reactions: dict, size: float):
    """Per joint, a row: the force and the torque it applies (world axes), the components that
    are not round-off (a torque below 1e-9 of force x the mechanism's size is none)."""
    names = list(reactions)
    fig, axes = _figure(len(names), 1.0 + 2.4 * len(names), columns=2, width=10.0)
    for row, name in zip(axes, names):
        r = reactions[name]
        F, T = np.asarray(r["force"]), np.asarray(r["torque"])
        floors = {"force": 0.0, "torque": 1e-9 * np.abs(F).max(initial=0.0) * size}
        for ax, key, v, unit in ((row[0], "force", F, "N"), (row[1], "torque", T, "N m")):
            if np.abs(v).max(initial=0.0) <= floors[key]:
                ax.text(0.5, 0.5, f"no {key} (round-off)", transform=ax.transAxes, ha="center", va="center")
            else:
                for c in _shown(v):
                    ax.plot(t, v[:, c], color=f"C{c}", lw=1.0, label="xyz"[c])
                ax.legend(loc="best", fontsize="small")
            ax.set_ylabel(f"{key} ({unit})")
            ax.grid(True, alpha=0.3)
        row[0].set_title(f"joint {name}: force on body {r['on']} (world axes)", fontsize="small")
        row[1].set_title("torque about the joint's point", fontsize="small")
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    _save_figure(fig, path)


MAX_NODAL_SAMPLES = 2000    # steps at which a body's largest nodal deflection is drawn
NODAL_BLOCK = 1 << 22       # nodal values formed at once (32 MiB): a 1e6-DOF body's 2000 steps at once were 16 GB


def largest_deflections(h: History) -> dict:
    """{flexible body: (steps, max over its nodes of |Φ q| (m))} at up to MAX_NODAL_SAMPLES
    evenly spread steps: how much each body flexes, with or without a sensor on it; Φ q for a
    block of steps at a time (NODAL_BLOCK)."""
    out = {}
    steps = frame_indices(len(h.t), MAX_NODAL_SAMPLES)
    for b in h.bodies:
        if b.rom is None or b.q.shape[1] == 0 or b.rom.n_nodes == 0:
            continue
        modes, q = np.asarray(b.rom.modes, float), np.asarray(b.q)[steps]
        per, dmax = max(1, NODAL_BLOCK // modes.shape[0]), np.empty(len(steps))
        for s in range(0, len(steps), per):
            u = (q[s:s + per] @ modes.T).reshape(-1, modes.shape[0] // 3, 3)
            dmax[s:s + per] = np.sqrt(np.einsum("snc,snc->sn", u, u).max(axis=1))
        out[b.name] = (steps, dmax)
    return out


def plot_deflections(path: Path, t, deflections: dict, estimates: dict, largest: dict):
    """Per flexible sensor, its elastic deflection's components (body axes), with the error
    estimate as a band ± |e(t)| around each, the estimate by source in the title; then per
    flexible body its largest nodal deflection."""
    names = list(deflections)
    fig, axes = _figure(len(names) + len(largest), 2.0 + 2.6 * (len(names) + len(largest)))
    for ax, (body, (steps, dmax)) in zip(axes[len(names):], largest.items()):
        scale, unit = (1e3, "mm") if dmax.max(initial=0.0) < 0.1 else (1.0, "m")
        ax.plot(np.asarray(t)[steps], scale * dmax, color="k", lw=1.0)
        ax.set_ylabel(f"max |u| ({unit})")
        ax.set_title(f"body {body}: largest elastic deflection of its nodes (relative to the floating frame), "
                     f"peak {scale * dmax.max(initial=0.0):.4g} {unit}", fontsize="small")
        ax.grid(True, alpha=0.3)
    for ax, name in zip(axes, names):
        d = np.asarray(deflections[name])
        scale, unit = (1e3, "mm") if np.abs(d).max(initial=0.0) < 0.1 else (1.0, "m")
        e = estimates.get(name)
        for c, comp in enumerate("xyz"):
            if np.abs(d[:, c]).max(initial=0.0) <= 1e-6 * max(np.abs(d).max(initial=0.0), 1e-300):
                continue                                 # a component that is round-off (planar z)
            ax.plot(t, scale * d[:, c], color=f"C{c}", lw=1.0, label=f"d{comp}")
            if e is not None:
                ax.fill_between(t, scale * (d[:, c] - e.band), scale * (d[:, c] + e.band), color=f"C{c}",
                                alpha=0.25, lw=0)
        ax.set_ylabel(f"deflection ({unit})")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
        signal = float(np.linalg.norm(d, axis=1).max(initial=0.0))
        title = f"{name}: elastic deflection (body axes), max |d| = {scale * signal:.4g} {unit}"
        if e is not None and signal > 0:
            parts = [f"{s.replace('_', ' ')} {v / signal:.2g}" for s, v in e.sources.items() if v is not None]
            missing = [s.replace("_", " ") for s, v in e.sources.items() if v is None]
            title += (f"\nestimated error (band) / max |d|: total {e.total_m / signal:.2g}, the sources' signed sum"
                      f"\ntheir maxima: " + ", ".join(parts)
                      + (f"; not estimated: {', '.join(missing)}" if missing else ""))
        elif e is None:
            title += " (no error estimate)"
        ax.set_title(title, fontsize="small")
    axes[-1].set_xlabel("t (s)")
    _save_figure(fig, path)


def drive_work(t, drive_power: dict) -> np.ndarray:
    """W(t) = ∫_0^t Σ P dt (trapezoid rule), J."""
    P = sum((np.asarray(v) for v in drive_power.values()), np.zeros(len(t)))
    return np.concatenate([[0.0], np.cumsum(0.5 * (P[1:] + P[:-1]) * np.diff(t))])


def plot_energy(path: Path, t, energy: dict, drive_power: dict):
    """Energies, and the residual of the work balance E(t) − E(0) − W_drives(t): flat at zero
    when the run is right, driven or not."""
    fig, (ax, ax2) = _figure(2, 6.5)
    for k in list(ENERGY_KEYS) + [k for k in energy if k not in ENERGY_KEYS]:
        ax.plot(t, energy[k], label=k, lw=2.0 if k == "total" else 1.2)
    W = drive_work(t, drive_power)
    if drive_power:
        ax.plot(t, W, "k--", lw=1.2, label="work of the drives")
    ax.set_ylabel("energy (J)")
    ax.set_title("energy (potential: gravity and applied loads)")
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, alpha=0.3)
    scale = max(energy_scale(energy), float(np.abs(W).max(initial=0.0)))
    total = np.asarray(energy["total"])
    ax2.plot(t, relative_drift(total - W, scale), color="k")
    ax2.set_ylabel("work balance residual (–)")
    ax2.set_title(f"(E(t) − E(0){' − W(t)' if drive_power else ''}) / max(|E(0)|, scale),  E(0) = "
                  f"{float(total[0]):.6g} J,  scale = {scale:.6g} J (largest energy{' or work' if drive_power else ''})",
                  fontsize="small")
    ax2.grid(True, alpha=0.3)
    ax2.set_xlabel("t (s)")
    _save_figure(fig, path)


def size_of(h: History) -> float:
    """The mechanism's size (m): the largest distance of a body frame or sensor from the origin."""
    tracks = [np.abs(b.R).max(initial=0.0) for b in h.bodies] + [np.abs(v).max(initial=0.0) for v in h.sensors.values()]
    return max(tracks + [1e-3])


def plot_constraints(path: Path, t, residual, size: float):
    """max |Φ| per step on a log axis, with the round-off level of positions of the mechanism's
    size marked (a few ulp: what no step can do better than); exact zeros drawn at the bottom."""
    fig, (ax,) = _figure(1, 4.0)
    r = np.asarray(residual, dtype=float)
    roundoff = ROUNDOFF_ULPS * np.finfo(float).eps * size
    floor = roundoff / 100.0
    ax.semilogy(t, np.clip(r, floor, None), color="C0", label="max |Φ|")
    ax.axhline(roundoff, color="C3", ls="--", lw=1.0,
               label=f"round-off: {ROUNDOFF_ULPS} ulp of the size {size:.3g} m = {roundoff:.1e}")
    if (r < floor).any():
        ax.text(0.01, 0.02, f"values below {floor:.0e} drawn at it", transform=ax.transAxes, fontsize="small")
    ax.set_ylim(bottom=floor / 2)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("max |Φ| (m; rad for angles)")
    ax.set_title("position constraint residual")
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, which="both", alpha=0.3)
    _save_figure(fig, path)
