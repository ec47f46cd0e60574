"""Bad input to `ffrf preprocess`, run through the CLI as a user runs it.

Every case must: exit with code 2; print exactly one line on stderr, starting with
"ffrf: error:", that names the field, the value and what is allowed; and leave no output
behind (neither OUT, nor a temporary file in its folder, nor the .mesh.vtu, nor build/).
The runs use `--quiet` so that stderr holds only the error (progress also goes to stderr);
`test_error_is_last_line_with_progress` checks the same without `--quiet`.
"""
import json
import re
import subprocess
import sys
import textwrap

import pytest

from conftest import STEEL, run_ffrf, scene_dict, solid_body

from contracts.errors import InputError
from contracts.scene import scene_from_dict


# --- helpers -----------------------------------------------------------------------------------

def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)                # a TOML basic string for ASCII text
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(c) for c in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(c)}" for k, c in v.items()) + " }"
    raise TypeError(v)


def _toml_key(k):
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def to_toml(scene: dict) -> str:
    """A scene dict as a TOML file: [[bodies]] entries with inline tables for nested keys."""
    lines = []
    for body in scene["bodies"]:
        lines.append("[[bodies]]")
        lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in body.items()]
        lines.append("")
    return "\n".join(lines)


def bar(**extra):
    """The small test bar (1 x 0.1 x 0.05 m steel box) with a coarse mesh."""
    extra.setdefault("size", 0.05)
    return solid_body("bar", **extra)


@pytest.fixture
def user(tmp_path):
    """Run `ffrf preprocess SCENE --body NAME -o OUT` in a fresh folder; OUT's folder exists
    beforehand so that a temporary file left there would be seen."""
    out = tmp_path / "out" / "bar.fe.h5"
    out.parent.mkdir()

    def run(scene, body="bar", quiet=True, extra=()):
        if isinstance(scene, dict):
            path = tmp_path / "scene.toml"
            path.write_text(to_toml(scene))
        else:
            path = scene
        args = ["preprocess", path, "--body", body, "-o", out, *extra] + (["--quiet"] if quiet else [])
        return run_ffrf(*args, cwd=tmp_path, timeout=300)
    run.out, run.dir = out, tmp_path
    return run


def assert_bad_input(p, user, field, value, allowed):
    """Exit 2, one stderr line `ffrf: error: ...` naming `field`, containing `value` (as the
    user wrote it) and each of the `allowed` phrases; no output files."""
    assert p.returncode == 2, f"exit {p.returncode}\nstdout: {p.stdout}\nstderr: {p.stderr}"
    lines = p.stderr.splitlines()
    assert len(lines) == 1, f"stderr is not one line:\n{p.stderr}"
    line = lines[0]
    assert line.startswith("ffrf: error:"), line
    # the field as a whole dotted name: `...select` must not match `...select.group`
    assert re.search(rf"(?<![\w.-]){re.escape(field)}(?![\w.])", line), f"field {field!r} not named: {line}"
    assert value in line, f"value {value!r} not shown: {line}"
    for phrase in ([allowed] if isinstance(allowed, str) else allowed):
        assert phrase in line, f"{phrase!r} (what is allowed) missing: {line}"
    assert_no_output(user)


def assert_no_output(user):
    out = user.out
    assert not out.exists()
    assert not out.with_name("bar.mesh.vtu").exists()
    assert sorted(p.name for p in out.parent.iterdir()) == [], "files left in the output folder"
    assert not (user.dir / "build").exists(), "default output folder created"


def write_step(path, kind):
    """A small STEP file written by gmsh's OpenCASCADE kernel (in a subprocess: gmsh prints
    OpenCASCADE's transfer statistics on stdout). Coordinates are in millimetres, the unit
    gmsh declares in the files it writes."""
    shapes = {
        "surface": "occ.addRectangle(0, 0, 0, 100, 50)",
        "curve": "occ.addLine(occ.addPoint(0, 0, 0), occ.addPoint(100, 0, 0))",
    }[kind]
    script = textwrap.dedent(f"""
        import gmsh
        gmsh.initialize(readConfigFiles=False)
        gmsh.option.setNumber("General.Terminal", 0)
        occ = gmsh.model.occ
        {shapes}
        occ.synchronize()
        gmsh.write({str(path)!r})
        gmsh.finalize()
    """)
    subprocess.run([sys.executable, "-c", script], check=True, capture_output=True, timeout=120)
    assert path.is_file()
    return path


