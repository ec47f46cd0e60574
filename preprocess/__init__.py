"""preprocess: geometry (primitive, STEP/IGES/BREP, .msh) -> gmsh mesh -> dolfinx FE body model.

    from contracts.scene import load_scene
    from preprocess import preprocess_body
    summary = preprocess_body(load_scene("scenes/flexible_pendulum.toml"), "rod")   # -> build/rod-<hash>.fe.h5

`build_body_model` returns the in-memory `FEBody` (M_s, K, nodes, cells, interfaces); the
shape integrals and mass properties follow from it (`shape_integrals`, `mass_properties`).
"""
import importlib

# Lazy (PEP 562): `import preprocess.beam` and the pure modules must not load dolfinx.
_API = {"FEBody": "body_model", "build_body_model": "body_model", "read_fe_body": "fe_file",
        "write_fe_body": "fe_file", "write_mesh_vtu": "fe_file", "preprocess_body": "run"}
__all__ = list(_API)


def __getattr__(name):
    if name in _API:
        return getattr(importlib.import_module(f".{_API[name]}", __name__), name)
    raise AttributeError(f"module 'preprocess' has no attribute {name!r}")
