"""The build cache of FE models and ROMs, keyed by content.

Each cached file is named by its body and the first HASH_CHARS hex digits of its input hash
(contracts/hashing.py): `build/rod-<hash>.fe.h5` with `build/rod-<hash>.mesh.vtu` beside it, and
`build/rod-<hash>.rom.h5`. Scenes that share a body name therefore never overwrite each
other's models. The name only finds a file: `cached` reuses it only when its reader accepts it
(format, content checksum, physics checks) and the input hash stored inside is the one wanted;
otherwise it is rebuilt, said in a one-line warning.

Use is recorded in the file's mtime (a cache hit touches it), so "most recently used" needs no
index file. The cache is bounded per body name and kind: the KEEP most recently used FE models
and the KEEP most recently used ROMs of each body stay, older ones are removed after every build
and by `ffrf cache clean`. Only files whose names match the cache's pattern are ever removed.
Pure Python, no FE code (readers are passed in).
"""
from __future__ import annotations

import contextlib
import os
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path

from .errors import InputError
from .files import remove_abandoned

BUILD_DIR = Path("build")
HASH_CHARS = 12
KEEP = 15                         # entries kept per body name and kind: three runs' worth (a run uses five
                                  # ROMs of a body: its own, and four for its error estimate)
SUFFIXES = {"fe": ".fe.h5", "rom": ".rom.h5", "mesh": ".mesh.vtu"}

_ENTRY_KIND = {".fe.h5": "fe", ".mesh.vtu": "fe", ".rom.h5": "rom"}   # the mesh VTU belongs to its FE model
_SUFFIX = "|".join(re.escape(s) for s in SUFFIXES.values())
_CACHED = re.compile(rf"(?P<name>[^/]+)-(?P<hash>[0-9a-f]{{{HASH_CHARS}}})(?P<suffix>{_SUFFIX})")


def cache_path(build_dir, name: str, input_hash: str, kind: str) -> Path:
    """Where body `name`'s file of `kind` ('fe', 'rom' or 'mesh') with `input_hash` is cached."""
    return Path(build_dir) / f"{name}-{input_hash[:HASH_CHARS]}{SUFFIXES[kind]}"


def mesh_vtu_beside(fe_path) -> Path:
    """The ParaView mesh written beside an FE file: <stem>.mesh.vtu for <stem>.fe.h5."""
    fe_path = Path(fe_path)
    return fe_path.with_name(fe_path.name.removesuffix(SUFFIXES["fe"]) + SUFFIXES["mesh"])


def cached(path, want: str, read, progress=None):
    """The cache entry at `path` as `read` returns it (an object with `input_hash`), marked used,
    when the reader accepts it and its stored input hash is `want`; None when it is to be built:
    missing, or unusable or stale (then said in a one-line warning: which file and why). A folder
    (or another non-file) at `path` is refused: the cache removes only what it wrote."""
    path = Path(path)
    if path.exists() and not path.is_file():
        raise InputError("build cache entry", str(path), "is a folder, not a file; allowed: a file (move the "
                         "folder away: the cache keeps this body's model under this name)")
    if not path.exists():
        return None
    try:
        found = read(path)
    except InputError as e:
        why = getattr(e, "problem", str(e))
    else:
        if found.input_hash == want:
            mark_used(path)
            return found
        why = "its stored input hash is not the scene's (a file of another model under this name)"
    if progress is not None:
        progress.warn(f"rebuilding {path}: {why}")
    return None


def mark_used(path):
    """Record a cache hit: the file's mtime is its last use (a read-only cache just is not bounded)."""
    with contextlib.suppress(OSError):
        os.utime(path)


@dataclass
class Entry:
    """One cached FE model (with its mesh VTU) or ROM."""
    name: str
    kind: str                         # 'fe' or 'rom'
    hash: str                         # the HASH_CHARS hex digits in the file name
    files: list = field(default_factory=list)
    last_used: float = 0.0            # the newest mtime of its files
    size: int = 0                     # bytes


def entries(build_dir) -> list:
    """The cache entries in build_dir, most recently used first."""
    found = {}
    for path, st in _files(build_dir):
        m = _CACHED.fullmatch(path.name)
        if m is None:
            continue
        key = (m["name"], _ENTRY_KIND[m["suffix"]], m["hash"])
        e = found.setdefault(key, Entry(*key))
        e.files.append(path)
        e.last_used, e.size = max(e.last_used, st.st_mtime), e.size + st.st_size
    return sorted(found.values(), key=lambda e: e.last_used, reverse=True)


def stale(found: list, keep: int = KEEP) -> list:
    """The entries beyond the `keep` most recently used of each body name and kind."""
    seen, out = {}, []
    for e in found:                                   # most recently used first
        n = seen[e.name, e.kind] = seen.get((e.name, e.kind), 0) + 1
        if n > keep:
            out.append(e)
    return out


def remove(paths: list, progress=None, why: str = "") -> list:
    """Delete the files (one already gone is fine: another run may clean too); say each."""
    removed = []
    for path in paths:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
            removed.append(path)
            if progress is not None:
                progress.say(f"removed {path}{why}")
    return removed


UNBOUNDED = ".unbounded"     # a file of this name in a build folder: every entry there is in use (a study's)


def bound(build_dir, name: str, progress=None, keep: int = KEEP) -> list:
    """After a build: remove body `name`'s entries beyond the `keep` most recently used of each
    kind (none in a folder marked UNBOUNDED); returns the removed files."""
    if (Path(build_dir) / UNBOUNDED).exists():
        return []
    old = [e for e in stale(entries(build_dir), keep) if e.name == name]
    return remove([p for e in old for p in e.files], progress, f" (cache keeps {keep} per body and kind)")


def clean(build_dir, everything: bool = False, keep: int = KEEP, progress=None) -> list:
    """Remove stale entries (beyond `keep` per body and kind), or with `everything` every cache
    entry, and the temporary folders of killed runs (contracts/files.py: those of live runs are
    locked); returns the removed paths. Files not named like cache files are never touched."""
    found = entries(build_dir)
    old = found if everything else stale(found, keep)
    temps = remove_abandoned(build_dir)
    if progress is not None:
        for path in temps:
            progress.say(f"removed {path} (a killed run's temporary folder)")
    return remove([p for e in old for p in e.files], progress) + temps


def _files(build_dir) -> list:
    """(path, stat) of the regular files in build_dir (not symlinks: what they point to is not
    the cache's); a file removed meanwhile by another run is skipped."""
    build_dir = Path(build_dir)
    out = []
    for path in build_dir.iterdir() if build_dir.is_dir() else ():
        with contextlib.suppress(FileNotFoundError):
            st = path.lstat()
            if stat.S_ISREG(st.st_mode):
                out.append((path, st))
    return out