# --- geometry files ------------------------------------------------------------------------------

def test_missing_geometry_file(user):
    p = user(scene_dict(bar(geometry={"step": "missing.step"})))
    assert_bad_input(p, user, "bodies.bar.geometry.step", "'missing.step'", "no such file")


@pytest.mark.parametrize("link, why", [("part.step", "never reaches a file"), ("gone.step", "a symlink to a missing file")])
def test_geometry_is_a_broken_symlink(user, link, why):
    (user.dir / "part.step").symlink_to(user.dir / link)      # a loop onto itself, or dangling
    p = user(scene_dict(bar(geometry={"step": "part.step"})))
    assert_bad_input(p, user, "bodies.bar.geometry.step", "'part.step'", why)


def test_geometry_is_a_directory(user):
    (user.dir / "part.step").mkdir()
    p = user(scene_dict(bar(geometry={"step": "part.step"})))
    assert_bad_input(p, user, "bodies.bar.geometry.step", "'part.step'", [])


def test_geometry_is_a_directory_message(user):
    (user.dir / "part.step").mkdir()
    p = user(scene_dict(bar(geometry={"step": "part.step"})))
    assert p.returncode == 2
    assert "directory" in p.stderr and "no such file" not in p.stderr, p.stderr


@pytest.mark.parametrize("content", [b"ISO-10303-21;\nthis is not STEP\n", bytes(range(256)) * 4],
                         ids=["text", "binary"])
def test_garbage_step_file(user, content):
    path = user.dir / "part.step"
    path.write_bytes(content)
    p = user(scene_dict(bar(geometry={"step": str(path)})))
    assert_bad_input(p, user, "bodies.bar.geometry.step", str(path), "STEP")


def test_garbage_step_file_keeps_stdout_clean(user):
    path = user.dir / "part.step"
    path.write_bytes(b"ISO-10303-21;\nthis is not STEP\n")
    p = user(scene_dict(bar(geometry={"step": str(path)})), extra=["--json"])
    assert p.returncode == 2
    assert p.stdout == "", f"stdout of a failed --json run: {p.stdout!r}"


@pytest.mark.parametrize("kind", ["surface", "curve"])
def test_step_without_solid(user, kind):
    path = write_step(user.dir / f"{kind}.step", kind)
    p = user(scene_dict(bar(geometry={"step": str(path)})))
    assert_bad_input(p, user, "bodies.bar.geometry.step", str(path), ["no solid", "allowed:"])


# --- material ------------------------------------------------------------------------------------

@pytest.mark.parametrize("E, allowed", [(0.0, "must be > 0"), (-2.1e11, "must be > 0"), (1e300, "must be <= 1e+20")],
                         ids=["zero", "negative", "1e300"])
def test_bad_young_modulus(user, E, allowed):
    p = user(scene_dict(bar(material={**STEEL, "E": E})))
    assert_bad_input(p, user, "bodies.bar.material.E", f"= {E!r}", allowed)


@pytest.mark.parametrize("rho, allowed", [(0.0, "must be > 0"), (-7850.0, "must be > 0"), (1e9, "must be <= 100000")],
                         ids=["zero", "negative", "1e9"])
def test_bad_density(user, rho, allowed):
    p = user(scene_dict(bar(material={**STEEL, "rho": rho})))
    assert_bad_input(p, user, "bodies.bar.material.rho", f"= {rho!r}", allowed)


@pytest.mark.parametrize("nu", [-1.0, 0.5, 0.7])
def test_bad_poisson_ratio(user, nu):
    p = user(scene_dict(bar(material={**STEEL, "nu": nu})))
    assert_bad_input(p, user, "bodies.bar.material.nu", f"= {nu!r}", "(-1, 0.5)")


# --- mesh ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("size", [0.0, -0.02], ids=["zero", "negative"])
def test_bad_mesh_size(user, size):
    p = user(scene_dict(bar(size=size)))
    assert_bad_input(p, user, "bodies.bar.mesh.size", f"= {size!r}", "must be > 0")


