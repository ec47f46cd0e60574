"""The FE body file (HDF5, schema in docs/fe-format.md) and the ParaView view of the mesh.

Written atomically (temporary file, then rename) with a content checksum
(contracts/checksum.py); read back with format, version, checksum, shape and finiteness checks
and cheap physics checks (sparse products only: the files reach millions of DOFs). No pickle.
"""
from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import scipy.sparse as sp

from contracts.cache import cached, mesh_vtu_beside
from contracts.checksum import FileKind, checksum_of, read_checked, stamp, unusable
from contracts.files import atomic_path
from contracts.hashing import FE_FORMAT_VERSION
from contracts.isotropic import lame
from contracts.p2_tetrahedron import DOLFINX_TO_VTK_TET10

from .body_model import FEBody
from .csr import asymmetry, canonical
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


def _element_statement(body: FEBody) -> str:
    """The `element` attribute: a meshed body's Lagrange tetrahedra, or an import's own elements."""
    if body.elements:
        return (f"imported {', '.join(sorted(body.elements))} (in /elements; /cells: P{body.order} tetrahedra "
                "that draw them and locate points)")
    return f"Lagrange P{body.order} tetrahedron (isoparametric)"


def write_fe_body(path, body: FEBody) -> Path:
    """Write `body` to `path` atomically; returns the path."""
    path = Path(path)
    mp = body.mass_properties()
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs.update({"format": FORMAT_NAME, "version": FE_FORMAT_VERSION, "body": body.name,
                            "input_hash": body.input_hash, "units": "SI (m, kg, s, N, Pa)",
                            "element": _element_statement(body),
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
            ge = f.create_group("elements")
            for name, cells in body.elements.items():
                ge.create_dataset(name, data=cells)
            f.attrs["elastic"] = json.dumps(body.elastic)
            f.attrs["stress_note"] = body.stress_note
            f.create_dataset("held_nodes", data=np.asarray(body.held_nodes, dtype=np.int64))
            gi = f.create_group("interfaces")
            for name, itf in body.interfaces.items():
                d = gi.create_group(name)
                d.create_dataset("nodes", data=itf.nodes)
                d.attrs.update({"center": itf.center, "coupling": itf.coupling})
            stamp(f)
    return path


def stored_input_hash(path) -> str | None:
    """The input hash of an FE body file, read without loading the model (None if unreadable)."""
    try:
        with h5py.File(path, "r") as f:
            return str(f.attrs["input_hash"]) if f.attrs.get("format") == FORMAT_NAME else None
    except (OSError, KeyError):
        return None


FE_FILE = FileKind("FE file", "an FE body file (.fe.h5)", FORMAT_NAME, FE_FORMAT_VERSION, "body",
                   "ffrf preprocess <scene> --body {name} -o {path}")


def read_fe_body(path) -> FEBody:
    """Read and check an FE body file: format and version, content against its checksum
    (contracts/checksum.py read_checked), shapes and finiteness, and physics_problem. Every
    refusal is one line naming the file, what is wrong and how to rebuild it (UnusableFile)."""
    body, stored_mass = read_checked(path, FE_FILE, _read)
    problem = _shape_problem(body) or physics_problem(body, stored_mass)
    if problem:
        raise unusable(FE_FILE, Path(path), f"it is inconsistent: {problem}", body.name)
    return body


def stored_checksum(path) -> str | None:
    """The content checksum stored in an FE body file (None if unreadable): what read_fe_stiffness
    compares to know the file is still the one read before."""
    try:
        with h5py.File(path, "r") as f:
            return checksum_of(f)
    except OSError:
        return None


def read_fe_stiffness(path, checksum: str) -> sp.csr_matrix:
    """K of an FE body file read (and checked) before by read_fe_body, read again alone: the
    reduce stage lets go of K while its factorisation needs the memory. `checksum`: the file's
    stored checksum then; a file changed since is refused (UnusableFile) instead of mixed in."""
    path = Path(path)
    try:
        with h5py.File(path, "r") as f:
            if checksum is not None and checksum_of(f) == checksum:
                return _read_csr(f["K"])
            name = f.attrs.get("body")
    except (OSError, KeyError) as e:
        raise unusable(FE_FILE, path, f"it could not be read again for its K ({type(e).__name__})") from None
    raise unusable(FE_FILE, path, "it changed while it was being reduced", name)


def _read(f) -> tuple:
    """(FEBody, the stored total mass) of an open FE file."""
    cells = f["cells"][...]
    interfaces = {name: Interface(name, g["nodes"][...], np.asarray(g.attrs["center"]), str(g.attrs["coupling"]))
                  for name, g in f["interfaces"].items()}
    mp = f["mass_properties"]
    body = FEBody(name=str(f.attrs["body"]), order=1 if cells.shape[1] == 4 else 2, nodes=f["nodes"][...],
                  cells=cells, cell_regions=f["cell_regions"][...],
                  regions=json.loads(f.attrs["regions"]), materials=json.loads(f.attrs["materials"]),
                  M_s=_read_csr(f["M_s"]), K=_read_csr(f["K"]), interfaces=interfaces,
                  volume=float(mp.attrs["volume"]),
                  cad_volume=None if np.isnan(mp.attrs["cad_volume"]) else float(mp.attrs["cad_volume"]),
                  quality=json.loads(f.attrs["quality"]), input_hash=str(f.attrs["input_hash"]),
                  elements={name: d[...] for name, d in f["elements"].items()}, elastic=json.loads(f.attrs["elastic"]),
                  stress_note=str(f.attrs["stress_note"]),
                  held_nodes=f["held_nodes"][...] if "held_nodes" in f else np.zeros(0, dtype=np.int64))
    return body, float(mp.attrs["mass"])


def _shape_problem(body: FEBody) -> str | None:
    n = body.nodes.shape[0] if body.nodes.ndim == 2 else -1
    cells = body.cells
    checks = [(body.nodes.shape == (n, 3), "nodes shape"), (body.M_s.shape == (n, n), "M_s shape"),
              (body.K.shape == (3 * n, 3 * n), "K shape"), (cells.ndim == 2 and cells.shape[1] in (4, 10), "cells shape"),
              (cells.size == 0 or (cells.min() >= 0 and cells.max() < n), "cell node indices"),
              (all(c.ndim == 2 and c.shape[1] in (4, 10, 8, 20) and (c.size == 0 or (c.min() >= 0 and c.max() < n))
                   for c in body.elements.values()), "element node indices"),
              (body.held_nodes.ndim == 1 and (body.held_nodes.size == 0 or (bool(body.elements) and n > body.held_nodes.max()
                                                                           and body.held_nodes.min() >= 0)),
               "held node indices"),
              (np.isfinite(body.nodes).all() and np.isfinite(body.M_s.data).all() and np.isfinite(body.K.data).all(),
               "finite values")]
    return next((f"bad {what}" for ok, what in checks if not ok), None)


# Tolerances of the physics checks, from floating point: assembled K and M_s are symmetric and K
# annihilates rigid motions to a few ulps of their largest entries (measured: < 1e-15), and the
# energy of a uniform strain is (λ + 2μ) V to ~1e-14 on P1, P2 and curved P2 meshes.
SYMMETRY_RTOL = 1e-9              # max |A − Aᵀ| / max |A|
RIGID_RTOL = 1e-9                 # max |K r| / (max |K| max |r|) for a rigid motion r
MASS_RTOL = 1e-9                  # 1ᵀ M_s 1 against the stored mass (another order of summation)
MATERIAL_RTOL = 1e-6              # K and M_s against one material's (λ + 2μ) V and ρ V (quadrature)


def sparse_asymmetry(A: sp.spmatrix) -> float:
    """max |A − Aᵀ| relative to max |A|, entrywise on the stored entries without forming Aᵀ
    (preprocess/csr.py)."""
    A = canonical(A)
    top = largest_entry(A)
    return float(asymmetry(A) / top) if top else 0.0


def largest_entry(A: sp.spmatrix) -> float:
    """max |A| over the stored entries, without a |A| temporary (1.3 s of page faults for K at
    1e6 DOFs)."""
    return float(max(A.data.max(initial=0.0), -A.data.min(initial=0.0)))


def rigid_motions(X: np.ndarray) -> np.ndarray:
    """(3n, 6): the translations along x, y, z and the rotations e_k × x about the centroid,
    interleaved dofs."""
    X = X - X.mean(axis=0)
    n = len(X)
    R = np.zeros((n, 3, 6))
    R[:, [0, 1, 2], [0, 1, 2]] = 1.0
    for k in range(3):
        i, j = (k + 1) % 3, (k + 2) % 3                 # e_k × x = x_i e_j − x_j e_i
        R[:, j, 3 + k], R[:, i, 3 + k] = X[:, i], -X[:, j]
    return R.reshape(3 * n, 6)


VOIGT_PAIRS = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))     # engineering strains, ffrf's Voigt order


