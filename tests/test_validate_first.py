"""Everything a scene refers to, and every output path, is checked when the scene is loaded,
before anything is meshed, assembled or reduced; so are names (a small set: they name files and
result columns, unique within their kind), inertia tensors (symmetric positive definite, the
triangle inequality), steps (dt divides t_end, at most MAX_STEPS) and the magnitudes of loads,
masses, positions and speeds; and the CLI's basics
(usage, version, "did you mean", Ctrl-C).

Each bad case runs `ffrf simulate` on a scene whose body is a solid that would be meshed first,
and asserts without a timer that nothing was built: the build folder stays empty. A case that
got as far as meshing would leave the FE file there.
"""
import signal
import sys
import subprocess
import time

import pytest

from conftest import FFRF, ROOT, run_ffrf
from contracts.interrupt import MESSAGE

SCENE = """
[solver]
dt = 1e-3
[scene]
t_end = 0.002
[[bodies]]
name = "rod"
geometry = { box = [1.0, 0.02, 0.02] }
material = { E = 7.0e10, nu = 0.33, rho = 2700.0 }
mesh = { size = 0.02, order = 1 }
reduction = { method = "craig-bampton", modes = 2, frame = "pin" }
position = [0.5, 0.0, 0.0]
points = { tip = [0.5, 0.0, 0.0] }
[bodies.interfaces.pin]
center = [-0.5, 0.0, 0.0]
select = { plane = { point = [-0.5, 0.0, 0.0], normal = [1.0, 0.0, 0.0] } }
[[joints]]
type = "revolute"
bodies = ["ground", "rod.pin"]
[[sensors]]
name = "end"
body = "rod"
point = "tip"
"""


