"""Content integrity of FE and ROM files: a file changed after it was written (flipped bytes,
an edited dataset) or written inconsistent (K, M and frequencies that disagree, an asymmetric
or mis-scaled FE matrix) is never used. A cached one is rebuilt, said in one warning line, and
the result is the clean build's; one the user named is refused in one line naming the file and
how to rebuild it (exit 2)."""
import contextlib
import io
import shutil

import h5py
import numpy as np
import pytest

from conftest import ROOT, assert_same, run_ffrf, scene_dict, solid_body
from contracts.cache import cache_path, cached
from contracts.checksum import stamp
from contracts.errors import InputError
from contracts.progress import Progress
from contracts.rom import read_rom
from contracts.scene import load_scene, scene_from_dict
from ffrf.pipeline import body_roms, built_inputs

BEAM_SCENE = (ROOT / "scenes" / "slider_crank_beam.toml").read_text().replace("t_end = 0.1", "t_end = 2.0e-5")
SEED = 20240611


# ---------------------------------------------------------------- helpers

def dataset_spans(path) -> list:
    """(file offset, bytes) of every stored dataset: where a flipped byte changes data."""
    spans = []

    def visit(_, obj):
        if isinstance(obj, h5py.Dataset):
            offset, size = obj.id.get_offset(), obj.id.get_storage_size()
            if offset is not None and size:
                spans.append((offset, size))
    with h5py.File(path, "r") as f:
        f.visititems(visit)
    return spans


def data_offsets(path, count: int, rng) -> list:
    """`count` offsets inside datasets, each in a dataset drawn uniformly (small ones too)."""
    spans = dataset_spans(path)
    picks = rng.integers(0, len(spans), count)
    return [int(spans[i][0] + rng.integers(0, spans[i][1])) for i in picks]


def flipped(clean, out, offsets, rng):
    """A copy of `clean` at `out` with the byte at each offset XOR-ed with a nonzero mask."""
    data = bytearray(clean.read_bytes())
    for o in offsets:
        data[o] ^= int(rng.integers(1, 256))
    out.write_bytes(bytes(data))
    return out


@contextlib.contextmanager
def edited(path, restamp=False):
    """Edit an HDF5 file in place; with `restamp` its checksum is stored again (a file written
    inconsistent rather than changed afterwards: the physics checks must refuse it)."""
    with h5py.File(path, "r+") as f:
        yield f
        if restamp:
            stamp(f)


def refusal(read, path) -> str:
    """The one-line refusal of reading `path`: it names the file and how to rebuild it."""
    with pytest.raises(InputError) as e:
        read(path)
    text = str(e.value)
    assert "\n" not in text and str(path) in text and "rebuild it with `ffrf " in text, text
    return text


def _beam_scene(path):
    path.write_text(BEAM_SCENE)
    return load_scene(path)


@pytest.fixture(scope="module")
def beam_rom(tmp_path_factory):
    """A real ROM file (beam route: built in milliseconds) and the ROM read from it."""
    d = tmp_path_factory.mktemp("beam")
    rom = body_roms(_beam_scene(d / "scene.toml"), d / "build")["rod"]
    return cache_path(d / "build", "rod", rom.input_hash, "rom"), rom


@pytest.fixture(scope="module")
def fe_file(tmp_path_factory):
    """A real FE file (a coarse P2 bar with an interface) and the body read from it."""
    from preprocess import build_body_model, read_fe_body, write_fe_body
    body = build_body_model(scene_from_dict(scene_dict(solid_body(
        size=0.05, order=2, interfaces={"pin": {"center": [-0.5, 0.0, 0.0], "select": {"within": 0.03}}}))), "bar")
    path = write_fe_body(tmp_path_factory.mktemp("fe") / "bar.fe.h5", body)
    return path, read_fe_body(path)


def _reader(kind):
    if kind == "rom":
        return read_rom
    from preprocess import read_fe_body
    return read_fe_body


# ---------------------------------------------------------------- byte flips

@pytest.mark.parametrize("kind", ["rom", "fe"])
def test_a_byte_flipped_in_any_dataset_is_refused(kind, beam_rom, fe_file, tmp_path):
    clean = (beam_rom if kind == "rom" else fe_file)[0]
    rng = np.random.default_rng(SEED)
    for i, offset in enumerate(data_offsets(clean, 20, rng)):
        path = flipped(clean, tmp_path / f"{i}{clean.name}", [offset], rng)
        refusal(_reader(kind), path)