def strain_states(X: np.ndarray) -> np.ndarray:
    """(3n, 6): u = ε_v (x − x̄) of the six unit engineering strains (a shear γ_ab = 1 as
    u_a = x_b / 2, u_b = x_a / 2), which P1 and P2 elements represent exactly: the energy
    uᵀ K u of the first (ε_xx = 1) is ∫ (λ + 2μ) dV."""
    x = X - X.mean(axis=0)
    U = np.zeros((len(X), 3, 6))
    for v, (a, b) in enumerate(VOIGT_PAIRS):
        if a == b:
            U[:, a, v] = x[:, a]
        else:
            U[:, a, v], U[:, b, v] = 0.5 * x[:, b], 0.5 * x[:, a]
    return U.reshape(-1, 6)


def _rows_off_the_held(body: FEBody) -> np.ndarray | None:
    """The DOFs of nodes that share no element with a held node (a mask), where K is the whole
    model's; None for a body without held nodes."""
    if not len(body.held_nodes):
        return None
    near = np.zeros(len(body.nodes), dtype=bool)
    for cells in body.elements.values():
        near[cells[np.isin(cells, body.held_nodes).any(axis=1)].ravel()] = True
    return np.repeat(~near, 3)


def physics_problem(body: FEBody, stored_mass: float) -> str | None:
    """What is physically wrong with an FE model, None if nothing: K or M_s not symmetric, a
    non-positive mass diagonal, a total mass 1ᵀ M_s 1 other than the stored one, rigid motions
    that K does not leave free of force (with held nodes: on the rows that share no element with
    them, and none of K in theirs), and with one material a uniform strain's energy other
    than (λ + 2μ) V or a mass other than ρ V (V the stored meshed volume)."""
    K, M_s = body.K, body.M_s
    for name, A in (("K", K), ("M_s", M_s)):
        a = sparse_asymmetry(A)
        if a > SYMMETRY_RTOL:
            return f"{name} asymmetry {a:.3g} of its largest entry, allowed: symmetric to {SYMMETRY_RTOL:g}"
    if M_s.shape[0] and M_s.diagonal().min() <= 0:
        return f"M_s diagonal entry {M_s.diagonal().min():.6g}, allowed: > 0"
    mass = float(M_s.sum())
    if not abs(mass - stored_mass) <= MASS_RTOL * abs(mass) or mass <= 0:
        return f"total mass 1ᵀ M_s 1 = {mass:.9g} kg, allowed: the stored mass {stored_mass:.9g} kg, > 0"
    R = rigid_motions(body.nodes)
    top = largest_entry(K)
    rows = _rows_off_the_held(body)
    if rows is not None and K[(3 * body.held_nodes[:, None] + np.arange(3)).ravel()].count_nonzero():
        return "K has entries in the rows of its held nodes, allowed: none (an export without them)"
    KR = K @ R if rows is None else (K @ R)[rows]
    resid = np.abs(KR).max(axis=0, initial=0.0) / (max(top, np.finfo(float).tiny) * np.abs(R).max(axis=0))
    if resid.max() > RIGID_RTOL:
        return (f"K applies force {resid.max():.3g} (of max |K| max |r|) to a rigid motion, "
                f"allowed: <= {RIGID_RTOL:g}")
    materials = list(body.materials.values())
    if materials and all(m == materials[0] for m in materials):
        mat = materials[0]
        lam, mu = lame(mat["E"], mat["nu"])
        u = strain_states(body.nodes)[:, 0]
        for what, got, want in (("strain energy of a uniform unit strain", float(u @ (K @ u)), (lam + 2 * mu) * body.volume),
                                ("total mass", mass, mat["rho"] * body.volume)):
            if not abs(got - want) <= MATERIAL_RTOL * abs(want):
                return f"{what} {got:.9g}, allowed: {want:.9g} from the material and the volume"
    return None


def cached_fe_body(path, want: str, progress=None) -> FEBody | None:
    """The FE model cached at `path` when it is `want`'s (contracts.cache.cached), with its ParaView
    mesh written again beside it where that is missing (a run stopped between the two files)."""
    fe = cached(path, want, read_fe_body, progress)
    vtu = mesh_vtu_beside(path)
    if fe is not None and not vtu.exists():
        write_mesh_vtu(vtu, fe)
        if progress is not None:
            progress.say(f"wrote the missing {vtu}")
    return fe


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
