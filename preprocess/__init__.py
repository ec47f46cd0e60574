"""preprocess: geometry (primitive, STEP/IGES/BREP, .msh) -> gmsh mesh -> dolfinx FE body model.

    from contracts.scene import load_scene
    from preprocess import preprocess_body
    summary = preprocess_body(load_scene("scenes/flexible_pendulum.toml"), "rod")   # -> build/rod-<hash>.fe.h5

`build_body_model` returns the in-memory `FEBody` (M_s, K, nodes, cells, interfaces, per-cell
Lamé parameters `cell_lame`); the shape integrals and mass properties follow from it
(`shape_integrals`, `FEBody.mass_properties`). The FE operators beyond M and K, for the reduce
stage: `GeometricStiffness` (K_G of a stress state, dolfinx) and `nodal_stress_sums`
(nodal displacements -> nodal stresses summed over the cells, numba, Voigt order `VOIGT`); for imported
bodies `elements` (the solid elements, one module each) and `element_integrals` (their K, K_G).
"""
import importlib

# Lazy (PEP 562): `import preprocess.beam` and the pure modules must not load dolfinx.
_API = {"FEBody": "body_model", "build_body_model": "body_model", "read_fe_body": "fe_file",
        "write_fe_body": "fe_file", "write_mesh_vtu": "fe_file", "cached_fe_body": "fe_file", "stored_input_hash": "fe_file",
        "stored_checksum": "fe_file", "read_fe_stiffness": "fe_file",
        "preprocess_body": "run", "GeometricStiffness": "fe_operators",
        "nodal_stress_sums": "stress_operator", "VOIGT": "stress_operator"}
__all__ = list(_API)


def __getattr__(name):
    if name in _API:
        return getattr(importlib.import_module(f".{_API[name]}", __name__), name)
    raise AttributeError(f"module 'preprocess' has no attribute {name!r}")
