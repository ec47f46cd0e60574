"""The serial block Lanczos eigensolver against SLEPc's Krylov–Schur (the path under mpirun and
below BLOCK_MIN_DOFS) on a real gmsh/dolfinx body: the same eigenpairs, the same ROM; residuals,
M-orthonormality and deflation of the pairs it returns.

The eigenvalues are compared as the solvers return them, the ROM's frequencies after the
callers' Rayleigh–Ritz in (K, M): its Rayleigh quotients xᵀKx cancel ~λ_max/λ in K x, so two
sets of vectors equal to 1e-12 give frequencies equal only to what that round-off leaves
(~1e-9 for the lowest bending pair of a 1:50 bar, 1e-12 for the 1:10 box here)."""
import os
import tempfile

import numpy as np
import pytest
from mpi4py import MPI

import reduce.eigensolver as es
from conftest import scene_dict, solid_body
from contracts.cache import cache_path
from contracts.errors import InputError
from contracts.hashing import body_input_hash
from contracts.rom import read_rom
from contracts.scene import scene_from_dict
from preprocess import read_fe_body
from reduce import reduce_body
from reduce.coupling import rigid_map
from reduce.modal_basis import m_orthonormalise

ROOT_FACE = {"center": [-0.5, 0.0, 0.0], "select": {"plane": {"point": [-0.5, 0.0, 0.0], "normal": [1.0, 0.0, 0.0]}}}


def box(tmp_path, reduction):
    """The steel box 1.0 x 0.1 x 0.1 m of bench/reduce_scaling.py at ~1.4e4 P2 DOFs, reduced:
    (ROM, FE model)."""
    scene = scene_from_dict(scene_dict(solid_body(geometry={"box": [1.0, 0.1, 0.1]}, size=0.03,
                                                  interfaces={"root": ROOT_FACE}, reduction=reduction)))
    s = reduce_body(scene, "bar", build_dir=tmp_path)
    fe = read_fe_body(cache_path(tmp_path, "bar", body_input_hash(scene, scene.body("bar")), "fe"))
    return read_rom(s["rom"]), fe


def recorded(monkeypatch):
    """What each solver's eigensolve returned, (λ, X, error), by class name: its `solve` or the
    eigenpairs of its `solve_with_static`."""
    got = {}
    for cls in (es.BlockShiftInvert, es.KrylovSchur):
        def solve(self, *a, _solve=cls.solve, _name=cls.__name__, **kw):
            out = _solve(self, *a, **kw)
            got.setdefault(_name, []).append(out)
            return out

        def solve_with_static(self, *a, _solve=cls.solve_with_static, _name=cls.__name__, **kw):
            n = len(got.get(_name, []))
            out = _solve(self, *a, **kw)
            if len(got.get(_name, [])) == n:          # the eigenpairs not recorded by its `solve`
                got.setdefault(_name, []).append(out[:3])
            return out
        monkeypatch.setattr(cls, "solve", solve)
        monkeypatch.setattr(cls, "solve_with_static", solve_with_static)
    return got


def same_modes(Phi_a, Phi_b, M, freqs, tol):
    """Φ_a and Φ_b span the same space per group of equal frequencies (a pair of bending modes of
    a square section is any rotation within the pair): Φ_bᵀ M Φ_a is orthogonal block by block."""
    C = Phi_b.T @ (M @ Phi_a)
    groups = np.split(np.arange(len(freqs)), np.flatnonzero(np.diff(freqs) / freqs[1:] > 1e-3) + 1)
    for g in groups:
        assert np.abs(np.linalg.svd(C[np.ix_(g, g)], compute_uv=False) - 1).max() < tol
        assert np.abs(C[np.ix_(g, np.setdiff1d(np.arange(len(freqs)), g))]).max() < tol


@pytest.mark.parametrize("reduction", [{"method": "craig-bampton", "modes": 20, "frame": "root"},
                                       {"method": "free-free", "modes": 20}])
def test_block_lanczos_gives_the_eigenpairs_and_rom_of_krylov_schur(tmp_path, monkeypatch, reduction):
    got = recorded(monkeypatch)
    rom_b, fe = box(tmp_path / "block", reduction)
    assert fe.K.shape[0] >= es.BLOCK_MIN_DOFS and "BlockShiftInvert" in got
    monkeypatch.setattr(es, "BLOCK_MIN_DOFS", 10**9)
    rom_k, _ = box(tmp_path / "ks", reduction)
    (lam_b, _, err_b), (lam_k, _, _) = got["BlockShiftInvert"][0], got["KrylovSchur"][0]
    assert err_b <= es.TOL
    assert np.abs(lam_b / lam_k - 1).max() < 1e-12
    f_b, f_k = rom_b.frequencies_hz, rom_k.frequencies_hz
    assert np.abs(f_b / f_k - 1).max() < 1e-10
    same_modes(rom_b.modes, rom_k.modes, fe.M, f_b, 1e-7)
    for key in ("mass", "center_of_mass", "inertia"):
        assert np.allclose(rom_b.mass_properties[key], rom_k.mass_properties[key], rtol=1e-12, atol=0)
    ab = rom_b.residual_flexibility["U"] if rom_b.residual_flexibility else None
    if ab is not None:
        ak = rom_k.residual_flexibility["U"]
        assert np.abs(ab - ak).max() < 1e-6 * np.abs(ak).max()


