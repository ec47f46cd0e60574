"""When the file system says no (a read-only mount, /proc, a full disk), `ffrf simulate` says so in
one line naming the path, exits 2 and leaves nothing behind. The full and read-only file systems
are small tmpfs mounts (root only: skipped elsewhere)."""
import os
import subprocess

import pytest

from conftest import ROOT, run_ffrf

RIGID = (ROOT / "scenes" / "rigid_pendulum.toml").read_text().replace("t_end = 2.0", "t_end = 0.1")
FLEXIBLE = ROOT / "scenes" / "flexible_pendulum.toml"


@pytest.fixture
def tmpfs(tmp_path):
    """mount(options) -> a fresh tmpfs folder, unmounted at the end."""
    mounted = []

    def mount(options):
        where = tmp_path / f"fs{len(mounted)}"
        where.mkdir()
        p = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)], capture_output=True)
        if p.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here: {p.stderr.decode().strip()}")
        mounted.append(where)
        return where
    yield mount
    for where in mounted:
        subprocess.run(["umount", str(where)], check=True)


def one_line_error(p, *words):
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ffrf: error:"), p.stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


def simulate(tmp_path, scene_text, out, build=None):
    scene = tmp_path / "scene.toml"
    scene.write_text(scene_text)
    return run_ffrf("simulate", scene, "--out", out, "--build-dir", build or tmp_path / "build", "--quiet",
                    cwd=tmp_path)


def test_results_under_proc_are_refused_before_any_work(tmp_path):
    one_line_error(simulate(tmp_path, RIGID, "/proc/ffrf-results"), "--out", "/proc", "no folder can be made",
                   "allowed: a folder on a writable file system")
    one_line_error(simulate(tmp_path, RIGID, tmp_path / "out", build="/proc/ffrf-build"), "--build-dir", "/proc")


def test_a_build_cache_that_is_a_file_is_named_as_one(tmp_path):
    (tmp_path / "f").write_text("")
    one_line_error(run_ffrf("cache", "list", "--build-dir", tmp_path / "f"), "--build-dir", "is a file")
    one_line_error(run_ffrf("cache", "list", "--build-dir", tmp_path / "none"), "--build-dir", "no such folder")


@pytest.mark.parametrize("command", [["reduce", "--body", "rod", "--build-dir", "build"], ["preprocess", "--body", "rod"],
                                     ["export", "--body", "rod", "--to", "inp", "--build-dir", "build"]],
                         ids=lambda c: c[0])
def test_an_output_file_that_is_the_scene_is_refused(tmp_path, command):
    scene = tmp_path / "scene.toml"
    text = FLEXIBLE.read_text()
    scene.write_text(text)
    p = run_ffrf(command[0], scene, *command[1:], "-o", tmp_path / "." / "scene.toml", "--quiet", cwd=tmp_path)
    one_line_error(p, "--out", "the scene file it reads")
    assert scene.read_text() == text and not (tmp_path / "build").exists()


@pytest.mark.parametrize("build", ["out", "out/cache", "."], ids=["same", "inside", "around"])
def test_a_build_cache_that_overlaps_the_results_folder_is_refused(tmp_path, build):
    one_line_error(simulate(tmp_path, RIGID, tmp_path / "out", build=tmp_path / build), "--build-dir", "--out")
    assert not (tmp_path / "out").exists()


def test_a_read_only_file_system_is_refused_before_any_work(tmp_path, tmpfs):
    ro = tmpfs("ro,size=1m")
    one_line_error(simulate(tmp_path, RIGID, ro / "out"), "--out", "Read-only file system")


def test_results_that_cannot_fit_are_refused_before_the_run(tmp_path, tmpfs):
    full = tmpfs("size=64k")                 # the rigid pendulum's plots alone are larger
    one_line_error(simulate(tmp_path, RIGID, full / "out"), "output.frames = 100", "MB free", "fewer frames")
    assert os.listdir(full) == []


def test_a_full_disk_while_writing_results_leaves_nothing(tmp_path, tmpfs, monkeypatch):
    """The disk filling up after the size check (another writer, a bound beaten): in-process,
    the check told there is room."""
    import ffrf.simulation as simulation
    from contracts.scene import load_scene
    full = tmpfs("size=64k")
    monkeypatch.setattr(simulation, "free_bytes", lambda path: 1 << 40)
    scene = tmp_path / "scene.toml"
    scene.write_text(RIGID)
    with pytest.raises(OSError) as e:
        simulation.simulate_scene(load_scene(scene), full / "out", tmp_path / "build")
    assert e.value.errno == 28 and e.value.filename == str(full / "out")
    assert os.listdir(full) == []


def test_a_full_disk_while_caching_an_fe_model_leaves_nothing(tmp_path, tmpfs):
    full = tmpfs("size=128k")                # the pendulum's FE file is ~10 MB
    one_line_error(simulate(tmp_path, FLEXIBLE.read_text(), tmp_path / "out", build=full / "build"),
                   str(full / "build"), ".fe.h5", os.strerror(28))
    assert os.listdir(full / "build") == [] and not (tmp_path / "out").exists()