def run_bad(tmp_path, text, *extra, out="out"):
    scene = tmp_path / "scene.toml"
    scene.write_text(text)
    build = tmp_path / "build"
    p = run_ffrf("simulate", scene, "--out", tmp_path / out, "--build-dir", build, "--quiet", *extra, cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("ffrf: error:"), p.stderr
    assert not build.exists() or not any(build.iterdir()), "something was built before the error"
    return lines[0]


@pytest.mark.parametrize("old, new, field, hint", [
    ('body = "rod"', 'body = "rdo"', "sensors.end.body", "did you mean 'rod'?"),
    ('point = "tip"', 'point = "tpi"', "sensors.end.point", "did you mean 'tip'?"),
    ('"rod.pin"', '"rod.pni"', "joints[0].bodies", "did you mean 'rod.pin'?"),
    ('"rod.pin"', '"rdo.pin"', "joints[0].bodies", "unknown body; did you mean 'rod'?"),
    ('frame = "pin"', 'frame = "pen"', "bodies.rod.reduction.frame", "did you mean 'pin'?"),
    ('size = 0.02, order = 1', 'sise = 0.02, order = 1', "bodies.rod.mesh.sise", "did you mean 'size'?"),
    ('[[joints]]', '[[forces]]\ntype = "force"\nat = "rod.tp"\nvalue = [0, 1, 0]\n[[joints]]', "forces[0].at",
     "did you mean 'rod.tip'?"),
    ('type = "revolute"', 'type = "planar-revolute"', "joints[0].type", "scene.planar = true"),
    ('point = "tip"', 'point = [5.0, 0.0, 0.0]', "sensors.end.point", "lies outside body 'rod'; allowed: a point "
     "in the box 1 x 0.02 x 0.02 m centred at the origin of its geometry frame"),
    ('tip = [0.5, 0.0, 0.0]', 'tip = [0.5, 0.0101, 0.0]', "bodies.rod.points.tip", "lies outside body 'rod'"),
])
def test_a_bad_reference_is_refused_before_meshing(tmp_path, old, new, field, hint):
    assert old in SCENE
    line = run_bad(tmp_path, SCENE.replace(old, new, 1))
    assert field in line and hint in line, line


def test_a_point_outside_a_cylinder_is_refused_before_meshing(tmp_path):
    # [0.5, 0.0095, 0.0095] lies in the box 1 x 0.02 x 0.02 but not in the cylinder of radius 0.01
    text = SCENE.replace("box = [1.0, 0.02, 0.02]", "cylinder = { radius = 0.01, length = 1.0 }")
    text = text.replace("tip = [0.5, 0.0, 0.0]", "tip = [0.5, 0.0095, 0.0095]")
    line = run_bad(tmp_path, text)
    assert "bodies.rod.points.tip" in line and "the cylinder of radius 0.01 m and length 1 m along x" in line, line


def test_points_on_the_surface_of_a_primitive_are_in_it():
    # The check before meshing is never stricter than locating the point in the mesh: a point on
    # a face, an edge or a corner of the box, or on the cylinder's mantle, lies in the solid.
    from contracts.primitives import outside
    box = {"box": [1.0, 0.02, 0.02]}
    for x in ([0.5, 0.0, 0.0], [0.5, 0.01, -0.01], [-0.5, -0.01, 0.01], [0.0, 0.01 * (1 + 1e-9), 0.0]):
        assert outside(box, x) is None, x
    assert outside(box, [0.5 + 1e-4, 0.0, 0.0]) is not None
    cyl = {"cylinder": {"radius": 0.01, "length": 1.0, "axis": "z"}}
    assert outside(cyl, [0.01 / 2 ** 0.5, 0.01 / 2 ** 0.5, 0.5]) is None
    assert outside(cyl, [0.0101, 0.0, 0.0]) is not None and outside(cyl, [0.0, 0.0, 0.5001]) is not None
    assert outside({"step": "part.step"}, [1e9, 0.0, 0.0]) is None      # a CAD part: known once read


RIGID = '[[bodies]]\nname = "ball"\ntype = "rigid"\nmass = 1.0\ncenter_of_mass = [0.0, 0.0, 0.0]\n'
SYMMETRIC_TOP = "inertia = [[0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.15]]"


@pytest.mark.parametrize("old, new, field, hint", [
    ('name = "rod"', 'name = "/tmp/x/evil"', "bodies[0].name", "letters, digits"),
    ('name = "rod"', 'name = ""', "bodies[0].name", "letters, digits"),
    ('name = "rod"', 'name = "' + "r" * 65 + '"', "bodies[0].name", "1 to 64"),
    ('name = "end"', 'name = "a/b"', "sensors[0].name", "letters, digits"),
    ('[[sensors]]', '[[sensors]]\nname = "end"\nbody = "rod"\npoint = "tip"\n[[sensors]]', "sensors.end.name",
     "must be unique"),
    ('[bodies.interfaces.pin]', '[bodies.interfaces."p/n"]', "bodies.rod.interfaces = 'p/n'", "letters"),
    ('points = { tip = [0.5, 0.0, 0.0] }', 'points = { tip = [0.5, 0.0, 0.0], pin = [-0.5, 0.0, 0.0] }',
     "bodies.rod.points.pin", "distinct names"),
    ('[[joints]]', RIGID + SYMMETRIC_TOP.replace("0.15", "0.25") + '\n[[joints]]', "bodies.ball.inertia",
     "at most the sum of the other two"),
    ('[[joints]]', RIGID + SYMMETRIC_TOP.replace("0.15", "-0.15") + '\n[[joints]]', "bodies.ball.inertia",
     "must be positive"),
    ('[[joints]]', RIGID + SYMMETRIC_TOP.replace("[0.1, 0.0, 0.0]", "[0.1, 0.02, 0.0]") + '\n[[joints]]',
     "bodies.ball.inertia", "symmetric"),
    ('[[joints]]', RIGID.replace("center_of_mass = [0.0, 0.0, 0.0]\n", "") + SYMMETRIC_TOP + '\n[[joints]]',
     "bodies.ball.center_of_mass", "needs center_of_mass and inertia"),
    ('t_end = 0.002', 't_end = 0.0025', "solver.dt", "must divide scene.t_end"),
    ('t_end = 0.002', 't_end = 1e300', "solver.dt", "at most 1e+07"),
    ('dt = 1e-3', 'dt = 1e-300', "solver.dt", "[1e-12, 1e+06]"),
    ('t_end = 0.002', 't_end = 1e-200', "scene.t_end", "shorter than one step"),
    ('dt = 1e-3', 'dt = 1e-3\ntol = 1e-300', "solver.tol", "[1e-15, 1e-2]"),
    ('dt = 1e-3', 'dt = 1e-3\nmax_iterations = 1', "solver.max_iterations", "[2, 1000]"),
    ('t_end = 0.002', 't_end = 0.002\ngravity = [0.0, -1e308, 0.0]', "scene.gravity", "at most 100000"),
    ('position = [0.5, 0.0, 0.0]', 'position = [1e300, 0.0, 0.0]', "bodies.rod.position", "at most 1e+06"),
    ('position = [0.5, 0.0, 0.0]', 'position = [0.5, 0.0, 0.0]\nangular_velocity = [0.0, 0.0, 1e200]',
     "bodies.rod.angular_velocity", "at most 100000"),
    ('position = [0.5, 0.0, 0.0]', 'position = [0.5, 0.0, 0.0]\nvelocity = [0.0, 3e4, 4e4]', "bodies.rod.velocity",
     "at most 10000"),
    ('[[joints]]', RIGID.replace("mass = 1.0", "mass = 1e-300") + SYMMETRIC_TOP + '\n[[joints]]', "bodies.ball.mass",
     "[1e-09, 1e+12]"),
])
def test_names_inertia_and_steps_are_checked_at_load(tmp_path, old, new, field, hint):
    assert old in SCENE
    line = run_bad(tmp_path, SCENE.replace(old, new, 1))
    assert field in line and hint in line, line


def test_reference_conditions_name_interfaces(tmp_path):
    text = SCENE.replace('reduction = { method = "craig-bampton", modes = 2, frame = "pin" }',
                         'reduction = { method = "modes", modes = 2, fix = { pn = ["x", "y", "z"] } }')
    line = run_bad(tmp_path, text)
    assert "bodies.rod.reduction.fix.pn" in line and "did you mean 'pin'?" in line, line


def test_an_output_folder_that_is_a_file_is_refused_first(tmp_path):
    (tmp_path / "taken").write_text("a user's file")
    line = run_bad(tmp_path, SCENE, out="taken")
    assert "--out" in line and "existing file" in line
    assert (tmp_path / "taken").read_text() == "a user's file"


def test_a_build_folder_that_is_a_file_is_refused_first(tmp_path):
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE)
    (tmp_path / "build").write_text("x")
    p = run_ffrf("simulate", scene, "--out", tmp_path / "out", "--build-dir", tmp_path / "build", "--quiet")
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "--build-dir" in p.stderr
    assert not (tmp_path / "out").exists()


