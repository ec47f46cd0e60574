"""The animation of the whole mechanism and `ffrf animate`: every body drawn (rigid bodies and
beams too) and moving as its frame R, A says; the frame count and interval honoured; the
results' size checked against the free space before the run; the rendered PNG and GIF; the
shapes' geometry (closed swept surfaces of the section's size, the equivalent box)."""
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import meshio
import numpy as np
import pytest
from PIL import Image

from contracts.errors import InputError
from contracts.scene import load_scene
from ffrf.animate import surface_triangles
from multibody.shapes import beam_shape, box_shape, equivalent_box, swept_surface

from conftest import ROOT, run_ffrf, run_json

T_END, DT = 0.005, 1e-5


def beam_slider_crank(tmp_path: Path, output: str) -> Path:
    """scenes/slider_crank_beam.toml (rigid crank and slider, beam rod) over T_END, with `output`
    as its [output] table."""
    text = (ROOT / "scenes" / "slider_crank_beam.toml").read_text().replace("t_end = 0.1", f"t_end = {T_END}")
    path = tmp_path / "scene.toml"
    path.write_text(text + ("\n[output]\n" + output + "\n" if output else ""))
    return path


def read_pvd(path):
    return [(float(d.get("timestep")), int(d.get("part")), d.get("file"))
            for d in ET.parse(path).getroot().iter("DataSet")]


