"""The FE body file (HDF5, schema in docs/fe-format.md) and the ParaView view of the mesh.

Written atomically (temporary file, then rename); read back with format, version, shape and
finiteness checks. No pickle.
"""
from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import scipy.sparse as sp

from contracts.errors import InputError
from contracts.files import atomic_path
from contracts.hashing import FE_FORMAT_VERSION
from contracts.p2_tetrahedron import DOLFINX_TO_VTK_TET10

from .body_model import FEBody
from .interfaces import Interface

FORMAT_NAME = "ffrf-fe-body"


def _write_csr(group, A: sp.csr_matrix):
    A = A.tocsr()
    group.attrs["shape"] = A.shape
    # indices as scipy holds them (int32 below 2**31 entries): no widening copy, a smaller file
    group.create_dataset("indptr", data=A.indptr)
    group.create_dataset("indices", data=A.indices)
    group.create_dataset("data", data=A.data)


def _read_csr(group) -> sp.csr_matrix:
    shape = tuple(int(s) for s in group.attrs["shape"])
    return sp.csr_matrix((group["data"][...], group["indices"][...], group["indptr"][...]), shape=shape)


def write_fe_body(path, body: FEBody) -> Path:
    """Write `body` to `path` atomically; returns the path."""
    path = Path(path)
    mp = body.mass_properties()
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs.update({"format": FORMAT_NAME, "version": FE_FORMAT_VERSION, "body": body.name,
                            "input_hash": body.input_hash, "units": "SI (m, kg, s, N, Pa)",
                            "element": f"Lagrange P{body.order} tetrahedron (isoparametric)",
                            "dof_layout": "dof 3*i+k is displacement component k (x, y, z) of node i"})
            f.create_dataset("nodes", data=body.nodes)
            cells = f.create_dataset("cells", data=body.cells)
            cells.attrs["node_order"] = "dolfinx"
            f.create_dataset("cell_regions", data=body.cell_regions)
            f.attrs["regions"] = json.dumps(body.regions)
            f.attrs["materials"] = json.dumps(body.materials)
            _write_csr(f.create_group("M_s"), body.M_s)
            _write_csr(f.create_group("K"), body.K)
            g = f.create_group("mass_properties")
            g.attrs.update({"mass": mp["mass"], "volume": body.volume,
                            "cad_volume": np.nan if body.cad_volume is None else body.cad_volume})
            g.create_dataset("center_of_mass", data=mp["center_of_mass"])
            g.create_dataset("inertia", data=mp["inertia"])
            f.create_dataset("nodal_masses", data=body.nodal_masses)
            f.attrs["quality"] = json.dumps(body.quality)
            gi = f.create_group("interfaces")
            for name, itf in body.interfaces.items():
                d = gi.create_group(name)
                d.create_dataset("nodes", data=itf.nodes)
                d.attrs.update({"center": itf.center, "coupling": itf.coupling})
    return path


def stored_input_hash(path) -> str | None:
    """The input hash of an FE body file, read without loading the model (None if unreadable)."""
    try:
        with h5py.File(path, "r") as f:
            return str(f.attrs["input_hash"]) if f.attrs.get("format") == FORMAT_NAME else None
    except (OSError, KeyError):
        return None


def read_fe_body(path) -> FEBody:
    """Read and check an FE body file."""
    path = Path(path)
    try:
        f = h5py.File(path, "r")
    except (OSError, FileNotFoundError) as e:
        raise InputError("FE file", str(path), f"cannot be opened as HDF5 ({e})") from None
    with f:
        fmt, version = f.attrs.get("format"), f.attrs.get("version")
        if fmt != FORMAT_NAME:
            raise InputError("FE file format", fmt, f"allowed: '{FORMAT_NAME}' ({path})")
        if version is None or int(version) > FE_FORMAT_VERSION:
            raise InputError("FE file version", version, f"allowed: <= {FE_FORMAT_VERSION} ({path})")
        try:
            nodes = f["nodes"][...]
            cells = f["cells"][...]
            M_s, K = _read_csr(f["M_s"]), _read_csr(f["K"])
            n = nodes.shape[0]
            interfaces = {name: Interface(name, g["nodes"][...], np.asarray(g.attrs["center"]),
                                          str(g.attrs["coupling"])) for name, g in f["interfaces"].items()}
            mp = f["mass_properties"]
            body = FEBody(name=str(f.attrs["body"]), order=1 if cells.shape[1] == 4 else 2, nodes=nodes,
                          cells=cells, cell_regions=f["cell_regions"][...],
                          regions=json.loads(f.attrs["regions"]), materials=json.loads(f.attrs["materials"]),
                          M_s=M_s, K=K, interfaces=interfaces, volume=float(mp.attrs["volume"]),
                          cad_volume=None if np.isnan(mp.attrs["cad_volume"]) else float(mp.attrs["cad_volume"]),
                          quality=json.loads(f.attrs["quality"]), input_hash=str(f.attrs["input_hash"]))
        except (KeyError, ValueError, TypeError) as e:
            raise InputError("FE file", str(path), f"is truncated or corrupt ({e})") from None
    checks = [(nodes.shape == (n, 3), "nodes shape"), (M_s.shape == (n, n), "M_s shape"),
              (K.shape == (3 * n, 3 * n), "K shape"), (cells.shape[1] in (4, 10), "cells shape"),
              (cells.size == 0 or (cells.min() >= 0 and cells.max() < n), "cell node indices"),
              (np.isfinite(nodes).all() and np.isfinite(M_s.data).all() and np.isfinite(K.data).all(),
               "finite values")]
    for ok, what in checks:
        if not ok:
            raise InputError("FE file", str(path), f"is corrupt: bad {what}")
    return body


def write_mesh_vtu(path, body: FEBody) -> Path:
    """The mesh for ParaView (VTU), with region tags per cell, nodal masses and interface marks."""
    import meshio

    path = Path(path)
    kind, cells = ("tetra10", body.cells[:, DOLFINX_TO_VTK_TET10]) if body.order == 2 else ("tetra", body.cells)
    point_data = {"nodal_mass": body.nodal_masses}
    for name, itf in body.interfaces.items():
        mark = np.zeros(len(body.nodes))
        mark[itf.nodes] = 1.0
        point_data[f"interface_{name}"] = mark
    m = meshio.Mesh(body.nodes, [(kind, cells)], point_data=point_data,
                    cell_data={"region": [body.cell_regions.astype(np.int32)]})
    with atomic_path(path) as tmp:
        meshio.write(tmp, m, file_format="vtu", compression=None)   # uncompressed: zlib is slow on large meshes
    return path