def test_preprocess_output_that_is_a_folder_is_refused(tmp_path):
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE)
    (tmp_path / "rod.fe.h5").mkdir()
    p = run_ffrf("preprocess", scene, "--body", "rod", "-o", tmp_path / "rod.fe.h5", "--quiet")
    assert p.returncode == 2 and "existing folder" in p.stderr and p.stderr.count("\n") == 1
    assert not any((tmp_path / "rod.fe.h5").iterdir())


def test_mistyped_body_of_a_command(tmp_path):
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE)
    p = run_ffrf("preprocess", scene, "--body", "rood", "-o", tmp_path / "x.fe.h5", "--quiet")
    assert p.returncode == 2 and "did you mean 'rod'?" in p.stderr and not (tmp_path / "x.fe.h5").exists()


def test_ctrl_c_in_the_eigensolve(tmp_path):
    # SLEPc and CHOLMOD run no Python while they factorise and iterate: the line comes when
    # they return (seconds here), and no ROM or temporary folder is left
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE.replace("size = 0.02, order = 1", "size = 0.006, order = 2").replace("modes = 2", "modes = 40"))
    out = tmp_path / "rod.rom.h5"
    code, last = interrupt_when(["reduce", scene, "--body", "rod", "-o", out, "--build-dir", tmp_path / "b"],
                                "craig-bampton modes of rod ...", tmp_path)
    assert code == 130 and last == MESSAGE, last
    assert not out.exists() and not [p for p in (tmp_path / "b").iterdir() if p.name.endswith(".tmp")]


def test_bare_command_prints_usage_and_version():
    p = run_ffrf()
    assert p.returncode == 0 and "usage: ffrf" in p.stdout
    for command in ("demo", "preprocess", "reduce", "simulate", "study"):
        assert command in p.stdout
    from ffrf import __version__
    v = run_ffrf("--version")
    assert v.returncode == 0 and v.stdout.strip() == f"ffrf {__version__}"


