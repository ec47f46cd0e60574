"""The step's Newton solve by body blocks and a band (multibody/kernels/step.py, pattern.py,
band.py) against the dense solve it replaced, and the band LU with its row order on its own.

Trajectories: a chain of five flexible links, a chain of eight rigid links and a branched tree
of five flexible bodies (revolute joints about different axes and a spherical one), built from
particle bodies (tests/test_kernel_lagrange.py: no FE), 100 generalised-α steps from a
consistent initial state at ρ∞ = 0.9, and the tree at ρ∞ = 1 (velocities projected after each
step, by the same block and band factors). The reference, tests/data/chain_dense_reference.npz, was written by
the dense solve (commit bd64714: the Schur complement Φ_x H⁻¹ Φ_xᵀ inverted whole):

    PYTHONPATH=<checkout of bd64714> .venv/bin/python tests/test_chain_solve.py

Round-off of the index-3 step is amplified into ẋ by γ' = γ/(hβ) and into λ by β' ~ 1/(h²β)
(λ balances M ẍ, ẍ = (x − x_p) β'): perturbing x0 by one ulp changes the dense solve's own
trajectories here by up to 5e-15 (x), 2e-11 (ẋ) and 9e-8 (λ) of their largest values, and the
band solve differs from it by as much (observed 4e-15, 2e-11, 8e-8). The tolerances below leave
a margin of 20x or more on that; a wrong block or band entry breaks Newton's convergence or the
trajectory by far more.
"""
import sys
from pathlib import Path

import numpy as np
import pytest

from contracts.rom import rigid_rom
from multibody.flexible_body import FlexibleBody
from multibody.generalized_alpha import GeneralizedAlpha, consistent_initial_state
from multibody.joints import Joint, triad
from multibody.markers import Marker
from multibody.system import System

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_kernel_lagrange import particle_body, particle_rom  # noqa: E402

REFERENCE = Path(__file__).resolve().parent / "data" / "chain_dense_reference.npz"
STEPS, EVERY = 100, 10                   # steps, and the stored rows (every 10th)
TOL = {"X": 1e-12, "V": 4e-9, "L": 2e-6}  # of the largest |value| (see above)
MECHANISMS = ("flexible chain", "rigid chain", "tree")
CASES = [(kind, 0.9) for kind in MECHANISMS] + [("tree", 1.0)]     # (mechanism, ρ∞)


def _py(name):
    """The band kernel `name` as Python (a compiled `jit` kernel has no Python entry). Imported
    here, not above: the reference is written by a checkout without these modules."""
    from multibody.kernels import band, pattern
    kernel = getattr(band, name, None) or getattr(pattern, name)
    return getattr(kernel, "py_func", kernel)


# ---------------------------------------------------------------- the mechanisms

def mechanism(kind):
    """(System, x0, ẋ0): bodies along x (frame at the pin, tip at x̄ = (1, 0, 0)), each pinned to
    the ground or to its parent's tip; joint (parent, axis, kind) per body."""
    rng = np.random.default_rng(MECHANISMS.index(kind))
    if kind == "tree":
        tree = [(-1, (0, 0, 1), "revolute"), (0, (0, 0, 1), "revolute"), (0, (0, 1, 1), "revolute"),
                (1, (1, 0, 0), "spherical"), (2, (0, 1, 0), "revolute")]
    else:
        tree = [(i - 1, (0, 0, 1), "revolute") for i in range(5 if kind == "flexible chain" else 8)]
    bodies, joints, R = [], [], []
    for i, (parent, axis, jkind) in enumerate(tree):
        if kind == "rigid chain":
            bodies.append(FlexibleBody(rigid_rom(f"b{i}", 1.3, (0.5, 0.02, 0.0), np.diag([2e-3, 0.11, 0.11]))))
        else:
            pb = particle_body(rng, 3, True, False)
            pb.xbar[:] += np.array([0.3, 0.1, -0.05])           # mass along the link
            bodies.append(FlexibleBody(particle_rom(pb, f"b{i}")))
        m = bodies[-1].m

        def point(body, x):
            return Marker(body, np.asarray(x, float), 0.05 * rng.normal(size=(3, m)), 0.05 * rng.normal(size=(3, m)))
        base = np.zeros(3) if parent < 0 else R[parent] + [1.0, 0.0, 0.0]
        R.append(base)
        if parent < 0:
            m1 = Marker(None, base, np.zeros((3, 0)), np.zeros((3, 0)))
        else:
            pm = bodies[parent].m
            m1 = Marker(parent, np.array([1.0, 0.0, 0.0]), 0.05 * rng.normal(size=(3, pm)),
                        0.05 * rng.normal(size=(3, pm)))
        T = triad(axis)
        joints.append(Joint(f"j{i}", jkind, m1, point(i, np.zeros(3)), (T, T)))
    system = System(bodies, joints, [0.0, -9.81, 0.0], [f"b{i}" for i in range(len(bodies))])
    x0 = np.concatenate([np.concatenate([r, [1.0, 0, 0, 0], np.zeros(b.m)]) for r, b in zip(R, bodies)])
    xd0 = 0.3 * rng.normal(size=system.n)
    return system, x0, xd0


