"""`ffrf animate`: a results folder's animation rendered without ParaView, off-screen.

Reads the frames of animation.pvd (VTU, meshio) and the suggested warp factor (results.h5's
`suggested_scale`); draws every body's surface (a solid's boundary triangles, extracted once;
beams and rigid bodies are triangle surfaces already) with its elastic displacement scaled by
`scale`, coloured by von Mises stress where stored (else by the deflection's magnitude; bodies
without either in grey), with a colour bar, the time and the scale, framed on the bounds of all
frames. Writes a PNG (one frame), a GIF (matplotlib's PillowWriter) or an MP4 (ffmpeg, when on
PATH). matplotlib's Agg canvas, a painter's algorithm on an orthographic view: from +z when the
mechanism moves in a plane (its z extent under PLANAR_SHARE of its size), else from VIEW.
"""
from __future__ import annotations

import math
import os
import shutil
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from contracts.errors import InputError
from contracts.files import atomic_path, check_output_file
from contracts.progress import Progress
from multibody.results import check_manifest

FORMATS = (".png", ".gif", ".mp4")
FPS = 20.0                        # frames per second of a movie, unless --fps says
PLANAR_SHARE = 0.05               # z extent / size under which the view is from +z
VIEW = (1.0, 0.6, 1.4)            # direction towards the viewer otherwise (y up)
GREY = (0.72, 0.72, 0.75)
WIDTH, PLOT_WIDTH, FRAME_HEIGHT, HEIGHTS = 8.0, 6.6, 1.0, (2.2, 7.0)   # in: figure, axes, title + labels, limits
DPI, MARGIN = 100, 0.06
TETRA_FACES = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])   # corner nodes, VTK order
# VTK tetra10 edge nodes: 4 (0,1), 5 (1,2), 6 (0,2), 7 (0,3), 8 (1,3), 9 (2,3)
EDGE_NODE = {(0, 1): 4, (1, 2): 5, (0, 2): 6, (0, 3): 7, (1, 3): 8, (2, 3): 9}


@dataclass
class Part:
    """One body's frames: surface triangles (t, 3) into its points, world positions (F, n, 3),
    world displacements (F, n, 3), von Mises (F, n) or None."""
    name: str
    triangles: np.ndarray
    points: np.ndarray
    displacement: np.ndarray
    von_mises: np.ndarray | None


# ---------------------------------------------------------------- arrays

def _split_faces() -> np.ndarray:
    """(4, 4, 3) per tetra face, its 6-node triangle split into 4 (tetra10 local node numbers)."""
    out = []
    for a, b, c in TETRA_FACES:
        ab, bc, ca = (EDGE_NODE[tuple(sorted(e))] for e in ((a, b), (b, c), (c, a)))
        out.append([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]])
    return np.array(out)


SPLIT_FACES = _split_faces()


def surface_triangles(kind: str, cells) -> np.ndarray:
    """The boundary triangles of a cell set: a tetra mesh's faces that belong to one cell only
    (a tetra10 face as 4 triangles through its edge nodes: its curved shape and its values at
    the edge nodes drawn); triangles as they are."""
    cells = np.asarray(cells, dtype=np.int64)
    if kind == "triangle":
        return cells
    faces = cells[:, :4][:, TETRA_FACES]                                   # (c, 4, 3)
    _, index, count = np.unique(np.sort(faces.reshape(-1, 3), axis=1), axis=0, return_index=True,
                                return_counts=True)
    boundary = np.sort(index[count == 1])                                   # face c * 4 + f
    if kind == "tetra":
        return faces.reshape(-1, 3)[boundary]
    cell, face = np.divmod(boundary, 4)
    return cells[cell[:, None, None], SPLIT_FACES[face]].reshape(-1, 3)


def view_basis(points) -> np.ndarray:
    """(3, 3) rows: screen right, screen up, towards the viewer, for all drawn points (k, 3)."""
    extent = np.ptp(points.reshape(-1, 3), axis=0)
    toward = np.array([0.0, 0.0, 1.0]) if extent[2] <= PLANAR_SHARE * extent.max() else \
        np.asarray(VIEW) / np.linalg.norm(VIEW)
    right = np.cross([0.0, 1.0, 0.0], toward)
    right /= np.linalg.norm(right)
    return np.array([right, np.cross(toward, right), toward])


