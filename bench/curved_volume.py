"""Meshed volume against the CAD volume under refinement, P1 and P2, on the parts in meshes/,
with the inverted P2 cells (det J <= 0 at an assembly quadrature point) before and after gmsh's
high-order optimisation, and the meshing times.

    PYTHONPATH=. python bench/curved_volume.py [part ...]      (parts: t20 crankshaft)

The volume is the quadrature of |det J| (dolfinx's integral scaling) with the degree-3 rule,
exact for the cubic det J of a P2 map. Each run meshes in a fresh gmsh session, in this process.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import basix
import numpy as np

from preprocess import curved_cells, geometry, meshing
from preprocess.gmsh_api import gmsh

PARTS = Path(__file__).resolve().parent.parent / "meshes"
# name -> (file, mesh sizes in m, each half the previous)
CASES = {
    "t20": (PARTS / "t20_data.step", (0.004, 0.002, 0.001)),
    "crankshaft": (PARTS / "Kurbelwelle.stp", (0.002, 0.001, 0.0005)),
}


def meshed_volume(x: np.ndarray) -> float:
    xi, w = basix.make_quadrature(basix.CellType.tetrahedron, 3)
    return float((np.abs(curved_cells.jacobian_determinants(x, xi)) @ w).sum())


def run(step: Path, size: float, order: int) -> dict:
    gmsh.initialize(readConfigFiles=False)
    gmsh.option.setNumber("General.Terminal", 0)
    try:
        info = geometry.build_geometry({"step": str(step)}, Path, "bench")
        t0 = time.perf_counter()
        meshing.generate(size, 1, "delaunay")
        if order == 2:
            meshing.set_order(2)
        t_mesh = time.perf_counter() - t0
        x = meshing.tetra_nodes()
        out = {"cad": info.cad_volume, "tets": len(x), "mesh_s": t_mesh}
        if order == 2:
            out["inverted_before"] = int(curved_cells.inverted(x).sum())
            out["volume_before"] = meshed_volume(x)
            t0 = time.perf_counter()
            meshing.optimise_high_order()
            out["optimise_s"] = time.perf_counter() - t0
            x = meshing.tetra_nodes()
            out["inverted_after"] = int(curved_cells.inverted(x).sum())
        out["volume"] = meshed_volume(x)
        out["min_quality"] = float(meshing.tet_quality(x[:, :4]).min())
        return out
    finally:
        gmsh.finalize()


def main(names):
    print("| part | size (mm) | tets | P1 error | P2 error before / after HO optimisation | "
          "P2 inverted before / after | mesh P1 / P2 (s) | HO optimise (s) | min quality |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in names:
        step, sizes = CASES[name]
        for h in sizes:
            r1, r2 = run(step, h, 1), run(step, h, 2)
            e1, e2b, e2 = (v / r2["cad"] - 1 for v in (r1["volume"], r2["volume_before"], r2["volume"]))
            print(f"| {name} | {h * 1e3:g} | {r2['tets']} | {e1:+.3e} | {e2b:+.3e} / {e2:+.3e} | "
                  f"{r2['inverted_before']} / {r2['inverted_after']} | {r1['mesh_s']:.2f} / {r2['mesh_s']:.2f} | "
                  f"{r2['optimise_s']:.2f} | {r2['min_quality']:.3g} |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:] or list(CASES))
