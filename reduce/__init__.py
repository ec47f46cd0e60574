"""reduce: FE body model -> ROM file (SLEPc modal reduction and the FFRF invariants).

    from contracts.scene import load_scene
    from reduce import reduce_body
    summary = reduce_body(load_scene("scenes/flexible_pendulum.toml"), "rod")   # -> build/rod-<hash>.rom.h5

Methods (scene `reduction.method`): "free-free" (mean-axis frame at the center of mass),
"craig-bampton" (frame attached to interface `reduction.frame`, static constraint modes for
the other interfaces), "modes" (the constrained body's modes under reference conditions
`reduction.fix`, seed eq. 17–19).
"""
__all__ = ["reduce_body"]


def __getattr__(name):
    # Lazy (PEP 562): the beam route and the pure modules must not load dolfinx and PETSc.
    if name == "reduce_body":
        from .run import reduce_body
        return reduce_body
    raise AttributeError(f"module 'reduce' has no attribute {name!r}")
