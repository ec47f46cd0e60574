"""The solver's inner loop as compiled kernels on flat arrays, by layer: core (the packed model,
compiling), algebra, bodies, markers, joints, loads, stiffening, pattern (the sparsity by bodies),
band (the banded LU), system, step, warm_up.

The Python classes (FlexibleBody, Marker, Joint, the loads, System, PlanarSystem) hold a
scene's data and pack it once into two flat arrays (I, F) (`pack`); everything evaluated per
step is a kernel here, 3-D and planar variants side by side. Compiled by numba
(`@njit(cache=True)`) when it is importable; else the same source runs as Python with numpy
(same results, slower).

One compile unit for numba's cache: a cached kernel holds the machine code of every kernel it
calls, but numba checks only the file that defines it, so an edit to algebra.py would leave
step.py's cached `run` stale. The cache therefore lives in a folder named by the hash of all
these sources (CACHE_KEY): any edit here starts a new one, and the previous ones are removed.
"""
from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

from contracts.process import quiet_numba

quiet_numba()                              # before numba's first import, below

_HERE = Path(__file__).resolve().parent
CACHE_KEY = hashlib.sha256(b"".join(p.name.encode() + p.read_bytes() for p in sorted(_HERE.glob("*.py")))).hexdigest()[:16]


def _cache_folder():
    """Point numba's cache for the kernels defined below at a folder of CACHE_KEY (inside
    NUMBA_CACHE_DIR when that is set); returns a function that restores numba's setting."""
    try:
        from numba.core import config
    except ImportError:
        return lambda: None
    saved = config.CACHE_DIR
    parent = Path(saved) if saved else _HERE / "__pycache__"
    config.CACHE_DIR = str(parent / f"kernels-{CACHE_KEY}")
    if not saved:                          # our own folder: earlier versions' caches go
        for old in parent.glob("kernels-*"):
            if old.name != f"kernels-{CACHE_KEY}":
                shutil.rmtree(old, ignore_errors=True)

    def restore():
        config.CACHE_DIR = saved
    return restore


_restore = _cache_folder()
try:
    from .core import COMPILED, Model, pack, pack_body, pack_marker                     # noqa: E402
    from .algebra import G_bar, cross, rot2, rotation_matrix                             # noqa: E402
    from .bodies import body2_terms, body3_terms, body3_velocity_tangent                 # noqa: E402
    from .markers import marker_position                                                  # noqa: E402
    from .loads import FORCE, SPRING, TORQUE                                              # noqa: E402
    from .stiffening import load_factors                                                  # noqa: E402
    from .system import OFF, ON, PLANAR, SPATIAL, WITH_SPRINGS, frame_history, marker_history, switches  # noqa: E402
    from .step import EVALUATE, STEPS, evaluate, evaluate_args, ga_steps, history, run            # noqa: E402
    from .warm_up import compiled, signatures, warm_up                                    # noqa: E402
finally:
    _restore()