def test_mesh_beyond_memory(user):
    # 1 m^3 at h = 1e-4 m is ~1e13 tetrahedra: refused by the estimate, before meshing starts
    p = user(scene_dict(bar(geometry={"box": [1.0, 1.0, 1.0]}, size=1e-4)))
    assert_bad_input(p, user, "bodies.bar.mesh.size", "= 0.0001", ["available", "allowed: size >="])
    smallest = float(re.search(r"size >= ([0-9.eE+-]+)", p.stderr).group(1))
    assert 1e-4 < smallest < 1.0


# --- interfaces and regions ------------------------------------------------------------------------

def test_interface_selects_no_nodes(user):
    itf = {"pin": {"center": [5.0, 5.0, 5.0], "select": {"within": 1e-6}}}
    p = user(scene_dict(bar(interfaces=itf)))
    assert_bad_input(p, user, "bodies.bar.interfaces.pin.select", "1e-06", ["selects no nodes", "widen"])


def test_interface_unknown_group(user):
    itf = {"pin": {"center": [-0.5, 0.0, 0.0], "select": {"group": "nosuch"}}}
    p = user(scene_dict(bar(interfaces=itf)))
    assert_bad_input(p, user, "bodies.bar.interfaces.pin.select.group", "'nosuch'",
                     ["no such surface physical group", "allowed:"])


def test_region_not_in_geometry(user):
    p = user(scene_dict(bar(regions={"nosuch": {"material": dict(STEEL)}})))
    assert_bad_input(p, user, "bodies.bar.regions.nosuch", "'nosuch'", ["no such volume group", "allowed: body"])


# --- the command line and the scene file -------------------------------------------------------------

def test_unknown_body(user):
    p = user(scene_dict(bar()), body="nosuch")
    assert_bad_input(p, user, "--body", "'nosuch'", ["unknown body", "allowed: bar"])


def test_unknown_key(user):
    p = user(scene_dict(bar(colour="red")))
    assert_bad_input(p, user, "bodies.bar.colour", "'red'", ["unknown key", "allowed:", "material"])


def test_unknown_key_nested(user):
    p = user(scene_dict(bar(material={**STEEL, "G": 8e10})))
    assert_bad_input(p, user, "bodies.bar.material.G", "80000000000.0", "allowed: E, nu, rho")


def test_wrong_type_string_for_number(user):
    p = user(scene_dict(bar(material={**STEEL, "E": "steel"})))
    assert_bad_input(p, user, "bodies.bar.material.E", "'steel'", "must be a finite number")


def test_wrong_type_short_vector(user):
    p = user(scene_dict(bar(geometry={"box": [1, 2]})))
    assert_bad_input(p, user, "bodies.bar.geometry.box", "[1, 2]", "must be a list of 3 numbers")


def test_invalid_toml(user):
    path = user.dir / "scene.toml"
    path.write_text('[[bodies]]\nname = "bar"\ngeometry = { box = [1.0, 0.1, 0.05 }\n')
    p = user(path)
    assert_bad_input(p, user, "SCENE", str(path), "not valid TOML")


def test_missing_scene_file(user):
    path = user.dir / "nosuch.toml"
    p = user(path)
    assert_bad_input(p, user, "SCENE", str(path), "cannot be read")


# --- progress on, and the Python API -------------------------------------------------------------------

def test_error_is_last_line_with_progress(user):
    """Without --quiet the progress lines come first; the error is still one line, the last."""
    itf = {"pin": {"center": [5.0, 5.0, 5.0], "select": {"within": 1e-6}}}
    p = user(scene_dict(bar(interfaces=itf)), quiet=False)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.splitlines()
    errors = [ln for ln in lines if ln.startswith("ffrf: error:")]
    assert errors == [lines[-1]], p.stderr
    assert "bodies.bar.interfaces.pin.select" in lines[-1]
    assert "Traceback" not in p.stderr
    assert_no_output(user)


def test_python_api_raises_input_error():
    data = scene_dict(bar(material={**STEEL, "nu": 0.5}))
    with pytest.raises(InputError) as e:
        scene_from_dict(data)
    assert e.value.field == "bodies.bar.material.nu"
    assert e.value.value == 0.5
    assert "(-1, 0.5)" in e.value.allowed
    assert isinstance(e.value, ValueError)          # callers catching ValueError see it too
