"""Content checksums of the FE and ROM files (HDF5): a file changed after it was written
(flipped bytes on disk, an edited dataset) no longer matches the checksum stored in it.

SHA-256 over every group, dataset and attribute in the order a reader sees them (each group's
own iteration order: by name, or by creation where the group tracks it; attributes by name):
each dataset's name, dtype, shape and bytes, each attribute's name and value. Stored as the
root attribute CHECKSUM_ATTR, which is itself left out. numpy and h5py only.
"""
from __future__ import annotations

import hashlib

import h5py
import numpy as np

CHECKSUM_ATTR = "content_sha256"
BLOCK_BYTES = 1 << 26               # datasets are hashed in slabs of about this size: bounded memory


def content_checksum(f: h5py.Group) -> str:
    """The hex SHA-256 of the content of an open file (or group)."""
    h = hashlib.sha256()
    _group(h, f)
    return h.hexdigest()


def stamp(f: h5py.File):
    """Store the checksum of a file just written (open for writing)."""
    f.flush()
    f.attrs[CHECKSUM_ATTR] = content_checksum(f)


def checksum_problem(f: h5py.File) -> str | None:
    """What is wrong with an open file's stored checksum, None when it matches its content."""
    stored = f.attrs.get(CHECKSUM_ATTR)
    if stored is None:
        return f"it has no content checksum ({CHECKSUM_ATTR})"
    stored = stored.decode(errors="replace") if isinstance(stored, bytes) else str(stored)
    if stored != content_checksum(f):
        return "its content does not match its checksum (the file changed after it was written)"
    return None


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