def frames_of(out: Path) -> dict:
    """{body: [meshio meshes in time order]} of a results folder's animation."""
    parts = {}
    for t, _, rel in sorted(read_pvd(out / "animation.pvd")):
        parts.setdefault(Path(rel).stem.rpartition("_")[0], []).append(meshio.read(out / rel))
    return parts


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The beam slider-crank simulated with --frames 7: (results folder, its summary)."""
    tmp = tmp_path_factory.mktemp("anim")
    summary = run_json("simulate", beam_slider_crank(tmp, ""), "--out", tmp / "out", "--build-dir", tmp / "build",
                       "--frames", 7)
    return tmp / "out", summary


# ---------------------------------------------------------------- the animation folder

def test_every_body_drawn_and_moving_as_its_frame(run):
    out, _ = run
    parts = frames_of(out)
    assert sorted(parts) == ["crank", "rod", "slider"]
    with h5py.File(out / "results.h5", "r") as f:
        steps = f["animation_frames"][()]
        track = {b: (f["bodies"][b]["R"][()][steps], f["bodies"][b]["A"][()][steps]) for b in parts}
    assert len(steps) == 7
    for body, meshes in parts.items():
        assert len(meshes) == 7
        R, A = track[body]
        x0 = meshes[0].points - meshes[0].point_data["displacement"]            # undeformed, world
        X = (x0 - R[0]) @ A[0]                                                  # body frame
        size = np.ptp(X, axis=0).max()
        for k in (len(meshes) // 2, -1):
            rigid = meshes[k].points - meshes[k].point_data["displacement"]
            assert np.abs(rigid - (R[k] + X @ A[k].T)).max() < 1e-5 * max(size, 1.0), body   # float32 frames
        assert np.abs(meshes[-1].points - meshes[0].points).max() > 0.1 * size, body        # it moved
    d = np.linalg.norm(parts["rod"][3].point_data["displacement"], axis=1)
    assert d.max() > 0                                                          # the beam deforms
    assert all(np.abs(m.point_data["displacement"]).max() == 0 for m in parts["crank"])     # rigid


def test_beam_drawn_as_its_section_swept(run):
    out, _ = run
    rod = frames_of(out)["rod"][0]
    assert [c.type for c in rod.cells] == ["triangle"]
    x = rod.points
    axis = x[np.argmax(x[:, 0])] - x[np.argmin(x[:, 0])]
    axis /= np.linalg.norm(axis)
    across = x - x.mean(axis=0) - np.outer((x - x.mean(axis=0)) @ axis, axis)
    assert np.ptp(x @ axis) == pytest.approx(0.30, abs=0.01)                     # the rod's length
    assert np.ptp(across[:, 2]) == pytest.approx(0.008, rel=1e-3)                # the section: 8 mm along z


def test_suggested_scale_stored(run):
    out, _ = run
    with h5py.File(out / "results.h5", "r") as f:
        scale = f.attrs["suggested_scale"]
        rod, crank = (f["bodies"][b].attrs["suggested_scale"] for b in ("rod", "crank"))
    assert math.isfinite(rod) and rod > 1 and scale == rod and math.isnan(crank)
    assert f"scale factor {scale:.3g}" in (out / "animation.pvd").read_text()
    # the scale draws the largest deflection at a tenth of the rod's size
    rod_frames = frames_of(out)["rod"]
    top = max(np.linalg.norm(m.point_data["displacement"], axis=1).max() for m in rod_frames)
    assert rod * top == pytest.approx(0.1 * 0.30, rel=0.05)


def test_frame_interval(tmp_path):
    out = tmp_path / "out"
    run_json("simulate", beam_slider_crank(tmp_path, "frame_interval = 0.0012"), "--out", out,
             "--build-dir", tmp_path / "build")
    times = sorted({t for t, _, _ in read_pvd(out / "animation.pvd")})
    wanted = [0.0, 0.0012, 0.0024, 0.0036, 0.0048, T_END]                      # every interval, and the end
    assert np.allclose(times, wanted, atol=DT / 2)


def test_frames_and_interval_together_refused(tmp_path):
    p = run_ffrf("simulate", beam_slider_crank(tmp_path, "frames = 5\nframe_interval = 0.001"), "--out",
                 tmp_path / "out", "--quiet")
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "output.frame" in p.stderr, p.stderr
    assert not (tmp_path / "out").exists()


def test_a_run_that_cannot_fit_is_refused_before_it_runs(tmp_path, monkeypatch):
    import ffrf.simulation as simulation
    from multibody import runs

    monkeypatch.setattr(simulation, "free_bytes", lambda path: 1_000_000)         # 1 MB free
    monkeypatch.setattr(runs.Runs, "simulate", lambda *a, **k: pytest.fail("integrated a run that cannot fit"))
    scene = load_scene(beam_slider_crank(tmp_path, "frames = 1000"))
    with pytest.raises(InputError, match=r"output\.frames = 1000: .* MB free; allowed: fewer frames"):
        simulation.simulate_scene(scene, tmp_path / "out", tmp_path / "build")
    assert not (tmp_path / "out").exists()
    monkeypatch.setattr(simulation, "free_bytes", lambda path: 1000)              # not even 2 frames fit:
    scene = load_scene(beam_slider_crank(tmp_path, "frames = 2"))                   # fewer frames cannot help
    with pytest.raises(InputError, match=r"output\.frames = 2: .* allowed: fewer steps \(scene\.t_end, solver\.dt"):
        simulation.simulate_scene(scene, tmp_path / "out", tmp_path / "build")


def test_size_bound_holds(run, tmp_path):
    """The bound the check uses is at least what a run writes, and not wildly more."""
    from ffrf.pipeline import body_roms
    from multibody.results_size import results_bytes
    from multibody.shapes import scene_shapes
    out, summary = run
    scene = load_scene(beam_slider_crank(tmp_path, ""))
    roms = body_roms(scene, out.parent / "build")                              # the run's, from its cache
    with h5py.File(out / "results.h5", "r") as f:
        n, nc = f["coordinates"].shape[1], f["multipliers"].shape[1]
    bound = results_bytes(scene_shapes(scene, roms), 7, summary["steps"] + 1, n, nc, 2,
                          {k: r.n_modes for k, r in roms.items()})
    written = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
    assert written <= bound <= 20 * written


# ---------------------------------------------------------------- ffrf animate

def test_animate_png_shows_the_mechanism(run, tmp_path):
    out, _ = run
    png = tmp_path / "frame.png"
    s = run_json("animate", out, "-o", png)
    assert s["frames"] == 1 and s["colour"] == "deflection" and s["scale"] > 1
    img = np.asarray(Image.open(png).convert("RGB"), dtype=float)
    assert img.std() > 10                                                      # not blank
    img = img[:, : int(0.85 * img.shape[1])]                                   # left of the colour bar
    r, g, b = np.moveaxis(img, -1, 0)
    coloured = (np.max(img, axis=-1) - np.min(img, axis=-1)) > 60              # the colour-mapped rod, the bar
    rows, cols = np.nonzero(coloured)
    assert coloured.sum() > 500
    grey = (np.abs(r - g) < 8) & (np.abs(g - b) < 12) & (r > 150) & (r < 210)  # the rigid bodies' grey
    assert grey.sum() > 200
    # the rod spans a good part of the width (framing on the mechanism, not on a margin)
    assert np.ptp(cols) > 0.3 * img.shape[1]
    plain = tmp_path / "plain.png"
    run_json("animate", out, "-o", plain, "--scale", 0, "--time", s["t"][0])
    assert not np.array_equal(np.asarray(Image.open(plain)), np.asarray(Image.open(png)))   # the warp is drawn


def test_animate_gif_has_every_frame(run, tmp_path):
    out, _ = run
    gif = tmp_path / "movie.gif"
    p = run_ffrf("animate", out, "-o", gif)
    assert p.returncode == 0, p.stderr
    assert "rendering 7 frame(s)" in p.stderr
    with Image.open(gif) as im:
        assert im.n_frames == 7


def test_animate_refusals(run, tmp_path):
    out, _ = run
    for args, field in [((tmp_path,), "DIR"), ((out, "-o", tmp_path / "x.avi"), "-o"),
                        ((out, "--scale", -1), "--scale"), ((out, "--fps", 0), "--fps"),
                        ((out, "-o", tmp_path / "x.png", "--time", "nan"), "--time"),
                        # options the output would ignore, a time after the run's end
                        ((out, "-o", tmp_path / "x.gif", "--time", "0"), "--time"),
                        ((out, "-o", tmp_path / "x.png", "--fps", "10"), "--fps"),
                        ((out, "-o", tmp_path / "x.png", "--time", "1e3"), "--time")]:
        p = run_ffrf("animate", *args, "--quiet")
        assert p.returncode == 2 and p.stderr.startswith(f"ffrf: error: {field} = "), p.stderr
        assert p.stderr.count("\n") == 1
    p = run_ffrf("animate", out, "-o", tmp_path / "x.mp4", "--quiet", env={"PATH": str(tmp_path)})  # no ffmpeg
    assert p.returncode == 2 and "needs ffmpeg" in p.stderr and not (tmp_path / "x.mp4").exists()


@pytest.mark.parametrize("damage", ["results.h5 truncated", "a frame truncated", "manifest.json removed",
                                    "manifest.json broken", "animation.pvd edited"])
def test_animate_refuses_a_results_folder_unlike_its_manifest(run, tmp_path, damage):
    # Every file is the one the run wrote (its size and SHA-256 in manifest.json) or nothing is
    # drawn: a truncated results.h5 had been drawn at scale 1, a truncated frame had ended in
    # meshio's own exit, a broken animation.pvd in a traceback.
    import shutil
    out = tmp_path / "copy"
    shutil.copytree(run[0], out)
    if damage == "results.h5 truncated":
        (out / "results.h5").write_bytes((out / "results.h5").read_bytes()[:50_000])
    elif damage == "a frame truncated":
        frame = sorted((out / "animation").iterdir())[3]
        frame.write_bytes(frame.read_bytes()[:100])
    elif damage == "manifest.json removed":
        (out / "manifest.json").unlink()
    elif damage == "manifest.json broken":
        (out / "manifest.json").write_text("{")
    else:
        (out / "animation.pvd").write_text((out / "animation.pvd").read_text().replace('timestep="', 'timestep="x', 1))
    p = run_ffrf("animate", out, "-o", tmp_path / "x.png", "--quiet")
    assert p.returncode == 2 and p.stderr.startswith("ffrf: error: ") and p.stderr.count("\n") == 1, p.stderr
    assert not (tmp_path / "x.png").exists()


def test_animate_writes_nothing_into_the_results_folder(run, tmp_path):
    # -o inside the folder would add a file its manifest does not list (or overwrite one it
    # does, as -o DIR/energy.png did): the folder could no longer be read.
    from ffrf.results import load
    out, _ = run
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    for name in ("energy.png", "frame.png", "animation/x.gif"):
        p = run_ffrf("animate", out, "-o", out / name, "--quiet")
        assert p.returncode == 2 and "lies in the results folder" in p.stderr and p.stderr.count("\n") == 1, p.stderr
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()} == before
    load(out)


# ---------------------------------------------------------------- shapes

def closed_volume(points, triangles) -> float:
    """The volume a triangle surface encloses (divergence theorem); raises unless every edge
    is shared by exactly two triangles in opposite directions (closed, consistently oriented)."""
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    directed = {tuple(e) for e in edges}
    assert len(directed) == len(edges) and all((b, a) in directed for a, b in directed)
    x = points[triangles]
    return float(np.einsum("ij,ij->i", x[:, 0], np.cross(x[:, 1], x[:, 2])).sum() / 6)


def test_swept_beam_is_closed_with_the_section_volume():
    line = np.column_stack([np.linspace(-0.15, 0.15, 9), np.zeros(9), np.zeros(9)])
    shape = beam_shape(line, np.zeros((27, 0)), {"rectangle": [0.008, 0.004]})
    assert closed_volume(shape.points, shape.cells) == pytest.approx(0.30 * 0.008 * 0.004, rel=1e-9)
    assert np.ptp(shape.points[:, 1]) == pytest.approx(0.008) and np.ptp(shape.points[:, 2]) == pytest.approx(0.004)
    points, tri, follows = swept_surface(line, np.array([[0.01, 0.0], [0.0, 0.01], [-0.01, 0.0], [0.0, -0.01]]))
    assert closed_volume(points, tri) > 0 and np.allclose(points[follows == 4].mean(axis=0), line[4])


def test_beam_section_moves_with_its_node():
    line = np.column_stack([np.linspace(0, 1, 5), np.zeros(5), np.zeros(5)])
    modes = np.zeros((15, 1))
    modes[3 * 2 + 1, 0] = 1.0                                                   # node 2 moves along y
    shape = beam_shape(line, modes, {"circle": 0.02})
    u = (shape.modes[:, 0]).reshape(-1, 3)
    moving = np.abs(shape.points[:, 0] - 0.5) < 1e-12
    assert np.all(u[moving, 1] == 1.0) and np.all(u[~moving] == 0.0)


def test_equivalent_box_recovers_a_box():
    m, (a, b, c) = 2.0, (0.3, 0.1, 0.05)
    J = m / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    rot = np.linalg.qr(np.random.default_rng(0).standard_normal((3, 3)))[0]
    sides, axes = equivalent_box(m, rot @ J @ rot.T)
    assert np.allclose(sorted(sides), sorted((a, b, c)), rtol=1e-9)
    shape = box_shape(m, [1.0, 2.0, 3.0], rot @ J @ rot.T)
    assert closed_volume(shape.points, shape.cells) == pytest.approx(a * b * c, rel=1e-9)
    assert np.allclose(shape.points.mean(axis=0), [1.0, 2.0, 3.0])


@pytest.mark.parametrize("order", [1, 2])
def test_surface_of_a_tetra_mesh(order):
    X = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 1.0]])
    cells = np.array([[0, 1, 2, 3], [4, 2, 1, 3]])                                # share face (1, 2, 3)
    if order == 2:
        edges = [(0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3)]                  # VTK tetra10 edge order
        index, pts = {}, list(X)
        rows = []
        for c in cells:
            row = list(c)
            for i, j in edges:
                key = tuple(sorted((c[i], c[j])))
                if key not in index:
                    index[key] = len(pts)
                    pts.append(0.5 * (X[c[i]] + X[c[j]]))
                row.append(index[key])
            rows.append(row)
        X, cells = np.array(pts), np.array(rows)
    tri = surface_triangles("tetra10" if order == 2 else "tetra", cells)
    assert len(tri) == 6 * (4 if order == 2 else 1)                               # the shared face is inside
    volume = abs(np.linalg.det(X[[1, 2, 3]] - X[0])) / 6 + abs(np.linalg.det(X[[2, 1, 3]] - X[4])) / 6
    assert abs(closed_volume(X, tri)) == pytest.approx(volume, rel=1e-12)
