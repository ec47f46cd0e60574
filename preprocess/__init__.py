"""preprocess: geometry (primitive, STEP/IGES/BREP, .msh) -> gmsh mesh -> dolfinx FE body model.

    from ffrf.scene import load_scene
    from preprocess import preprocess_body
    summary = preprocess_body(load_scene("scenes/flexible_pendulum.toml"), "rod", "build/rod.fe.h5")

`build_body_model` returns the in-memory `FEBody` (M_s, K, nodes, cells, interfaces); the
shape integrals and mass properties follow from it (`shape_integrals`, `mass_properties`).
"""
from .body_model import FEBody, build_body_model
from .fe_file import read_fe_body, write_fe_body, write_mesh_vtu
from .run import preprocess_body

__all__ = ["FEBody", "build_body_model", "read_fe_body", "write_fe_body",
           "write_mesh_vtu", "preprocess_body"]
