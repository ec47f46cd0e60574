"""Content checksums of the FE and ROM files (HDF5): a file changed after it was written
(flipped bytes on disk, an edited dataset) no longer matches the checksum stored in it.

SHA-256 over every group, dataset and attribute in the order a reader sees them (each group's
own iteration order: by name, or by creation where the group tracks it; attributes by name):
each dataset's name, dtype, shape and bytes, each attribute's name and value. Stored as the
root attribute CHECKSUM_ATTR, which is itself left out. numpy and h5py only.

`read_checked` opens such a file for a reader (the ROM and the FE file): its format, version and
checksum first, and every refusal one line naming the file and the command that rebuilds it.
"""
from __future__ import annotations

import hashlib
import json
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from .errors import InputError, UnusableFile

CHECKSUM_ATTR = "content_sha256"
BLOCK_BYTES = 1 << 26               # datasets are hashed in slabs of about this size: bounded memory
PIPELINED_BYTES = 1 << 20           # updates from this size on are hashed beside the next read


def content_checksum(f: h5py.Group) -> str:
    """The hex SHA-256 of the content of an open file (or group)."""
    with _Pipelined() as h:
        _group(h, f)
        return h.hexdigest()


class _Pipelined:
    """SHA-256 whose large updates run in order on a second thread (hashlib lets go of the GIL for
    them), so that the next slab is read from the file while the last is hashed; small ones run
    here, after any in flight (a thread's hand-over costs more than hashing them)."""

    def __init__(self):
        self._h, self._pool, self._last = hashlib.sha256(), None, None

    def update(self, data):
        if self._last is not None:
            self._last.result()                          # at most one slab in flight: bounded memory
            self._last = None
        if memoryview(data).nbytes < PIPELINED_BYTES:
            self._h.update(data)
            return
        if self._pool is None:
            self._pool = ThreadPoolExecutor(1)
        self._last = self._pool.submit(self._h.update, data)

    def hexdigest(self) -> str:
        if self._last is not None:
            self._last.result()
        return self._h.hexdigest()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self._pool is not None:
            self._pool.shutdown(wait=True)


def stamp(f: h5py.File):
    """Store the checksum of a file just written (open for writing)."""
    f.flush()
    f.attrs[CHECKSUM_ATTR] = content_checksum(f)


def checksum_of(f: h5py.File) -> str | None:
    """The checksum an open file stores, None when it stores none."""
    stored = f.attrs.get(CHECKSUM_ATTR)
    if stored is None:
        return None
    return stored.decode(errors="replace") if isinstance(stored, bytes) else str(stored)


def checksum_problem(f: h5py.File) -> str | None:
    """What is wrong with an open file's stored checksum, None when it matches its content."""
    stored = checksum_of(f)
    if stored is None:
        return f"it has no content checksum ({CHECKSUM_ATTR})"
    if stored != content_checksum(f):
        return "its content does not match its checksum (the file changed after it was written)"
    return None


@dataclass(frozen=True)
class FileKind:
    """A kind of checksummed file: its name in messages, what a path must be, its format and
    version, the root attribute that names its body, and the command that rebuilds it
    (`{name}`, `{path}` filled in)."""
    label: str
    allowed: str
    format_name: str
    version: int
    name_attr: str
    rebuild: str


def unusable(kind: FileKind, path, problem: str, name=None) -> UnusableFile:
    """The refusal of file `path` of `kind`, with the command that rebuilds it."""
    name = name if isinstance(name, str) and name and "`" not in name else "<body>"
    return UnusableFile(kind.label, path, problem, "rebuild it with `" + kind.rebuild.format(name=name, path=path) + "`")