def test_block_lanczos_pairs_are_converged_m_orthonormal_and_deflated(tmp_path):
    fe = box(tmp_path, {"method": "free-free", "modes": 2})[1]
    K, M = fe.K, fe.M
    R = m_orthonormalise(M, rigid_map(fe.nodes, fe.nodes.mean(axis=0)))
    sigma = -1e-7 * float(K.diagonal().mean() / M.diagonal().mean())
    solver = es.shift_invert_solver(MPI.COMM_SELF, K, M, K.shape[0], sigma)
    assert isinstance(solver, es.BlockShiftInvert)
    lam, X, err = solver.solve(20, deflation=R)
    assert err <= es.TOL and np.all(np.diff(lam) >= 0) and lam[0] > 1.0
    assert np.abs(X.T @ (M @ X) - np.eye(20)).max() < 1e-12
    assert np.abs(R.T @ (M @ X)).max() < 1e-12
    res = np.linalg.norm(K @ X - (M @ X) * lam, axis=0) / np.linalg.norm(K @ X, axis=0)
    assert res.max() < es.TOL               # purified (x ← S x): K's residual within the tolerance of S's
    B = np.random.default_rng(1).standard_normal((K.shape[0], 5))
    U = solver.solve_shifted(B)
    assert np.linalg.norm((K - sigma * M) @ U - B) < 1e-10 * np.linalg.norm(B)
    solver.destroy()


def test_a_start_block_with_dependent_columns_gives_the_random_starts_pairs(tmp_path):
    """The Krylov space started from static solutions with repeated and zero columns (Craig–
    Bampton's loads on condensed masters have none on the interior): the dependent ones are
    dropped, and the pairs are those of a random start, each converged to TOL (eigenvalues of
    pairs converged to a relative residual r agree to ~r², here far below 1e-12)."""
    fe = box(tmp_path, {"method": "free-free", "modes": 2})[1]
    K, M = fe.K, fe.M
    R = m_orthonormalise(M, rigid_map(fe.nodes, fe.nodes.mean(axis=0)))
    sigma = -1e-7 * float(K.diagonal().mean() / M.diagonal().mean())
    solver = es.shift_invert_solver(MPI.COMM_SELF, K, M, K.shape[0], sigma)
    lam_r, X_r, _ = solver.solve(20, deflation=R)
    F = M @ np.random.default_rng(2).standard_normal((K.shape[0], 6))
    U = solver.solve_shifted(F)
    lam_s, X_s, err = solver.solve(20, deflation=R, start=np.hstack([U, U[:, :3], np.zeros((K.shape[0], 2))]))
    solver.destroy()
    assert err <= es.TOL and np.abs(lam_s / lam_r - 1).max() < 1e-12
    assert np.abs(X_s.T @ (M @ X_s) - np.eye(20)).max() < 1e-12 and np.abs(R.T @ (M @ X_s)).max() < 1e-12
    same_modes(X_s, X_r, M, np.sqrt(lam_r), 1e-7)


@pytest.mark.parametrize("path", ["block Lanczos", "Krylov–Schur", "Krylov–Schur, MUMPS"])
def test_a_body_not_held_is_refused(tmp_path, monkeypatch, path):
    """K of a free body with σ = 0: the factorisation meets a zero pivot (CHOLMOD) or counts null
    pivots (MUMPS, its ICNTL(24) set on the factor) and says so."""
    fe = box(tmp_path, {"method": "free-free", "modes": 2})[1]
    if path != "block Lanczos":
        monkeypatch.setattr(es, "BLOCK_MIN_DOFS", 10**9)
    if path.endswith("MUMPS"):
        monkeypatch.setattr(es, "SERIAL_PACKAGE", "mumps")
    solver = es.shift_invert_solver(MPI.COMM_SELF, fe.K, fe.M, fe.K.shape[0], 0.0)
    with pytest.raises(InputError, match="singular"):
        solver.solve(4)
    solver.destroy()


def test_out_of_core_when_the_estimate_exceeds_the_free_memory(tmp_path, monkeypatch, capsys):
    """Less memory free (FFRF_REDUCE_MEMORY) than MUMPS's estimate of an in-core factorisation:
    reduce factorises with MUMPS out of core (ICNTL(22) = 1, its factor files in a folder of the
    temporary directory while the factor lives), says so in one line, removes the folder, and
    the ROM's frequencies are the in-core (CHOLMOD) ones to the solvers' tolerance."""
    reduction = {"method": "craig-bampton", "modes": 20, "frame": "root"}
    rom_in, fe = box(tmp_path, reduction)
    assert "out of core" not in capsys.readouterr().err
    seen = []

    def spy(self, B, _solve=es.Cholesky.solve):
        if not seen:
            seen.append((self.F.getType(), self.F.getMumpsIcntl(22), sorted(os.listdir(self.out_of_core.path))))
        return _solve(self, B)
    monkeypatch.setattr(es.Cholesky, "solve", spy)
    temp = tmp_path / "temp"
    temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(temp))
    monkeypatch.setenv("FFRF_REDUCE_MEMORY", "1e6")
    scene = scene_from_dict(scene_dict(solid_body(geometry={"box": [1.0, 0.1, 0.1]}, size=0.03,
                                                  interfaces={"root": ROOT_FACE}, reduction=reduction)))
    s = reduce_body(scene, "bar", out=tmp_path / "ooc.rom.h5", build_dir=tmp_path)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "out of core" in line]
    assert len(lines) == 1 and "0.0 GiB are free" in lines[0], err
    kind, icntl22, files = seen[0]
    assert kind == "mumps" and icntl22 == 1 and files, seen
    assert list(temp.iterdir()) == []
    f_in, f_ooc = rom_in.frequencies_hz, read_rom(s["rom"]).frequencies_hz
    assert np.abs(f_ooc / f_in - 1).max() < 1e-10