@pytest.mark.parametrize("kind", ["rom", "fe"])
def test_a_byte_flipped_anywhere_is_refused_or_changes_nothing(kind, beam_rom, fe_file, tmp_path):
    """Anywhere in the file, metadata and free space included: refused, or (a byte nothing
    reads) exactly the clean content."""
    clean, want = beam_rom if kind == "rom" else fe_file
    rng = np.random.default_rng(SEED + 1)
    size = clean.stat().st_size
    for i, offset in enumerate(rng.integers(0, size, 20)):
        path = flipped(clean, tmp_path / f"{i}{clean.name}", [int(offset)], rng)
        try:
            got = _reader(kind)(path)
        except InputError as e:
            assert "\n" not in str(e) and str(path) in str(e)
        else:
            assert_same(want, got)


def test_4_kib_of_finite_flips_in_the_stress_modes_are_refused(tmp_path):
    """A solid ROM's stress modes with 4 KiB flipped to other finite values."""
    from reduce import reduce_body
    scene = scene_from_dict(scene_dict(solid_body(size=0.05, order=1, reduction={"method": "free-free", "modes": 4})),
                            base_dir=tmp_path)
    clean = cache_path(tmp_path, "bar", built_inputs(scene, scene.body("bar"))[1], "rom")
    reduce_body(scene, "bar", build_dir=tmp_path)
    with h5py.File(clean, "r") as f:
        d = f["stress_modes"]
        offset, size = d.id.get_offset(), d.id.get_storage_size()
        stress = d[()]
    assert size >= 8192
    data = bytearray(clean.read_bytes())
    start = offset + (size // 2) // 8 * 8
    values = np.frombuffer(bytes(data[start:start + 4096]), dtype="<f8") * 1.5 + 1.0   # other, finite values
    data[start:start + 4096] = values.tobytes()
    path = tmp_path / "flipped.rom.h5"
    path.write_bytes(bytes(data))
    with h5py.File(path, "r") as f:
        assert np.isfinite(f["stress_modes"][()]).all() and not np.array_equal(f["stress_modes"][()], stress)
    assert "does not match its checksum" in refusal(read_rom, path)


# ---------------------------------------------------------------- edited datasets

ROM_EDITS = {
    "K[0,0] *= 4": lambda f: f["K"].__setitem__((0, 0), 4 * f["K"][0, 0]),
    "frequencies *= 100": lambda f: f["frequencies_hz"].__setitem__(slice(None), 100 * f["frequencies_hz"][()]),
    "M asymmetric": lambda f: f["M"].__setitem__((0, 1), f["M"][0, 1] + 1e-3),
    "M indefinite": lambda f: f["M"].__setitem__((1, 1), -1.0),
}


@pytest.mark.parametrize("edit, physics", [("K[0,0] *= 4", "frequencies_hz"), ("frequencies *= 100", "frequencies_hz"),
                                           ("M asymmetric", "ROM M = 'asymmetry"),
                                           ("M indefinite", "not positive definite")])
def test_an_edited_rom_is_refused_by_checksum_and_by_physics(beam_rom, tmp_path, edit, physics):
    clean, _ = beam_rom
    for restamp in (False, True):
        path = tmp_path / f"{restamp}.rom.h5"
        shutil.copy(clean, path)
        with edited(path, restamp) as f:
            ROM_EDITS[edit](f)
        text = refusal(read_rom, path)
        assert (physics if restamp else "does not match its checksum") in text, text


def _csr_edit(group, fn):
    """Apply fn(data, indptr, indices) -> new data to a CSR group of an FE file."""
    group["data"][...] = fn(group["data"][()], group["indptr"][()], group["indices"][()])


def _off_diagonal(data, indptr, indices, factor):
    """The first off-diagonal entry of row 0 scaled: the matrix is no longer symmetric."""
    k = next(k for k in range(indptr[0], indptr[1]) if indices[k] != 0)
    data = data.copy()
    data[k] *= factor
    return data


def _first_diagonal(data, indptr, indices, factor):
    k = next(k for k in range(indptr[0], indptr[1]) if indices[k] == 0)
    data = data.copy()
    data[k] *= factor
    return data


FE_EDITS = {
    "K *= 0.25": (lambda f: _csr_edit(f["K"], lambda d, p, i: 0.25 * d), "strain energy of a uniform unit strain"),
    "K[0,0] *= 4": (lambda f: _csr_edit(f["K"], lambda d, p, i: _first_diagonal(d, p, i, 4.0)), "rigid motion"),
    "K asymmetric": (lambda f: _csr_edit(f["K"], lambda d, p, i: _off_diagonal(d, p, i, 1.5)), "K asymmetry"),
    "M_s asymmetric": (lambda f: _csr_edit(f["M_s"], lambda d, p, i: _off_diagonal(d, p, i, 1.5)), "M_s asymmetry"),
    "M_s *= 2": (lambda f: _csr_edit(f["M_s"], lambda d, p, i: 2 * d), "total mass"),
    "node moved": (lambda f: f["nodes"].__setitem__((0, 0), f["nodes"][0, 0] + 1e-3), "rigid motion"),
}


@pytest.mark.parametrize("edit", list(FE_EDITS))
def test_an_edited_fe_file_is_refused_by_checksum_and_by_physics(fe_file, tmp_path, edit):
    from preprocess import read_fe_body
    clean, _ = fe_file
    change, physics = FE_EDITS[edit]
    for restamp in (False, True):
        path = tmp_path / f"{restamp}.fe.h5"
        shutil.copy(clean, path)
        with edited(path, restamp) as f:
            change(f)
        text = refusal(read_fe_body, path)
        assert (physics if restamp else "does not match its checksum") in text, text


def test_a_file_without_checksum_is_refused(beam_rom, fe_file, tmp_path):
    """As written before checksums (same version, attribute removed): not trusted."""
    from preprocess import read_fe_body
    for clean, read in ((beam_rom[0], read_rom), (fe_file[0], read_fe_body)):
        path = tmp_path / clean.name
        shutil.copy(clean, path)
        with edited(path) as f:
            del f.attrs["content_sha256"]
        assert "no content checksum" in refusal(read, path)


# ---------------------------------------------------------------- the build cache rebuilds

CACHE_DAMAGE = {
    "bytes flipped in K": lambda p: flipped(p, p, [o for o, _ in _span(p, "K")], np.random.default_rng(SEED)),
    "K[0,0] *= 4": lambda p: _edit_file(p, ROM_EDITS["K[0,0] *= 4"]),
    "frequencies *= 100": lambda p: _edit_file(p, ROM_EDITS["frequencies *= 100"]),
    "K[0,0] *= 4, restamped": lambda p: _edit_file(p, ROM_EDITS["K[0,0] *= 4"], restamp=True),
    "truncated": lambda p: p.write_bytes(p.read_bytes()[:4096]),
}


def _span(path, name):
    with h5py.File(path, "r") as f:
        return [(f[name].id.get_offset(), f[name].id.get_storage_size())]


def _edit_file(path, fn, restamp=False):
    with edited(path, restamp) as f:
        fn(f)


@pytest.mark.parametrize("damage", list(CACHE_DAMAGE))
def test_a_damaged_cached_rom_is_rebuilt_with_one_warning(tmp_path, damage):
    scene = _beam_scene(tmp_path / "scene.toml")
    build = tmp_path / "build"
    clean = body_roms(scene, build)["rod"]
    path = cache_path(build, "rod", clean.input_hash, "rom")
    CACHE_DAMAGE[damage](path)
    stream = io.StringIO()
    again = body_roms(scene, build, Progress(stream=stream))["rod"]
    assert_same(clean, again)
    warnings = [line for line in stream.getvalue().splitlines() if "warning" in line]
    assert len(warnings) == 1 and warnings[0].startswith(f"ffrf: warning: rebuilding {path}: "), warnings
    assert_same(clean, read_rom(path))                          # the file itself is whole again


def test_a_damaged_cached_rom_gives_the_clean_run_through_the_cli(tmp_path):
    scene = tmp_path / "scene.toml"
    scene.write_text(BEAM_SCENE)
    args = ["simulate", scene, "--build-dir", tmp_path / "build", "--quiet"]
    assert run_ffrf(*args, "--out", tmp_path / "clean", cwd=tmp_path).returncode == 0
    path = cache_path(tmp_path / "build", "rod", built_inputs(load_scene(scene), load_scene(scene).body("rod"))[1], "rom")
    _edit_file(path, ROM_EDITS["K[0,0] *= 4"])
    p = run_ffrf(*args, "--out", tmp_path / "again", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert p.stderr.strip().splitlines() == [f"ffrf: warning: rebuilding {path}: its content does not match its "
                                             "checksum (the file changed after it was written)"]
    assert (tmp_path / "again" / "sensors.csv").read_bytes() == (tmp_path / "clean" / "sensors.csv").read_bytes()


def test_a_damaged_cached_fe_model_is_rebuilt_before_it_is_reduced(tmp_path):
    """K scaled by 0.25 in the cached FE file: not reduced into a new ROM, rebuilt first."""
    from reduce import reduce_body
    body = solid_body(size=0.05, order=1, reduction={"method": "free-free", "modes": 3})
    scene = scene_from_dict(scene_dict(body), base_dir=tmp_path)
    clean = read_rom(reduce_body(scene, "bar", build_dir=tmp_path / "a")["rom"])
    fe_hash, _ = built_inputs(scene, scene.body("bar"))
    fe_path = cache_path(tmp_path / "a", "bar", fe_hash, "fe")
    _edit_file(fe_path, FE_EDITS["K *= 0.25"][0])
    for rom in (tmp_path / "a").glob("*.rom.h5"):
        rom.unlink()                                            # the ROM must be made again, from the FE model
    stream = io.StringIO()
    again = read_rom(reduce_body(scene, "bar", build_dir=tmp_path / "a", progress=Progress(stream=stream))["rom"])
    warnings = [line for line in stream.getvalue().splitlines() if "warning" in line]
    assert warnings == [f"ffrf: warning: rebuilding {fe_path}: its content does not match its checksum (the file "
                        "changed after it was written)"]
    # the same frequencies as the clean model's (to the eigensolver's round-off), not half of them
    assert np.allclose(again.frequencies_hz, clean.frequencies_hz, rtol=1e-9, atol=0)


def test_a_folder_at_a_cache_path_is_one_line_exit_2(tmp_path):
    scene = tmp_path / "scene.toml"
    scene.write_text(BEAM_SCENE)
    path = cache_path(tmp_path / "build", "rod", built_inputs(load_scene(scene), load_scene(scene).body("rod"))[1],
                      "rom")
    path.mkdir(parents=True)
    p = run_ffrf("simulate", scene, "--build-dir", tmp_path / "build", "--out", tmp_path / "out", "--quiet",
                 cwd=tmp_path)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1 and str(path) in lines[0] and "is a folder" in lines[0], p.stderr
    assert path.is_dir()                                        # what the cache did not write stays


def test_cached_reads_each_kind_of_entry(tmp_path, beam_rom):
    """contracts.cache.cached: missing -> None, silent; a folder -> refused; whole -> the object."""
    path, rom = beam_rom
    stream = io.StringIO()
    assert cached(tmp_path / "none.rom.h5", rom.input_hash, read_rom, Progress(stream=stream)) is None
    assert stream.getvalue() == ""
    (tmp_path / "dir.rom.h5").mkdir()
    with pytest.raises(InputError, match="is a folder"):
        cached(tmp_path / "dir.rom.h5", rom.input_hash, read_rom)
    assert_same(rom, cached(path, rom.input_hash, read_rom))


# ---------------------------------------------------------------- a file the user named

def test_a_damaged_rom_named_in_a_scene_is_refused_in_one_line(tmp_path, beam_rom):
    path = tmp_path / "rod.rom.h5"
    shutil.copy(beam_rom[0], path)
    _edit_file(path, ROM_EDITS["K[0,0] *= 4"])
    scene = tmp_path / "scene.toml"
    scene.write_text(BEAM_SCENE.replace('name = "rod"\n', 'name = "rod"\nrom = "rod.rom.h5"\n'))
    p = run_ffrf("simulate", scene, "--out", tmp_path / "out", "--build-dir", tmp_path / "build", cwd=tmp_path)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1, p.stderr
    assert str(path) in lines[0] and "does not match its checksum" in lines[0] and \
        f"rebuild it with `ffrf reduce <scene> --body rod -o {path}`" in lines[0], lines[0]
    assert not (tmp_path / "out" / "sensors.csv").exists()


def test_the_checksum_hashed_beside_the_reads_is_the_sequential_one(tmp_path, monkeypatch):
    """Slabs from PIPELINED_BYTES on are hashed on a second thread while the next is read; the
    digest must be the one of every field hashed in the reader's order on one thread."""
    import hashlib

    import contracts.checksum as checksum

    monkeypatch.setattr(checksum, "BLOCK_BYTES", 3 << 20)            # several slabs of one dataset
    rng = np.random.default_rng(SEED)
    path = tmp_path / "f.h5"
    with h5py.File(path, "w") as f:
        f["a"] = rng.standard_normal((4 << 20) // 8 * 3)              # 12 MiB: four pipelined slabs
        f["b"] = np.arange(5)                                        # small fields between them
        f.create_group("g")["c"] = rng.standard_normal((700, 1000))   # 5.3 MiB, two slabs
        f.attrs["x"] = "y"

    class Sequential:
        def __init__(self):
            self.h = hashlib.sha256()

        def update(self, data):
            self.h.update(data)

        def hexdigest(self):
            return self.h.hexdigest()

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            pass

    with h5py.File(path, "r") as f:
        pipelined = checksum.content_checksum(f)
        monkeypatch.setattr(checksum, "_Pipelined", Sequential)
        assert checksum.content_checksum(f) == pipelined
