"""The beam route's reduction: beam FE model (preprocess.beam) -> ROM (numpy/scipy, no SLEPc).

    from reduce.beam import reduce_beam
    summary = reduce_beam(scene, "rod")          # -> build/rod-<hash>.rom.h5

Modules: reference_conditions.py (B2, rigid motions, seed eq. 17–19) -> modes.py (eq. 18–19) ->
invariants.py, geometric_stiffness.py -> rom.py (the ROM and its summary).
"""
from .rom import build_beam_rom, reduce_beam

__all__ = ["build_beam_rom", "reduce_beam"]
