"""Initial states consistent with joints and drives, changing only the rigid coordinates.

The solver's own projection (generalized_alpha.consistent_initial_state) takes the
smallest correction over all coordinates; for a velocity jump at t = 0 (a crank that starts at
full speed) that puts part of the correction into the modal rates, which excites the modes
as if the body had been struck. Users give the modal state they mean (zero by default), so
the rigid coordinates are projected first, holding q and q̇; the full projection then only
mops up what the rigid coordinates cannot satisfy.
"""
from __future__ import annotations

import numpy as np

from .explicit import constraint_rate


def project_rigid(system, x0, xd0, t0: float, rigid: np.ndarray, tol: float = 1e-12, max_iter: int = 50):
    """Positions: Gauss–Newton on the rigid coordinates (minimum-norm steps); velocities: the
    M-smallest change of the rigid rates with Φ_x ẋ + Φ_t = 0. Returns (x, ẋ)."""
    x, xd = np.array(x0, float), np.array(xd0, float)
    for _ in range(max_iter):
        phi, J = system.constraints(x, t0)
        if np.max(np.abs(phi), initial=0.0) < tol:
            break
        x[rigid] -= np.linalg.lstsq(J[:, rigid], phi, rcond=None)[0]
    c, J = constraint_rate(system, x, xd, t0)
    M, _ = system.mass_and_forces(x, xd, t0)
    Jr, Mr = J[:, rigid], M[np.ix_(rigid, rigid)]
    nc = len(c)
    A = np.block([[Mr, Jr.T], [Jr, np.zeros((nc, nc))]])
    sol = np.linalg.lstsq(A, np.concatenate([np.zeros(len(rigid)), -c]), rcond=None)[0]
    xd[rigid] += sol[:len(rigid)]
    return x, xd


def changed_velocities(model, x, xd, rel: float = 0.01) -> list:
    """What making the initial state consistent changed of the velocities the scene gave: per body
    whose `velocity` (of its geometry origin, world axes) or `angular_velocity` was given non-zero
    and moved by more than `rel` of it, "'name': velocity a -> b m/s, angular velocity c -> d
    rad/s" (magnitudes). A body given at rest that the joints or drives set moving is what the
    projection is for, and is not listed."""
    sys_ = model.system
    given, now = (_world_velocities(sys_, model.roms, a, b) for a, b in ((model.x0, model.xd0), (x, xd)))
    out = []
    for body, g_body, n_body in zip(sys_.bodies, given, now):
        parts = [f"{what} {np.linalg.norm(g):.4g} -> {np.linalg.norm(n):.4g} {unit}"
                 for what, unit, g, n in zip(("velocity", "angular velocity"), ("m/s", "rad/s"), g_body, n_body)
                 if np.linalg.norm(g) > 0 and np.linalg.norm(n - g) > rel * np.linalg.norm(g)]
        if parts:
            out.append(f"'{body.name}': {', '.join(parts)}")
    return out


def _world_velocities(sys_, roms, x, xd) -> list:
    """Per body (velocity of its geometry origin, angular velocity), world axes, at (x, ẋ)."""
    out = []
    for (_, A), v, rom in zip(sys_.frames(x), sys_.body_velocities(x, xd), roms):
        if sys_.planar:
            Rd, w = np.array([v[0], v[1], 0.0]), np.array([0.0, 0.0, v[2]])
        else:
            Rd, w = np.asarray(v[:3], float), A @ v[3:6]
        out.append((Rd - np.cross(w, A @ np.asarray(rom.frame["origin_in_geometry"], float)), w))
    return out
