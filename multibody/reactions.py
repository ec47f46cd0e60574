"""Joint reactions and drive power from the Lagrange multipliers of a run.

The equations of motion are M ẍ + Φ_xᵀ λ = Q, so joint j applies to body b the generalised force
Q_b = −Φ_{j,x_b}ᵀ λ_j (its rows of Φ and λ only). Its parts on the body frame give the force and
the torque:

  3-D     x_b = [R, p, q]: the force is Q_R (world); Q_p = 2 Ḡᵀ τ' (Shabana, Dynamics of
          Multibody Systems, 3rd ed., §7.3) with τ' the torque about the frame origin in body
          axes, so τ' = Ḡ Q_p / (2|p|²) (Ḡ Ḡᵀ = |p|² I; the |p|² − 1 rows act along p, which Ḡ
          annuls), and A τ' in world axes
  planar  x_b = [x, y, θ, q]: the force is (Q_x, Q_y, 0), the torque (0, 0, Q_θ)

The reaction is reported on the joint's second end (the first when the second is ground), as
force and torque about the joint's point on that body, world axes: τ = A τ' − (r − R) × F.

The power a joint's constraint forces put in is −ẋᵀ Φ_xᵀ λ = λᵀ Φ_t along the motion (Φ_x ẋ +
Φ_t = 0): zero for a joint that does not depend on time, the drive's power for a driven one
(Φ_t by a central difference in t at fixed x). The work balance of a driven scene is
E(t) − E(0) = ∫ P dt (kinetic, potential and elastic energy).
"""
from __future__ import annotations

import numpy as np

from .rotations import G_bar

TIME_STEP = 1e-7              # s: Φ_t by a central difference (the drive's angle moves 2e-7 θ̇_d)


def multiplier_names(system, bodies: list) -> list:
    """A name per row of λ: "<joint>.<k>" (k-th condition of the joint, contracts/joint_kinds.py),
    then "<body>.|p|" (the rows keeping each body's Euler parameters of unit length)."""
    rows = [f"{j.name}.{k}" for j in system.joints for k in range(j.n)]
    return rows + [f"{b}.|p|" for b in bodies[:system.n_normalization]]


def joint_rows(system) -> list:
    """(first row, row count) of each joint in Φ (joints first, then the |p|² − 1 rows)."""
    out, start = [], 0
    for j in system.joints:
        out.append((start, j.n))
        start += j.n
    return out


def reactions(system, t, X, L, body_names: list) -> dict:
    """{joint name: {"force": (N, 3), "torque": (N, 3), "on": body name}} at every step."""
    planar = system.n_rigid == 3
    # each joint's rows and the end its reaction is on (the second, the first when that is ground)
    joints = [(j, start, n, j.m2 if j.m2.body is not None else j.m1)
              for j, (start, n) in zip(system.joints, joint_rows(system))]
    N = len(t)
    out = {j.name: {"force": np.zeros((N, 3)), "torque": np.zeros((N, 3)), "on": body_names[end.body]}
           for j, _, _, end in joints}
    arms = {j.name: np.zeros((N, 3)) for j, _, _, _ in joints}
    d = 2 if planar else 3
    for k in range(N):
        _, J = system.constraints(X[k], t[k])
        states = system.state(X[k])
        for j, start, n, end in joints:
            sl = system.slices(end.body)
            Q = -J[start:start + n, sl].T @ L[k, start:start + n]
            st = states[end.body]
            rec = out[j.name]
            if planar:
                rec["force"][k, :2], rec["torque"][k, 2] = Q[:2], Q[2]
            else:
                p = X[k, sl][3:7]
                rec["force"][k], rec["torque"][k] = Q[:3], st.A @ (G_bar(p) @ Q[3:7]) / (2.0 * (p @ p))
            arms[j.name][k, :d] = np.asarray(end.position(states))[:d] - np.asarray(st.R)[:d]
    for name, rec in out.items():                   # about the joint's point: τ − (r − R) × F
        rec["torque"] -= np.cross(arms[name], rec["force"])
    return out


def drive_power(system, t, X, L) -> dict:
    """{joint name: (N,)} the power each driven joint puts into the system (W): λ_jᵀ Φ_{j,t}."""
    driven = [(j, start, n) for j, (start, n) in zip(system.joints, joint_rows(system)) if j.drive is not None]
    out = {j.name: np.zeros(len(t)) for j, _, _ in driven}
    for k in range(len(t) if driven else 0):
        ahead = system.constraints(X[k], t[k] + TIME_STEP, with_jacobian=False)[0]
        behind = system.constraints(X[k], t[k] - TIME_STEP, with_jacobian=False)[0]
        for j, start, n in driven:
            rate = (ahead[start:start + n] - behind[start:start + n]) / (2 * TIME_STEP)
            out[j.name][k] = L[k, start:start + n] @ rate
    return out
