"""All or nothing under kill -9: a run killed at any step of writing its outputs leaves the
previous results whole (or its own, whole, once swapped in), never a mix; the temporary folders
it leaves are removed by the next run. Fault points (contracts/files.py fault_point) kill the
run at each step of the commit."""
import errno
import os

import pytest

from conftest import run_ffrf
from contracts import files
from contracts.errors import InputError
from multibody.results import check_manifest, write_results
from test_results import synthetic_history

SCENE = """
[scene]
t_end = 0.02
gravity = [0.0, {g}, 0.0]

[solver]
dt = 1.0e-3

[accuracy]
estimate = false

[[bodies]]
name = "bar"
type = "flexible"
model = "solid"
geometry = {{ box = [0.5, 0.02, 0.02] }}
material = {{ E = 7.0e10, nu = 0.33, rho = 2700.0 }}
mesh = {{ size = 0.02, order = 1 }}
reduction = {{ method = "free-free", modes = 2 }}

[[sensors]]
name = "tip"
body = "bar"
point = [0.25, 0.0, 0.0]
"""

KILLED = -9                                      # subprocess's return code for SIGKILL


def _temporaries(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def _simulate(tmp_path, g, kill_at=None):
    scene = tmp_path / f"scene{g:+g}.toml"
    scene.write_text(SCENE.format(g=g))
    return run_ffrf("simulate", scene, "--out", tmp_path / "out", "--build-dir", tmp_path / "build", "--quiet",
                    cwd=tmp_path, env={"FFRF_KILL_AT": kill_at} if kill_at else None)


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("atomic")
    p = _simulate(tmp, -9.81)
    assert p.returncode == 0, p.stderr
    return tmp


@pytest.mark.parametrize("point, swapped", [("results:animation-written", False), ("results:before-swap", False),
                                            ("results:after-swap", True)])
def test_a_killed_run_never_mixes_two_runs(first_run, point, swapped):
    tmp = first_run
    before = check_manifest(tmp / "out")
    p = _simulate(tmp, +9.81, kill_at=point)     # gravity flipped: another run's results
    assert p.returncode == KILLED, p.stderr
    after = check_manifest(tmp / "out")          # every file is the one its manifest names
    if swapped:                                  # killed after its results replaced the previous ones
        assert after["run"] != before["run"] and after["scene"].endswith("scene+9.81.toml")
    else:
        assert after == before
    assert _temporaries(tmp)                     # the killed run's temporary folder is left...
    p = _simulate(tmp, -9.81)
    assert p.returncode == 0, p.stderr
    assert _temporaries(tmp) == []               # ...and the next run removes it
    assert check_manifest(tmp / "out")["scene"].endswith("scene-9.81.toml")


def test_a_run_killed_while_caching_leaves_a_temporary_the_next_run_removes(tmp_path):
    p = _simulate(tmp_path, -9.81, kill_at="file:before-rename")   # the first cache write: the FE model
    assert p.returncode == KILLED
    assert not (tmp_path / "out").exists()
    assert len(_temporaries(tmp_path / "build")) == 1 and not list((tmp_path / "build").glob("*.h5"))
    p = _simulate(tmp_path, -9.81)
    assert p.returncode == 0, p.stderr
    assert _temporaries(tmp_path / "build") == [] and len(list((tmp_path / "build").glob("*.h5"))) == 2


def test_without_an_atomic_exchange_the_folder_is_still_whole(tmp_path, monkeypatch):
    write_results(tmp_path / "out", synthetic_history(N=7, seed=1), max_frames=3)
    first = check_manifest(tmp_path / "out")
    monkeypatch.setattr(files, "_exchange", lambda a, b: errno.EINVAL)    # a file system without renameat2
    write_results(tmp_path / "out", synthetic_history(N=9, seed=2), max_frames=4)
    second = check_manifest(tmp_path / "out")
    assert second["run"] != first["run"] and len([f for f in second["files"] if f.startswith("animation/rod_")]) == 4
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_a_live_runs_temporary_folder_is_left_alone(tmp_path):
    import fcntl
    live = tmp_path / ".out.ffrf-abc123.tmp"
    live.mkdir()
    fd = os.open(live, os.O_RDONLY | os.O_DIRECTORY)
    fcntl.flock(fd, fcntl.LOCK_EX)               # another process's lock is another open file: same rule
    try:
        pid = os.fork()
        if pid == 0:                             # a second process: it must not remove a locked folder
            os._exit(len(files.remove_abandoned(tmp_path)))
        _, status = os.waitpid(pid, 0)
        assert os.WEXITSTATUS(status) == 0 and live.is_dir()
    finally:
        os.close(fd)
    assert files.remove_abandoned(tmp_path) == [live] and not live.exists()


def test_the_cli_refuses_a_folder_holding_other_files_before_any_work(tmp_path):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "thesis.tex").write_text("years of work")
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE.format(g=-9.81))
    p = run_ffrf("simulate", scene, "--out", tmp_path / "out", "--build-dir", tmp_path / "build")
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert "--out" in p.stderr and "thesis.tex" in p.stderr
    assert not (tmp_path / "build").exists() and (tmp_path / "out" / "thesis.tex").read_text() == "years of work"
    with pytest.raises(InputError):
        files.check_results_folder(tmp_path / "out", "--out")