def drawn(part: Part, k: int, scale: float) -> np.ndarray:
    """Frame k's points with the displacement drawn `scale` times (the VTU has it once)."""
    return part.points[k] + (scale - 1.0) * part.displacement[k]


def colour_field(parts: list) -> str:
    """"von_mises" if a body stores it, else "deflection"."""
    return "von_mises" if any(p.von_mises is not None for p in parts) else "deflection"


def point_values(part: Part, k: int, field: str) -> np.ndarray | None:
    """Frame k's colour values (n,) of a part, None where it has none (drawn grey)."""
    if field == "von_mises":
        return None if part.von_mises is None else part.von_mises[k]
    d = np.linalg.norm(part.displacement[k], axis=1)
    return d if d.max(initial=0.0) > 0 else None


def shaded(rgb, normals, toward) -> np.ndarray:
    """Face colours (t, 3) darkened by the angle of their normals to the viewer (Lambert, with ambient)."""
    n = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    return np.asarray(rgb)[:, :3] * (0.55 + 0.45 * np.abs(n @ toward))[:, None]


def frame_polygons(parts: list, k: int, scale: float, basis, field: str, cmap, norm):
    """(polygons (T, 3, 2) screen coordinates, face colours (T, 3)) of frame k, far to near."""
    polys, colours, depth = [], [], []
    for p in parts:
        x = drawn(p, k, scale)[p.triangles]                               # (t, 3, 3)
        values = point_values(p, k, field)
        rgb = np.tile(GREY, (len(x), 1)) if values is None else cmap(norm(values[p.triangles].mean(axis=1)))
        colours.append(shaded(rgb, np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]), basis[2]))
        screen = x @ basis.T
        polys.append(screen[..., :2])
        depth.append(screen[..., 2].mean(axis=1))
    order = np.argsort(np.concatenate(depth))
    return np.concatenate(polys)[order], np.concatenate(colours)[order]


def bounds(parts: list, scale: float, basis) -> np.ndarray:
    """[[xmin, ymin], [xmax, ymax]] on screen of every frame's drawn points."""
    lo, hi = np.full(2, np.inf), np.full(2, -np.inf)
    for p in parts:
        screen = (p.points + (scale - 1.0) * p.displacement)[:, np.unique(p.triangles)] @ basis[:2].T
        lo, hi = np.minimum(lo, screen.reshape(-1, 2).min(axis=0)), np.maximum(hi, screen.reshape(-1, 2).max(axis=0))
    return np.array([lo, hi])


def value_unit(field: str, top: float) -> tuple[float, str]:
    """(factor, label) of the colour bar."""
    if field == "von_mises":
        return 1e-6, "von Mises stress (MPa)"
    return (1e3, "deflection |u| (mm)") if top < 0.1 else (1.0, "deflection |u| (m)")


# ---------------------------------------------------------------- reading

def read_pvd(path: Path) -> list:
    """[(time, part, relative file)] of a PVD collection."""
    root = ET.parse(path).getroot()
    return [(float(d.get("timestep")), int(d.get("part")), d.get("file")) for d in root.iter("DataSet")]


def read_animation(folder: Path, progress: Progress) -> tuple[np.ndarray, list]:
    """(times (F,), [Part]) of a results folder's animation.pvd; only the points of each
    body's surface are kept."""
    import meshio

    entries = read_pvd(folder / "animation.pvd")
    times = np.array(sorted({t for t, _, _ in entries}))
    parts = []
    for part in sorted({p for _, p, _ in entries}):
        files = [rel for t, p, rel in sorted(entries) if p == part]
        if len(files) != len(times):
            raise InputError(f"{folder}/animation.pvd part {part}", f"{len(files)} frames",
                             f"allowed: one per time ({len(times)})")
        first = meshio.read(folder / files[0])
        tri = surface_triangles(first.cells[0].type, first.cells[0].data)
        used, tri = np.unique(tri, return_inverse=True)
        meshes = [first] + [meshio.read(folder / rel) for rel in files[1:]]
        vm = [m.point_data.get("von_mises") for m in meshes]
        parts.append(Part(Path(files[0]).stem.rpartition("_")[0], tri.reshape(-1, 3),
                          np.array([m.points[used] for m in meshes], dtype=float),
                          np.array([m.point_data["displacement"][used] for m in meshes], dtype=float),
                          None if vm[0] is None else np.array([v[used] for v in vm], dtype=float)))
    progress.say(f"read {len(times)} frames of {len(parts)} bodies from {folder / 'animation.pvd'}")
    return times, parts


