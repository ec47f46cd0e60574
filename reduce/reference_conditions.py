"""Reference conditions (seed eq. 17–19): which interface motions are held at zero in the body
frame. They must remove exactly the six rigid-body motions from the elastic field: fewer leave
rigid motion in it, more constrain the deformation itself (over-fixing)."""
from __future__ import annotations

import numpy as np

from contracts.errors import InputError

from .coupling import COMPONENTS


def condition_rows(center, components) -> np.ndarray:
    """Each fixed component as a functional of a rigid motion u(x) = t + ω × x: (k x 6) on [t; ω].

    Translation j at c: (t + ω × c)_j = t_j + ω·(c × e_j); rotation j: ω_j."""
    rows = []
    for comp in components:
        j = COMPONENTS.index(comp)
        row = np.zeros(6)
        if j < 3:
            e = np.eye(3)[j]
            row[j], row[3:] = 1.0, np.cross(center, e)
        else:
            row[j] = 1.0
        rows.append(row)
    return np.array(rows).reshape(-1, 6)


def check_reference_conditions(fixed: dict, centers: dict, where: str):
    """`fixed`: interface -> components; `centers`: interface -> center. Raises InputError unless
    the conditions remove exactly the six rigid motions."""
    for name, comps in fixed.items():
        if name not in centers:
            raise InputError(f"{where}.reduction.fix.{name}", name,
                             f"unknown interface; allowed: {', '.join(centers) or 'none defined'}")
        bad = [c for c in comps if c not in COMPONENTS]
        if bad or len(set(comps)) != len(comps):
            raise InputError(f"{where}.reduction.fix.{name}", comps,
                             f"components must be distinct, from: {', '.join(COMPONENTS)}")
    C = np.vstack([condition_rows(np.asarray(centers[n]), c) for n, c in fixed.items()] or [np.zeros((0, 6))])
    _, s, vt = np.linalg.svd(C) if len(C) else (None, np.zeros(0), np.eye(6))
    rank = int(np.sum(s > 1e-10 * max(1.0, s.max(initial=0.0))))
    if rank < 6:
        free = vt[rank:][0]
        raise InputError(f"{where}.reduction.fix", {k: list(v) for k, v in fixed.items()},
                         f"leaves rigid-body motion in the elastic field (translation "
                         f"{np.round(free[:3], 3).tolist()}, rotation {np.round(free[3:], 3).tolist()}); "
                         "fix more components so that no rigid motion is left")
    if len(C) > 6:
        raise InputError(f"{where}.reduction.fix", {k: list(v) for k, v in fixed.items()},
                         f"over-fixes: {len(C)} conditions where 6 remove the rigid motions; "
                         "the extra ones would constrain the deformation itself")
