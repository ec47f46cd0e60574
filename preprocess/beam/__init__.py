"""The beam route's preprocess: centreline + section -> beam FE model (numpy/scipy, no mesh).

    from preprocess.beam import build_beam_model
    model = build_beam_model(scene, "rod")      # BeamModel: K, M, S̄, S_kl, q0, interfaces, ...

`BeamModel` is what reduce/beam reads (docs/beam-route.md "Between the stages"): the assembled
matrices and shape integrals, and the per-point and per-element data the ROM is built from.
Modules: section.py (A, I, J) -> element.py (one element, seed eq. 1–11) -> model.py (eq. 12–17).
"""
from .model import BeamInterface, BeamModel, build_beam_model, sample_strains

__all__ = ["BeamInterface", "BeamModel", "build_beam_model", "sample_strains"]