def stored_scale(folder: Path) -> float:
    """The suggested warp factor results.h5 stores (1 when it has none)."""
    import h5py
    with h5py.File(folder / "results.h5", "r") as f:
        v = float(f.attrs.get("suggested_scale", 1.0))
    return v if math.isfinite(v) and v > 0 else 1.0


# ---------------------------------------------------------------- drawing

class Renderer:
    """A figure drawing the frames of `parts` at `scale`: colour scale and framing fixed over all frames."""

    def __init__(self, times, parts: list, scale: float):
        from matplotlib import colormaps
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import PolyCollection
        from matplotlib.colors import Normalize
        from matplotlib.figure import Figure
        from matplotlib.cm import ScalarMappable

        self.times, self.parts, self.scale = times, parts, scale
        self.field = colour_field(parts)
        everything = np.concatenate([(p.points + (scale - 1.0) * p.displacement).reshape(-1, 3) for p in parts])
        self.basis = view_basis(everything)
        tops = [point_values(p, k, self.field) for p in parts for k in range(len(times))]
        top = max((float(v.max()) for v in tops if v is not None), default=0.0)
        factor, label = value_unit(self.field, top)
        self.cmap, self.norm = colormaps["viridis"], Normalize(0.0, top if top > 0 else 1.0)
        (lo, hi) = bounds(parts, scale, self.basis)
        pad = MARGIN * max(hi - lo)
        span = hi - lo + 2 * pad
        self.fig = Figure(figsize=(WIDTH, float(np.clip(PLOT_WIDTH * span[1] / span[0] + FRAME_HEIGHT, *HEIGHTS))),
                          dpi=DPI, layout="constrained")                  # the axes box as the mechanism's
        FigureCanvasAgg(self.fig)
        ax = self.ax = self.fig.add_subplot()
        self.polys = PolyCollection([], edgecolors="none", antialiased=True)
        ax.add_collection(self.polys)
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_aspect("equal", adjustable="box")
        if self.basis[2, 2] == 1.0:
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
        else:
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_xlabel(f"view from ({', '.join(f'{c:g}' for c in VIEW)}), y up")
        ax.grid(True, alpha=0.25)
        if top > 0:                            # a colour bar only where some body has a stress or deflection
            bar = self.fig.colorbar(ScalarMappable(Normalize(0.0, factor * self.norm.vmax), self.cmap),
                                    cax=ax.inset_axes([1.03, 0.0, 0.025, 1.0]))  # as tall as the axes box
            bar.set_label(label)
            ax.set_title(f"{', '.join(p.name for p in parts)}: elastic deformation drawn x {scale:.3g}",
                         fontsize="medium")
        else:
            ax.set_title(f"{', '.join(p.name for p in parts)} (rigid: nothing deforms)", fontsize="medium")
        self.label = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", family="monospace",
                             bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"})

    def draw(self, k: int):
        polys, colours = frame_polygons(self.parts, k, self.scale, self.basis, self.field, self.cmap, self.norm)
        self.polys.set_verts(polys)
        self.polys.set_facecolor(colours)
        self.label.set_text(f"t = {self.times[k]:.5f} s")


def largest_deflection_frame(parts: list) -> int:
    """The frame where some body's displacement is largest (the last if none deforms)."""
    tops = np.max([np.linalg.norm(p.displacement, axis=2).max(axis=1) for p in parts], axis=0)
    return int(np.argmax(tops)) if tops.max() > 0 else len(tops) - 1


# ---------------------------------------------------------------- the command

