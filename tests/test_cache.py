"""The build cache: files named by body and content hash, so scenes that share a body name keep
each other's models; bounded to the most recently used entries per body and kind; `ffrf cache`."""
import fcntl
import io
import json
import os
import time

import pytest

from conftest import ROOT, run_ffrf
from contracts import cache
from ffrf.pipeline import body_roms
from contracts.progress import Progress
from contracts.scene import load_scene

BEAM_SCENE = (ROOT / "scenes" / "slider_crank_beam.toml").read_text().replace("t_end = 0.1", "t_end = 2.0e-5")


def _beam_scene(path, side: float):
    """The beam slider-crank (body `rod`, built in milliseconds) with a square section of `side`."""
    path.write_text(BEAM_SCENE.replace("rectangle = [0.008, 0.008]", f"rectangle = [{side}, {side}]"))
    return path


def _simulate(scene, tmp_path):
    p = run_ffrf("simulate", scene, "--out", tmp_path / "out", "--build-dir", tmp_path / "build", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    return p.stderr


def _inodes(folder):
    return {p.name: p.stat().st_ino for p in folder.iterdir()}


def test_scenes_sharing_a_body_name_keep_each_others_roms(tmp_path):
    a, b = _beam_scene(tmp_path / "a.toml", 0.008), _beam_scene(tmp_path / "b.toml", 0.010)
    _simulate(a, tmp_path)
    _simulate(b, tmp_path)
    built = _inodes(tmp_path / "build")      # each scene's ROM, and four for its error estimate (2x the modes,
    assert len(built) == 10 and all(n.startswith("rod-") and n.endswith(".rom.h5") for n in built)  # stiffened,
    # two coarser beams)
    again = _simulate(a, tmp_path)
    assert "is up to date" in again and f"writing {tmp_path / 'build'}" not in again
    assert _inodes(tmp_path / "build") == built                    # nothing rewritten, nothing removed


def test_a_file_is_trusted_by_its_stored_hash_not_its_name(tmp_path):
    a, b = _beam_scene(tmp_path / "a.toml", 0.008), _beam_scene(tmp_path / "b.toml", 0.010)
    rom_a = body_roms(load_scene(a), tmp_path)["rod"]
    rom_b = body_roms(load_scene(b), tmp_path)["rod"]
    path_a = cache.cache_path(tmp_path, "rod", rom_a.input_hash, "rom")
    path_a.write_bytes(cache.cache_path(tmp_path, "rod", rom_b.input_hash, "rom").read_bytes())   # b's ROM, a's name
    assert body_roms(load_scene(a), tmp_path)["rod"].input_hash == rom_a.input_hash                # rebuilt


def test_a_build_bounds_the_cache_to_the_most_recently_used(tmp_path):
    """KEEP + 1 variants of `rod` built one after another, the first used again after the second
    was built: the second, now the least recently used, is removed after the last build, and said."""
    build, stream = tmp_path / "build", io.StringIO()
    scenes = [load_scene(_beam_scene(tmp_path / f"s{i}.toml", 0.006 + 0.001 * i)) for i in range(cache.KEEP + 1)]
    hashes = []
    for i, scene in enumerate(scenes):
        hashes.append(body_roms(scene, build, Progress(stream=stream))["rod"].input_hash)
        if i == 1:
            _age(build, 10)
            body_roms(scenes[0], build)                                   # a cache hit marks s0 as used
        _age(build, 10)
    unused = cache.cache_path(build, "rod", hashes[1], "rom")
    left = sorted(p.name for p in build.iterdir())
    assert left == sorted(cache.cache_path(build, "rod", h, "rom").name for h in hashes if h != hashes[1])
    assert f"removed {unused}" in stream.getvalue()


def _age(folder, seconds):
    """Make every file in `folder` look `seconds` older (mtime is the cache's record of use)."""
    for p in folder.iterdir():
        st = p.stat()
        os.utime(p, (st.st_atime - seconds, st.st_mtime - seconds))


def _fill(folder, names, now=None):
    """Files with the given names, the first one the most recently used."""
    folder.mkdir(exist_ok=True)
    now = now or time.time()
    for i, name in enumerate(names):
        p = folder / name
        p.write_text("x")
        os.utime(p, (now - 60 * i, now - 60 * i))


def _cache_cmd(*args):
    p = run_ffrf("cache", *args, "--json")
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


HASHES = [f"{i:012x}" for i in range(1, cache.KEEP + 3)]          # two more than the cache keeps
FOREIGN = ["notes.txt", "rod.rom.h5", "rod-1234.rom.h5", "rod-000000000001.rom.h5.bak", ".notes.txt.abc123.tmp"]


def test_clean_keeps_the_newest_per_body_and_kind_and_removes_leftover_temporaries(tmp_path):
    d = tmp_path / "build"
    fe = [f"rod-{h}.fe.h5" for h in HASHES]
    _fill(d, [f"rod-{h}.rom.h5" for h in HASHES] + [f"crank-{HASHES[0]}.rom.h5"] + FOREIGN)
    _fill(d, fe)
    _fill(d, [f"rod-{h}.mesh.vtu" for h in HASHES])                     # each beside its FE model
    dead, live = f".rod-{HASHES[0]}.rom.h5.ffrf-k2j_9x1a.tmp", f".rod-{HASHES[1]}.fe.h5.ffrf-u8a7sd0q.tmp"
    for name in (dead, live):
        (d / name).mkdir()
        (d / name / "rod.fe.h5").write_bytes(b"x" * 1000)
    fd = os.open(d / live, os.O_RDONLY | os.O_DIRECTORY)                 # a run writing it now holds its lock
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        s = _cache_cmd("clean", "--build-dir", d)
    finally:
        os.close(fd)
    kept = {h for h in HASHES[: cache.KEEP]}
    expect = sorted([f"rod-{h}.{k}" for h in kept for k in ("rom.h5", "fe.h5", "mesh.vtu")]
                    + [f"crank-{HASHES[0]}.rom.h5", live] + FOREIGN)
    assert sorted(p.name for p in d.iterdir()) == expect
    assert dead in {os.path.basename(p) for p in s["removed"]}
    assert len(s["kept"]) == 2 * cache.KEEP + 1


def test_clean_keep_and_list(tmp_path):
    d = tmp_path / "build"
    _fill(d, [f"rod-{h}.rom.h5" for h in HASHES])
    listed = _cache_cmd("list", "--build-dir", d)["entries"]
    assert [e["hash"] for e in listed] == HASHES and {e["kind"] for e in listed} == {"rom"}
    _cache_cmd("clean", "--keep", "1", "--build-dir", d)
    assert [p.name for p in d.iterdir()] == [f"rod-{HASHES[0]}.rom.h5"]


def test_clean_all_leaves_foreign_files_alone(tmp_path):
    d = tmp_path / "build"
    _fill(d, [f"rod-{HASHES[0]}.rom.h5", f"rod-{HASHES[0]}.fe.h5", f"rod-{HASHES[0]}.mesh.vtu"] + FOREIGN)
    (d / f".rod-{HASHES[1]}.rom.h5.ffrf-abcd1234.tmp").mkdir()                  # a killed run's
    s = _cache_cmd("clean", "--all", "--build-dir", d)
    assert sorted(p.name for p in d.iterdir()) == sorted(FOREIGN) and len(s["removed"]) == 4


@pytest.mark.parametrize("args, field", [
    (["clean", "--keep", "0"], "--keep"),
    (["clean", "--keep", "many"], "--keep"),
    (["list", "--build-dir", "nosuch"], "--build-dir"),
    (["clean", "--bogus"], "--bogus"),
    (["prune"], "prune"),
])
def test_bad_cache_input_is_one_line_exit_2(tmp_path, args, field):
    (tmp_path / "build").mkdir()
    p = run_ffrf("cache", *args, cwd=tmp_path)
    assert p.returncode == 2 and p.stdout == ""
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ffrf: error: ") and field in lines[0]


def test_a_cached_fe_model_without_its_mesh_file_gets_it_again(tmp_path):
    """A run stopped between writing an FE model and its ParaView mesh (.mesh.vtu) left the model
    alone in the cache, and every later run took it as up to date: the mesh file is now written
    again from the model when the model is next read, with the same content."""
    scene = tmp_path / "bar.toml"
    scene.write_text((ROOT / "scenes" / "flexible_pendulum.toml").read_text().replace("size = 0.01", "size = 0.05")
                     .replace("mesh_size = 0.005", "mesh_size = 0.05"))
    build = tmp_path / "build"
    p = run_ffrf("preprocess", scene, "--body", "rod", "--build-dir", build, "--quiet", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    vtu = next(build.glob("rod-*.mesh.vtu"))
    first = vtu.read_bytes()
    vtu.unlink()
    p = run_ffrf("reduce", scene, "--body", "rod", "--build-dir", build, cwd=tmp_path)
    assert p.returncode == 0 and "is up to date" in p.stderr and f"wrote the missing {vtu}" in p.stderr, p.stderr
    assert vtu.read_bytes() == first
