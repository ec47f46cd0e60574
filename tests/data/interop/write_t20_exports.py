"""Writes the CalculiX and Nastran exports of meshes/t20_data.step in this folder (README.md,
"CalculiX" and "Nastran"): run once from the repository's root,

    PYTHONPATH=. .venv/bin/python tests/data/interop/write_t20_exports.py

1. ffrf meshes the part (gmsh, linear tetrahedra, size SIZE, steel) and writes its deck
   (ffrf/export/inp.py's deck_text: nodes, C3D4 elements, the material, *NSET TOP of the nodes
   on the face y = 0.1885 m); the STEP's one volume, "Rhino Product", is named T20 (a deck's
   names have no blanks). Node coordinates are rounded to whole nanometres (at most 10
   significant digits), so that the Nastran deck's GRIDs (large field: 11 digits) are the
   CalculiX deck's nodes exactly, and K is the elements' K of both decks' coordinates.
2. CalculiX runs `ccx -i t20C3D4` (the deck with `*FREQUENCY, SOLVER=MATRIXSTORAGE`: it writes
   t20C3D4.sti, .mas, .dof and stops) and `ccx -i t20C3D4_clamped` (the same model data,
   `*BOUNDARY` TOP, 1, 3 and a `*FREQUENCY` step of 10 modes: the part clamped at its end face,
   its eigenvalues in t20C3D4_clamped.dat). Clamped, not free–free: CalculiX 2.20's free–free
   eigenvalues of this deck are up to 1e-5 off a dense solve of its own matrices and move with
   the number of modes asked for (its shift-invert factorises the singular K at zero shift);
   the clamped ones do not move.
3. pyNastran writes t20C3D4.bdf: the deck's nodes as GRIDs, its C3D4 as CTETRAs (the same
   corner order), MAT1 / PSOLID of the material, and CalculiX's .sti / .mas as symmetric DMIG
   matrices KAAX / MAAX (upper triangles, large field, double precision); and t20C3D4.op4: the
   same two matrices (KAA, MAA, 3 rows per GRID in ascending ID, as ASCII OP4, 17 digits).

Only the files named above are kept; ccx's other outputs (.frd, .sta, .cvg, .12d, and the
matrix job's empty .dat) are removed.
"""
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from mpi4py import MPI

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
SIZE = 0.006                                   # m: gmsh's mesh size for the P1 mesh
E, NU, RHO = 2.1e11, 0.3, 7850.0               # steel (SI)
TOP = 0.1885                                   # m: the part's flat end face, y = TOP
JOB = "t20C3D4"


def deck():
    from contracts.progress import Progress
    from contracts.scene import scene_from_dict
    from ffrf.export.inp import deck_text
    from reduce.run import fe_model
    body = {"name": "t20", "type": "flexible", "geometry": {"step": str(ROOT / "meshes" / "t20_data.step")},
            "material": {"E": E, "nu": NU, "rho": RHO}, "mesh": {"size": SIZE, "order": 1},
            "interfaces": {"top": {"center": [0.0, TOP, 0.0],
                                   "select": {"plane": {"point": [0.0, TOP, 0.0], "normal": [0.0, 1.0, 0.0]}}}}}
    scene = scene_from_dict({"bodies": [body]}, base_dir=ROOT)
    with tempfile.TemporaryDirectory() as build:
        fe = fe_model(scene, "t20", Path(build), MPI.COMM_WORLD, Progress(enabled=False))
    (region, tag), = fe.regions.items()
    note = f"meshes/t20_data.step, gmsh mesh size {SIZE} m, Lagrange P1; region '{region}' named T20"
    nodes = np.round(fe.nodes, 9)              # whole nanometres: 10 digits, which Nastran's large field holds
    return deck_text("t20", nodes, fe.cells, fe.cell_regions, {"T20": tag}, {"T20": fe.materials[region]},
                     {"top": fe.interfaces["top"].nodes}, note)


def ccx(job: str, text: str):
    (HERE / f"{job}.inp").write_text(text)
    p = subprocess.run(["ccx", "-i", job], cwd=HERE, capture_output=True, text=True, timeout=600)
    if p.returncode != 0 or "Job finished" not in p.stdout:
        raise SystemExit(p.stdout[-2000:] + p.stderr)
    for ext in (".frd", ".sta", ".cvg", ".12d") + ((".dat",) if job == JOB else ()):   # JOB's .dat is empty
        (HERE / f"{job}{ext}").unlink(missing_ok=True)


def calculix_matrices():
    """K and M (full, symmetric) and the (node, direction) of each row, read from the .sti,
    .mas and .dof files with numpy alone."""
    dof = np.array([ln.split(".") for ln in (HERE / f"{JOB}.dof").read_text().split()], dtype=np.int64)
    n = len(dof)
    out = []
    for ext in (".sti", ".mas"):
        t = np.loadtxt(HERE / f"{JOB}{ext}")
        r, c, v = t[:, 0].astype(int) - 1, t[:, 1].astype(int) - 1, t[:, 2]
        upper = sp.coo_matrix((v, (r, c)), shape=(n, n)).tocsr()
        out.append(upper + sp.triu(upper, 1).T)
    return out[0].tocsr(), out[1].tocsr(), dof


def nastran(text: str):
    from pyNastran.bdf.bdf import BDF
    from pyNastran.op4.op4 import OP4
    from preprocess.fe_import.inp import parse_deck
    d = parse_deck(text, "deck")
    K, M, dof = calculix_matrices()
    model = BDF(debug=None)
    for label, x in zip(d.labels, d.coords):
        model.add_grid(int(label), list(map(float, x)))
    model.add_mat1(1, E, None, NU, rho=RHO)
    model.add_psolid(1, 1)
    for eid, cell in enumerate(d.elements["C3D4"], start=1):
        model.add_ctetra(eid, 1, [int(n) for n in cell])
    for name, A in (("KAAX", sp.triu(K).tocoo()), ("MAAX", sp.triu(M).tocoo())):
        A.eliminate_zeros()
        model.add_dmig(name, 6, 2, 2, 0, 0, GCj=[[int(g), int(c)] for g, c in dof[A.col]],
                       GCi=[[int(g), int(c)] for g, c in dof[A.row]], Real=list(map(float, A.data)))
    model.write_bdf(str(HERE / f"{JOB}.bdf"), size=16, is_double=True)
    # OP4 rows: GRIDs in ascending ID, x, y, z within a GRID
    key = (dof[:, 0] - 1) * 3 + dof[:, 1] - 1
    assert np.array_equal(np.sort(d.labels), np.arange(1, len(d.labels) + 1)) and len(key) == 3 * len(d.labels)
    P = sp.csr_matrix((np.ones(len(key)), (key, np.arange(len(key)))), shape=(len(key), len(key)))
    mats = {"KAA": (6, (P @ K @ P.T).tocoo()), "MAA": (6, (P @ M @ P.T).tocoo())}
    OP4(debug=False).write_op4(str(HERE / f"{JOB}.op4"), mats, is_binary=False, precision="double")


if __name__ == "__main__":
    if shutil.which("ccx") is None:
        raise SystemExit("CalculiX (ccx) is not installed")
    model = deck()
    ccx(JOB, model + "*STEP\n*FREQUENCY, SOLVER=MATRIXSTORAGE\n*END STEP\n")
    ccx(f"{JOB}_clamped", model + "*BOUNDARY\nTOP, 1, 3\n*STEP\n*FREQUENCY\n10\n*END STEP\n")
    nastran(model)
    for f in sorted(HERE.glob(f"{JOB}*")):
        print(f"{f.stat().st_size:>9}  {f.name}")