def _check_args(folder: Path, out: Path, scale, fps: float | None, at_time):
    """Refuse bad arguments, and a results folder that is not as its run wrote it: every file is
    checked against its manifest (multibody.results.check_manifest), so no truncated or edited
    frame, results.h5 or animation.pvd is drawn, and no output goes into the folder, whose
    manifest would then no longer match it."""
    if not (folder / "animation.pvd").is_file() or not (folder / "manifest.json").is_file():
        raise InputError("DIR", str(folder), "holds no animation.pvd and manifest.json; allowed: a results folder "
                         "of ffrf simulate")
    if os.path.realpath(out).startswith(os.path.join(os.path.realpath(folder), "")):
        raise InputError("-o", str(out), f"lies in the results folder {folder}, whose manifest lists every file it "
                         "holds; allowed: a path outside it")
    if out.suffix.lower() not in FORMATS:
        raise InputError("-o", str(out), "allowed: a file ending in " + ", ".join(FORMATS))
    if out.suffix.lower() == ".mp4" and shutil.which("ffmpeg") is None:
        raise InputError("-o", str(out), "an .mp4 needs ffmpeg on PATH (apt-get install ffmpeg); "
                         "allowed without it: .gif or .png")
    if scale is not None and not (math.isfinite(scale) and scale >= 0):
        raise InputError("--scale", scale, "allowed: a number >= 0 (1: true size)")
    png = out.suffix.lower() == ".png"
    if fps is not None and png:
        raise InputError("--fps", fps, f"a .png (-o {out}) is one frame; allowed: --fps with a .gif or .mp4")
    if fps is not None and not (math.isfinite(fps) and 0 < fps <= 100):
        raise InputError("--fps", fps, "allowed: a number > 0 and <= 100")
    if at_time is not None and not png:
        raise InputError("--time", at_time, f"a movie (-o {out}) shows every frame; allowed: --time with a .png")
    if at_time is not None and not math.isfinite(at_time):
        raise InputError("--time", at_time, "allowed: a time of the run in s (the nearest frame is drawn)")
    check_output_file(out, "-o")
    check_manifest(folder)


def _check_time(at_time: float | None, times: np.ndarray):
    """Refuse a --time outside the run's frames by more than half their spacing (the nearest
    frame would be an end frame that the user did not ask for)."""
    if at_time is None:
        return
    half = 0.5 * float(np.diff(times).max()) if len(times) > 1 else 0.0
    if not times[0] - half <= at_time <= times[-1] + half:
        raise InputError("--time", at_time, f"allowed: a time of the run, {times[0]:.6g} to {times[-1]:.6g} s "
                         "(the nearest frame is drawn)")


def animate(folder, out=None, scale: float | None = None, at_time: float | None = None, fps: float | None = None,
            progress: Progress | None = None) -> dict:
    """Render results folder `folder`'s animation into `out` (.png: one frame, the one nearest
    `at_time`, a time of the run, or else of the largest deflection; .gif, .mp4: every frame at
    `fps`, default FPS); default out: <folder>.gif beside it. `scale`: the displacement's warp
    factor (default: the stored suggested one). Returns a summary (output, frames, scale, colour, render times)."""
    progress = progress or Progress(enabled=False)
    folder = Path(folder)
    out = Path(out) if out is not None else folder.parent / f"{folder.name}.gif"
    _check_args(folder, out, scale, fps, at_time)
    t0 = time.perf_counter()
    times, parts = read_animation(folder, progress)
    _check_time(at_time, times)
    scale = stored_scale(folder) if scale is None else float(scale)
    renderer = Renderer(times, parts, scale)
    t_read = time.perf_counter() - t0
    if out.suffix.lower() == ".png":
        frames = [int(np.argmin(np.abs(times - at_time))) if at_time is not None else largest_deflection_frame(parts)]
    else:
        frames = list(range(len(times)))
    t1 = time.perf_counter()
    with progress.stage("render", f"rendering {len(frames)} frame(s) into {out}"), atomic_path(out) as tmp:
        if out.suffix.lower() == ".png":
            renderer.draw(frames[0])
            renderer.fig.savefig(tmp, format="png", dpi=DPI)
        else:
            _movie(renderer, frames, tmp, FPS if fps is None else fps, progress)
    t_render = time.perf_counter() - t1
    return {"output": str(out), "frames": len(frames), "t": [float(times[frames[0]]), float(times[frames[-1]])],
            "scale": scale, "colour": renderer.field, "bodies": [p.name for p in parts], "read_s": t_read,
            "render_s": t_render, "per_frame_s": t_render / len(frames)}


def _movie(renderer: Renderer, frames: list, path: Path, fps: float, progress: Progress):
    from matplotlib.animation import FFMpegWriter, PillowWriter

    writer = (PillowWriter if path.suffix.lower() == ".gif" else FFMpegWriter)(fps=fps)
    step = max(1, len(frames) // 10)
    with writer.saving(renderer.fig, str(path), DPI):
        for i, k in enumerate(frames):
            renderer.draw(k)
            writer.grab_frame()
            if (i + 1) % step == 0 and i + 1 < len(frames):
                progress.say(f"  frame {i + 1}/{len(frames)}")