def read_checked(path, kind: FileKind, read):
    """`read(f)` of the open file at `path` once its format, version and checksum are right;
    a folder or a missing file is an InputError, anything else wrong an UnusableFile."""
    path = Path(path)
    if path.is_dir():
        raise InputError(kind.label, str(path), f"is a folder; allowed: {kind.allowed}")
    if not path.is_file():
        raise InputError(kind.label, str(path), "does not exist")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise unusable(kind, path, f"it cannot be opened as HDF5 ({_line(e)})") from None
    with f:
        fmt = f.attrs.get("format")
        if isinstance(fmt, str) and fmt.startswith("ffrf-") and fmt != kind.format_name:
            # a file of another kind: no command that rebuilds this kind over it
            raise UnusableFile(kind.label, path, f"it is an ffrf file of another kind (format {fmt!r})",
                               f"allowed: {kind.allowed}")
        try:
            problem = _format_problem(f, kind) or checksum_problem(f)
            value = None if problem else read(f)
        except (KeyError, ValueError, TypeError, OSError, RuntimeError, json.JSONDecodeError) as e:
            problem = f"it is truncated or corrupt ({_line(e)})"
        if problem:
            raise unusable(kind, path, problem, _stored_name(f, kind))
    return value


def _format_problem(f, kind: FileKind) -> str | None:
    """What is wrong with an open file's format and version for this reader, or None."""
    fmt, version = f.attrs.get("format"), f.attrs.get("version")
    if fmt != kind.format_name:
        return f"its format is {fmt!r}, allowed: '{kind.format_name}'"
    try:
        version = int(version)
    except (TypeError, ValueError):
        return f"its version is {version!r}, allowed: {kind.version}"
    if version > kind.version:
        return f"its version is {version}, allowed: <= {kind.version} (written by a newer ffrf)"
    if version < kind.version:
        return (f"its version is {version}, allowed: {kind.version} (written by an older ffrf, without a "
                "content checksum)")
    return None


def _stored_name(f, kind: FileKind):
    """The body name an open file says, None if unreadable (for the remedy only)."""
    try:
        return f.attrs.get(kind.name_attr)
    except (OSError, KeyError, RuntimeError, ValueError, TypeError):
        return None


def _line(e: Exception) -> str:
    return " ".join(str(e).split())


def _field(h, tag: bytes, payload: bytes):
    """A tagged, length-prefixed field: no two different contents hash the same bytes."""
    h.update(tag + len(payload).to_bytes(8, "little"))
    h.update(payload)


def _attrs(h, obj):
    for key in sorted(obj.attrs):
        if obj.name == "/" and key == CHECKSUM_ATTR:
            continue
        _field(h, b"A", key.encode())
        _value(h, obj.attrs[key])


def _value(h, v):
    if isinstance(v, str):
        _field(h, b"s", v.encode())
    elif isinstance(v, bytes):
        _field(h, b"b", v)
    else:
        a = np.asarray(v)
        if a.dtype.kind == "O":                          # an array of strings: its items as text
            _field(h, b"o", repr(a.tolist()).encode())
        else:
            _field(h, b"a", f"{a.dtype.str}{a.shape}".encode())
            _field(h, b"d", np.ascontiguousarray(a).tobytes())


def _group(h, g: h5py.Group):
    _attrs(h, g)
    for name in g:                                       # the group's own order, as readers iterate it
        obj = g[name]
        if isinstance(obj, h5py.Group):
            _field(h, b"G", name.encode())
            _group(h, obj)
        else:
            _field(h, b"D", name.encode())
            _dataset(h, obj)
            _attrs(h, obj)


def _dataset(h, d: h5py.Dataset):
    """dtype, shape, then the bytes (their count first), read in slabs of the first axis."""
    _field(h, b"t", f"{d.dtype.str}{d.shape}".encode())
    h.update(b"d" + (d.dtype.itemsize * int(np.prod(d.shape, dtype=np.int64))).to_bytes(8, "little"))
    if d.ndim == 0:
        h.update(np.ascontiguousarray(d[()]))
        return
    row = max(1, d.dtype.itemsize * int(np.prod(d.shape[1:], dtype=np.int64)))
    step = max(1, BLOCK_BYTES // row)
    for i in range(0, d.shape[0], step):
        h.update(np.ascontiguousarray(d[i:i + step]))