def interrupt_when(args, cue, tmp_path):
    """Run ffrf, send SIGINT once `cue` appears in its progress; (exit code, last stderr line)."""
    # SIGINT at its default action in the child, as in a terminal: a test runner started in the
    # background of a shell ignores it, and Python leaves an inherited "ignore" alone
    proc = subprocess.Popen(FFRF + [str(a) for a in args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=tmp_path, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 300
    seen = ""
    while cue not in seen and time.monotonic() < deadline:
        seen += proc.stderr.readline()
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    stdout, rest = proc.communicate(timeout=120)
    assert "Traceback" not in seen + rest and stdout == ""
    lines = rest.splitlines()                 # progress printed after the cue, then the one line
    assert lines and all(ln.startswith("ffrf: ") and ": error" not in ln for ln in lines[:-1]), rest
    return proc.returncode, lines[-1]


def test_ctrl_c_in_the_time_integration(tmp_path):
    # A rigid pendulum run long enough to be interrupted in its time integration (no FE code).
    scene = tmp_path / "pendulum.toml"
    scene.write_text((ROOT / "scenes" / "rigid_pendulum.toml").read_text().replace("t_end = ", "t_end = 1e2 #"))
    out = tmp_path / "out"
    code, last = interrupt_when(["simulate", scene, "--out", out, "--build-dir", tmp_path / "b"], "step ", tmp_path)
    assert code == 130 and last == MESSAGE, last
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_ctrl_c_while_gmsh_meshes(tmp_path):
    # gmsh runs no Python while it meshes (and its import resets SIGINT): the same one line
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE.replace("size = 0.02, order = 1", "size = 0.002, order = 1"))
    out = tmp_path / "rod.fe.h5"
    code, last = interrupt_when(["preprocess", scene, "--body", "rod", "-o", out], "meshing rod ...", tmp_path)
    assert code == 130 and last == MESSAGE, last
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.toml"]


def test_ctrl_c_while_gmsh_loads_is_python_s_to_handle():
    """gmsh.py sets SIGINT to the default action before it loads libgmsh (~0.5 s): a Ctrl-C then
    killed the process without a word. Imported through preprocess.gmsh_api that call is declined:
    the same SIGINT, sent while the library loads, raises KeyboardInterrupt once it has loaded."""
    code = ("import signal, sys, numpy\nprint('ready', flush=True)\ntry:\n    import preprocess.gmsh_api\n"
            "except KeyboardInterrupt:\n    sys.exit(42)\n"
            "sys.exit(43 if signal.getsignal(signal.SIGINT) is signal.default_int_handler else 44)")
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert proc.stdout.readline().strip() == "ready"
    time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=60) in (42, 43)          # 43: the import was done before the signal came


@pytest.mark.parametrize("fault, code, words", [
    (PermissionError(13, "Permission denied", "/no/such/place"), 2, ["/no/such/place", "Permission denied"]),
    (ZeroDivisionError("float division by zero"), 1, ["internal error: ZeroDivisionError", "please report"]),
])
def test_any_other_failure_is_one_line(tmp_path, monkeypatch, capsys, fault, code, words):
    """A fault from the file system or a defect, raised where the scene is run: one line on
    stderr and the exit code (2: the path and why; 1: a defect, its traceback kept in a file)."""
    from ffrf import cli

    def run(*args, **kw):
        raise fault

    monkeypatch.setattr(cli, "_simulate", run)
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE)
    assert cli.main(["simulate", str(scene), "--out", str(tmp_path / "out"), "--quiet"]) == code
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and all(w in err for w in words), err
    if code == 1:
        log = err.rsplit("with ", 1)[1].rstrip(")\n")
        assert "ZeroDivisionError" in open(log).read()


def test_a_beam_of_a_trillion_elements_is_refused_at_load():
    from contracts.errors import InputError
    from contracts.scene import read_scene_file, scene_from_dict

    raw = read_scene_file(ROOT / "scenes" / "spin_up_beam_stiffened.toml")
    raw["bodies"][0]["elements"] = 10 ** 12
    with pytest.raises(InputError, match=r"bodies.beam.elements = 1000000000000: must be >= 1 and <= 100000"):
        scene_from_dict(raw)


@pytest.mark.parametrize("make, words", [
    (lambda path: path.write_bytes(SCENE.encode("utf-16")), "is not UTF-8 text"),
    (lambda path: path.symlink_to(path), "cannot be read"),
])
def test_a_scene_file_that_cannot_be_read_is_one_line(tmp_path, make, words):
    scene = tmp_path / "scene.toml"
    make(scene)
    p = run_ffrf("simulate", scene, "--out", tmp_path / "out", "--quiet", cwd=tmp_path)
    assert p.returncode == 2 and len(p.stderr.splitlines()) == 1 and words in p.stderr, p.stderr
    assert not (tmp_path / "out").exists()