def trajectory(kind, rho_inf):
    """X, V, L (every EVERY-th of STEPS steps, h = 1e-3, tol 1e-12)."""
    system, x0, xd0 = mechanism(kind)
    s0 = consistent_initial_state(system, x0, xd0, 0.0)
    n, nc = system.n, system.n_constraints
    T, X, V, L = np.empty(STEPS), np.empty((STEPS, n)), np.empty((STEPS, n)), np.empty((STEPS, nc))
    GeneralizedAlpha(system, 1e-3, rho_inf, 1e-12, 20).advance(s0, STEPS, T, X, V, L)
    return {"X": X[EVERY - 1::EVERY], "V": V[EVERY - 1::EVERY], "L": L[EVERY - 1::EVERY]}


@pytest.mark.parametrize("kind, rho_inf", CASES)
def test_trajectory_is_the_dense_solves_to_round_off(kind, rho_inf):
    ref = np.load(REFERENCE)
    new = trajectory(kind, rho_inf)
    for k, tol in TOL.items():
        a, b = new[k], ref[f"{kind}, rho_inf {rho_inf}/{k}"]
        assert a.shape == b.shape
        err = np.abs(a - b).max() / np.abs(b).max()
        assert err < tol, (kind, rho_inf, k, err)


# ---------------------------------------------------------------- the band solve on its own

def random_pattern(rng, nb, tree: bool):
    """rb (nc, 2) of random joints (1–6 rows each) between bodies of a chain or of a random tree,
    some to the ground, and one row per body (like |p|² − 1)."""
    rows = []
    for b in range(nb):
        parent = (rng.integers(-1, b) if b else -1) if tree else b - 1
        rows += [(parent, b) if parent >= 0 else (b, -1)] * int(rng.integers(1, 7))
    rows += [(b, -1) for b in range(nb)]
    return np.array([rows[k] for k in rng.permutation(len(rows))], np.int64)


def block_system(rng, rb, nb, symmetric: bool):
    """A = Φ_x H⁻¹ Φ_xᵀ with H block-diagonal (blocks 8–12: more than a body's own rows, so that
    Φ_x has full rank), SPD, or with a skew part (as the velocity terms add), and random Φ_x
    blocks on each row's bodies."""
    w = rng.integers(8, 13, nb)
    c = np.concatenate([[0], np.cumsum(w)])
    H = np.zeros((c[-1], c[-1]))
    for b in range(nb):
        G = rng.normal(size=(w[b], w[b]))
        H[c[b]:c[b + 1], c[b]:c[b + 1]] = G @ G.T + w[b] * np.eye(w[b]) + (0 if symmetric else 0.3) * (G - G.T)
    J = np.zeros((len(rb), c[-1]))
    for k, bodies in enumerate(rb):
        for b in bodies[bodies >= 0]:
            J[k, c[b]:c[b + 1]] = rng.normal(size=w[b])
    return J @ np.linalg.solve(H, J.T)


def band_of(A, pos, hw):
    n = len(A)
    B = np.zeros((n, 2 * hw + 1))
    for i in range(n):
        for j in range(n):
            if A[i, j] != 0.0:
                assert abs(pos[i] - pos[j]) <= hw, "an entry outside the band"
                B[pos[i], hw + pos[j] - pos[i]] = A[i, j]
    return B


@pytest.mark.parametrize("tree", [False, True])
@pytest.mark.parametrize("symmetric", [True, False])
def test_band_solve_of_a_random_block_system_is_numpys(tree, symmetric):
    rng = np.random.default_rng([int(tree), int(symmetric)])
    nb = 12
    rb = random_pattern(rng, nb, tree)
    A = block_system(rng, rb, nb, symmetric)
    br, nbr = _py("body_rows")(nb, rb)
    for b in range(nb):                                  # body b's rows, each once, increasing
        assert list(br[b, :nbr[b]]) == [k for k in range(len(rb)) if b in rb[k]]
    pos, hw = _py("band_order")(rb, br, nbr)
    assert sorted(pos) == list(range(len(rb)))
    B = band_of(A, pos, hw)
    _py("band_lu")(B, hw)
    for _ in range(3):
        z = rng.normal(size=len(rb))
        y = z[np.argsort(pos)].copy()                    # z in the band's order
        _py("band_solve")(B, hw, y)
        x = y[pos]
        np.testing.assert_allclose(x, np.linalg.solve(A, z), rtol=0, atol=1e-10 * np.abs(x).max())


def test_a_chains_band_does_not_grow_with_its_length():
    rng = np.random.default_rng(3)
    widths = []
    for nb in (4, 16, 64):
        rb = np.array([(b - 1, b) if b else (0, -1) for b in range(nb) for _ in range(5)]
                      + [(b, -1) for b in range(nb)], np.int64)
        rb = rb[rng.permutation(len(rb))]
        br, nbr = _py("body_rows")(nb, rb)
        widths.append(_py("band_order")(rb, br, nbr)[1])
    assert widths[0] == widths[1] == widths[2] <= 12, widths


def test_a_singular_pivot_is_refused():
    B = np.array([[0.0, 0.0, 2.0], [1.0, 1.0, 0.0]])     # [[0, 2], [1, 1]]: a zero first pivot
    with pytest.raises(np.linalg.LinAlgError):
        _py("band_lu")(B, 1)


if __name__ == "__main__":                               # write the reference (see the docstring)
    REFERENCE.parent.mkdir(exist_ok=True)
    np.savez_compressed(REFERENCE, **{f"{kind}, rho_inf {rho}/{k}": v for kind, rho in CASES
                                      for k, v in trajectory(kind, rho).items()})
    print("wrote", REFERENCE)
