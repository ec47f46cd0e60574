#!/usr/bin/env python3
"""Side-by-side benchmark against Exudyn (the open peer) on the flexible pendulum.

The pendulum of scenes/flexible_pendulum.toml: same mesh, same mass and stiffness matrices, same number of
Craig–Bampton modes, same step, same generalized-α spectral radius.

    .venv/bin/python bench/exudyn_pendulum.py                          # dt 1e-3 and 1e-4, 3 rounds
    .venv/bin/python bench/exudyn_pendulum.py --dt 1e-3 --rounds 1     # quick look
    .venv/bin/python bench/exudyn_pendulum.py --profile                # + cProfile of our step

Exudyn needs numpy 2 and must not go into the project's .venv (Debian numpy 1.24). It lives in a
venv of its own, bench/.exudyn-venv (git ignores it); from the repository root:

    python3 -m venv bench/.exudyn-venv && bench/.exudyn-venv/bin/pip install exudyn numpy scipy

and runs as a subprocess of this script (`--exudyn-python`, default bench/.exudyn-venv/bin/python,
running this very file with `--worker IN.npz OUT.npz`). The two processes exchange .npz files in
a temporary directory, read with allow_pickle=False; nothing is pickled.

What is compared
- Our side (this process, the project's .venv): `ffrf.simulation.simulate_scene` on a fresh build
  directory once (the whole pipeline: gmsh + dolfinx preprocess, SLEPc Craig–Bampton reduction,
  simulation, results files), then `multibody.simulate.simulate` with that ROM for each dt (the
  simulation phase: model build, consistent initial state, time loop, history).
- Exudyn's side: our FE model's nodes, M = kron(M_s, I3) and K (CSR) go into an
  `exudyn.FEM.FEMinterface`; `ComputeHurtyCraigBamptonModes` with the pin face as the one
  boundary node set (RBE2, rigid-body motion of that boundary excluded: the fixed-interface
  normal modes, exactly our Craig–Bampton basis with the frame on the pin face);
  `ObjectFFRFreducedOrderInterface` → `ObjectFFRFreducedOrder` (Euler parameters), a revolute
  joint about z (`ObjectJointRevoluteZ`) to ground; `SolveDynamic` with generalized-α. The timed
  simulation phase is `mbs.Assemble()` + `mbs.SolveDynamic(...)`. Three configurations
  (--variants): "std", the joint on a `MarkerSuperElementRigid` on the pin nodes and gravity by
  `LoadMassProportional` (what AddObjectFFRFreducedOrder(gravity=...) adds); "node", the frame
  origin on the pin face and the joint on `MarkerNodeRigid` (exact: the modes vanish there);
  "exact", std with gravity as m·g at a marker on the deformed center of mass — our gravity
  model. `LoadMassProportional` leaves out the gravity torque (I3 q) × Aᵀg of the elastic shift
  of the first moment; the script shows it by comparing both codes' mass matrices and forces at
  random states (`--worker-eom`), and `--reference-dt` adds a converged Exudyn run ("node" +
  exact gravity) to measure both codes' errors.
- The tip: a `MarkerSuperElementPosition` whose weights are the P2 shape functions of the mesh
  cell holding the geometry point [0.5, 0, 0] (the same interpolation our sensor uses); Exudyn's
  frame motion and modal coordinates are recorded too, and the tip is rebuilt from them as a check.
- Newton: Exudyn's defaults (residual based); ours stops when its error estimate θ/(1−θ)|Δx| ≤ tol·max(1,|x|), and a position
  increment δ leaves an acceleration error ~δ/(βh²), so --tol (given at dt = 1e-3) is scaled by
  (dt/1e-3)²; the scene's default tol is run too at the other steps, for accuracy only.
- Accuracy: max over time of |tip_ours − tip_exudyn| relative to the max elastic tip deflection
  |tip − (R + A x̄_tip)| (tip minus where a rigid body moving with the pin-face frame would put
  it; both codes attach the frame to the clamped pin face, so this is the same quantity in both).

Both sides run single-threaded BLAS (OPENBLAS_NUM_THREADS=1; Exudyn's own threads: 1). Timings
are wall clock (perf_counter); each configuration runs --rounds times, ours and Exudyn's
alternating, and the table shows the minimum (the median too in the JSON). Before each round the
script waits while another `bench/` job runs (pgrep), and it reports how many cores the rest of
the machine kept busy meanwhile (/proc/stat).
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import datetime
import json
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from harness import ROOT, BusyMeter, command_line, cpu_model, repo_commit, say, wait_for_other_jobs

SCENE = ROOT / "scenes" / "flexible_pendulum.toml"
EXUDYN_VENV = Path("bench") / ".exudyn-venv"                 # inside the repository, ignored by git
DEFAULT_EXUDYN_PYTHON = ROOT / EXUDYN_VENV / "bin" / "python"
TIP = np.array([0.5, 0.0, 0.0])                   # geometry frame (the scene's "tip" sensor)


# ============================================================== Exudyn worker (bench venv)

def exudyn_fem(d, nodes):
    """An exudyn.FEM.FEMinterface holding the exported M and K (CSR, dof 3i+k) at these node positions."""
    import scipy.sparse as sp
    from exudyn.FEM import FEMinterface
    ndof = 3 * len(nodes)
    fem = FEMinterface()
    fem.nodes = {"Position": nodes}
    fem.massMatrix = sp.csr_matrix((d["M_data"], d["M_indices"], d["M_indptr"]), shape=(ndof, ndof))
    fem.stiffnessMatrix = sp.csr_matrix((d["K_data"], d["K_indices"], d["K_indptr"]), shape=(ndof, ndof))
    return fem


def worker(inp: str, out: str):
    """Runs in the bench venv: numpy 2, scipy, exudyn; never imports ffrf.

    IN holds the FE model and `runs` (a JSON list of run specs: tag, dt, rel_tol, abs_tol,
    residual_mode, marker = "super" | "node", jac_per_step, modified_newton)."""
    import exudyn as exu
    import exudyn.itemInterface as eii
    from exudyn.FEM import FEMinterface, HCBstaticModeSelection, ObjectFFRFreducedOrderInterface

    d = np.load(inp, allow_pickle=False)
    runs = json.loads(str(d["runs"]))
    nodes = d["nodes"]
    pin = d["pin_nodes"].astype(int)
    pin_center = d["pin_center"]
    res = {}
    t0 = time.perf_counter()
    fem = exudyn_fem(d, nodes)
    t1 = time.perf_counter()
    fem.ComputeHurtyCraigBamptonModes(boundaryNodesList=[pin], nEigenModes=int(d["n_modes"]),
                                      useSparseSolver=True, computationMode=HCBstaticModeSelection.RBE2,
                                      excludeRigidBodyMotion=True)
    t2 = time.perf_counter()
    cms = {"super": ObjectFFRFreducedOrderInterface(fem)}
    t3 = time.perf_counter()
    res["t_import"], res["t_modes"], res["t_cms"] = t1 - t0, t2 - t1, t3 - t2
    res["frequencies_hz"] = np.asarray(fem.GetEigenFrequenciesHz(), float)
    if any(r["marker"] == "node" for r in runs):
        # the same model with its node coordinates relative to the pin center: the body frame origin
        # sits on the (clamped) pin face, so the joint can use the frame node itself
        fem2 = FEMinterface()
        fem2.nodes = {"Position": nodes - pin_center}
        fem2.massMatrix, fem2.stiffnessMatrix = fem.massMatrix, fem.stiffnessMatrix
        fem2.modeBasis, fem2.eigenValues = fem.modeBasis, fem.eigenValues
        cms["node"] = ObjectFFRFreducedOrderInterface(fem2)
    Phi = np.asarray(cms["super"].modeBasis)                     # (3n, m)
    m = Phi.shape[1]
    res["n_modes"] = m
    tip_nodes, tip_w = d["tip_nodes"].astype(int), d["tip_weights"]
    Phi_tip = np.einsum("i,ikm->km", tip_w, Phi.reshape(-1, 3, m)[tip_nodes])
    res["pin_modal_max"] = float(np.abs(Phi.reshape(-1, 3, m)[pin]).max())
    gravity = [float(v) for v in d["gravity"]]
    position = np.asarray(d["position"], float)                # world position of the geometry origin
    w_pin = np.full(len(pin), 1.0 / len(pin))
    row_sums = np.asarray(fem.massMatrix.sum(axis=1)).ravel()[0::3]     # (1ᵀ M_s)_i, the x rows
    total_mass = float(row_sums.sum())
    com_w = row_sums / total_mass
    com_nodes = np.unique(np.linspace(0, len(nodes) - 1, 120).astype(int))
    Phi3 = Phi.reshape(-1, 3, m)
    A_com = np.vstack([np.ones(len(com_nodes)), nodes[com_nodes].T,
                       Phi3[com_nodes].reshape(len(com_nodes), -1).T])          # (4 + 3m, k)
    b_com = np.concatenate([[1.0], com_w @ nodes, np.einsum("i,ikm->km", com_w, Phi3).ravel()])
    com_wr = np.linalg.lstsq(A_com, b_com, rcond=None)[0]
    res["com_marker_residual"] = float(np.abs(A_com @ com_wr - b_com).max() / np.abs(b_com).max())
    offset = pin_center - w_pin @ nodes[pin]                   # weighted node mean -> the pin center

    for run in runs:
        tag, dt, kind = run["tag"], float(run["dt"]), run["marker"]
        shift = pin_center if kind == "node" else np.zeros(3)  # frame origin in the geometry frame
        x_tip = tip_w @ nodes[tip_nodes] - shift
        n_steps = int(round(float(d["t_end"]) / dt))
        SC = exu.SystemContainer()
        mbs = SC.AddSystem()
        ta = time.perf_counter()
        exact_gravity = run.get("gravity", "mass") == "com"
        obj = cms[kind].AddObjectFFRFreducedOrder(mbs, positionRef=list(position + shift),
                                                  gravity=[0.0, 0.0, 0.0] if exact_gravity else gravity)
        oFFRF, nRigid, nModal = obj["oFFRFreducedOrder"], obj["nRigidBody"], obj["nGenericODE2"]
        if exact_gravity:
            # m g at the deformed center of mass R + A (s0 + I3 q)/m: a position marker whose node
            # weights reproduce Σw = 1, Σw x̄ = s0/m and Σw Φ = I3/m exactly (the consistent nodal
            # masses (1ᵀM_s)_i/m on all nodes would too, but a 5387-node marker is slow)
            mCom = mbs.AddMarker(eii.MarkerSuperElementPosition(bodyNumber=oFFRF, meshNodeNumbers=com_nodes.tolist(),
                                                                weightingFactors=com_wr.tolist()))
            mbs.AddLoad(eii.LoadForceVector(markerNumber=mCom, loadVector=list(total_mass * np.asarray(gravity))))
        oGround = mbs.AddObject(eii.ObjectGround(referencePosition=[0.0, 0.0, 0.0]))
        mGround = mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=oGround, localPosition=list(position + pin_center)))
        if kind == "super":
            mPin = mbs.AddMarker(eii.MarkerSuperElementRigid(bodyNumber=oFFRF, meshNodeNumbers=pin.tolist(),
                                                             weightingFactors=w_pin.tolist(), offset=list(offset)))
        else:
            mPin = mbs.AddMarker(eii.MarkerNodeRigid(nodeNumber=nRigid))
        mbs.AddObject(eii.ObjectJointRevoluteZ(markerNumbers=[mGround, mPin]))
        mTip = mbs.AddMarker(eii.MarkerSuperElementPosition(bodyNumber=oFFRF, meshNodeNumbers=tip_nodes.tolist(),
                                                            weightingFactors=tip_w.tolist()))
        kw = dict(writeToFile=False, storeInternal=True)
        OV = exu.OutputVariableType
        sTip = mbs.AddSensor(eii.SensorMarker(markerNumber=mTip, outputVariableType=OV.Position, **kw))
        sR = mbs.AddSensor(eii.SensorNode(nodeNumber=nRigid, outputVariableType=OV.Position, **kw))
        sA = mbs.AddSensor(eii.SensorNode(nodeNumber=nRigid, outputVariableType=OV.RotationMatrix, **kw))
        sq = mbs.AddSensor(eii.SensorNode(nodeNumber=nModal, outputVariableType=OV.Coordinates, **kw))
        tb = time.perf_counter()
        mbs.Assemble()
        tc = time.perf_counter()
        ss = exu.SimulationSettings()
        ti = ss.timeIntegration
        ti.endTime, ti.numberOfSteps = float(d["t_end"]), n_steps
        ga = ti.generalizedAlpha
        ga.spectralRadius = float(d["rho_inf"])
        ga.useIndex2Constraints, ga.useNewmark, ga.computeInitialAccelerations = False, False, True
        nt = ti.newton
        nt.relativeTolerance, nt.absoluteTolerance = float(run["rel_tol"]), float(run["abs_tol"])
        nt.residualMode = int(run.get("residual_mode", 0))
        nt.useModifiedNewton = bool(run.get("modified_newton", True))
        nt.modifiedNewtonJacUpdatePerStep = bool(run.get("jac_per_step", False))
        ti.verboseMode, ti.stepInformation = 0, 0
        ss.solution.file.write = False
        ss.solution.sensors.writePeriod = dt
        ss.parallel.numberOfThreads = 1
        solver = exu.MainSolverImplicitSecondOrder()
        td = time.perf_counter()
        ok = solver.SolveSystem(mbs, ss)
        te = time.perf_counter()
        if not ok:
            raise RuntimeError(f"Exudyn SolveDynamic failed at dt = {dt} ({tag})")
        tip, R, A, q = (mbs.GetSensorStoredData(s_) for s_ in (sTip, sR, sA, sq))
        Am = A[:, 1:].reshape(-1, 3, 3)
        res[f"{tag}_t"] = tip[:, 0]
        res[f"{tag}_tip"] = tip[:, 1:]
        res[f"{tag}_tip_rebuilt"] = R[:, 1:] + np.einsum("nij,nj->ni", Am, x_tip + q[:, 1:] @ Phi_tip.T)
        res[f"{tag}_rigid_tip"] = R[:, 1:] + Am @ x_tip
        res[f"{tag}_q"] = q[:, 1:]
        res[f"{tag}_t_build"], res[f"{tag}_t_assemble"], res[f"{tag}_t_solve"] = tb - ta, tc - tb, te - td
        res[f"{tag}_newton_steps"] = int(solver.it.newtonStepsCount)
        res[f"{tag}_jacobians"] = int(solver.it.newtonJacobiCount)
        res[f"{tag}_steps"] = int(solver.it.currentStepIndex) if hasattr(solver.it, "currentStepIndex") else n_steps
    res["exudyn_version"] = np.array(exu.__version__)
    res["numpy_version"] = np.array(np.__version__)
    np.savez(out, **res)


def worker_eom(inp: str, out: str):
    """Exudyn's mass matrix and ODE2 right-hand side of the free body (frame on the pin face, no
    joint) at a few random states, with its LoadMassProportional gravity ("mass") and with m·g
    at the deformed-COM marker ("com"): the equations of motion to compare with ours."""
    import exudyn as exu
    import exudyn.itemInterface as eii
    from exudyn.FEM import HCBstaticModeSelection, ObjectFFRFreducedOrderInterface

    d = np.load(inp, allow_pickle=False)
    nodes = d["nodes"] - d["pin_center"]
    fem = exudyn_fem(d, nodes)
    fem.ComputeHurtyCraigBamptonModes(boundaryNodesList=[d["pin_nodes"].astype(int)], nEigenModes=int(d["n_modes"]),
                                      useSparseSolver=True, computationMode=HCBstaticModeSelection.RBE2)
    cms = ObjectFFRFreducedOrderInterface(fem)
    Phi = np.asarray(cms.modeBasis)
    m = Phi.shape[1]
    g = [float(v) for v in d["gravity"]]
    row_sums = np.asarray(fem.massMatrix.sum(axis=1)).ravel()[0::3]
    mass = float(row_sums.sum())
    rng = np.random.default_rng(1)
    states = []
    for k in range(4):
        p = rng.normal(size=4)
        p /= np.linalg.norm(p)
        x = np.concatenate([rng.normal(size=3), p, 1e-3 * rng.normal(size=m)])
        v = np.concatenate([rng.normal(size=3), rng.normal(size=4), 0.1 * rng.normal(size=m)])
        v[3:7] -= p * (p @ v[3:7])                                 # pᵀṗ = 0
        if k == 1:
            v[7:] = 0.0                                            # q ≠ 0, q̇ = 0
        if k == 2:
            x[7:] = 0.0                                            # q = 0, q̇ ≠ 0
        if k == 3:
            v[3:7] = 0.0                                           # no rotation rate
        states.append((x, v))
    res = {"Phi": Phi}
    for gravity in ("mass", "com"):
        SC = exu.SystemContainer()
        mbs = SC.AddSystem()
        obj = cms.AddObjectFFRFreducedOrder(mbs, positionRef=[0.0, 0.0, 0.0], gravity=g if gravity == "mass" else [0.0, 0.0, 0.0])
        if gravity == "com":
            allw = row_sums / mass
            mk = mbs.AddMarker(eii.MarkerSuperElementPosition(bodyNumber=obj["oFFRFreducedOrder"],
                                                              meshNodeNumbers=list(range(len(nodes))), weightingFactors=allw.tolist()))
            mbs.AddLoad(eii.LoadForceVector(markerNumber=mk, loadVector=list(mass * np.asarray(g))))
        mbs.Assemble()
        ss = exu.SimulationSettings()
        ss.solution.file.write = False
        solver = exu.MainSolverImplicitSecondOrder()
        solver.InitializeSolver(mbs, ss)
        ref = np.concatenate([np.zeros(3), [1.0, 0.0, 0.0, 0.0], np.zeros(m)])   # Exudyn stores x − x_ref
        for k, (x, v) in enumerate(states):
            mbs.systemData.SetODE2Coordinates(list(x - ref), exu.ConfigurationType.Current)
            mbs.systemData.SetODE2Coordinates_t(list(v), exu.ConfigurationType.Current)
            solver.ComputeMassMatrix(mbs)
            solver.ComputeODE2RHS(mbs)
            res[f"x{k}"], res[f"v{k}"] = x, v
            res[f"{gravity}_M{k}"] = np.array(solver.GetSystemMassMatrix())
            res[f"{gravity}_f{k}"] = np.array(solver.GetSystemResidual())[:7 + m]
        solver.FinalizeSolver(mbs, ss)
    res["n_states"] = len(states)
    np.savez(out, **res)


def check_eom(python, data: dict, tmp: Path, fe, rom, scene):
    """Our M and f against Exudyn's at the same states (coordinates mapped by q_ours = T q_exu,
    T = Φ_oursᵀ M Φ_exu; rows of the Euler parameters compared up to their component along p,
    which the normalisation constraint absorbs)."""
    import scipy.sparse as sp
    from multibody.model import build_model
    from multibody.rotations import G_bar, cross, rotation_matrix
    np.savez(tmp / "eom_in.npz", **data)
    exudyn_worker(python, "--worker-eom", tmp / "eom_in.npz", tmp / "eom_out.npz")
    z = np.load(tmp / "eom_out.npz", allow_pickle=False)
    M = sp.kron(fe.M_s, sp.identity(3), format="csr")
    T = rom.modes.T @ (M @ z["Phi"])
    m = T.shape[0]
    span = float(np.abs(z["Phi"] - rom.modes @ T).max() / np.abs(z["Phi"]).max())
    model = build_model(scene, {"rod": rom})
    sys_ = model.system
    I3 = np.asarray(rom.invariants["I3"], float).reshape(3, -1)
    C = np.eye(7 + m)
    C[7:, 7:] = T
    g = np.asarray(scene.data["scene"]["gravity"], float)
    out = {"mode_span_residual": span, "cases": ["q, q̇, ω random", "q̇ = 0", "q = 0", "ω = 0"]}
    for gravity in ("mass", "com"):
        dM, df, dp, dtau = [], [], [], []
        for k in range(int(z["n_states"])):
            xe, ve = z[f"x{k}"], z[f"v{k}"]
            Mo, fo = sys_.mass_and_forces(C @ xe, C @ ve, 0.0)
            pp = xe[3:7]
            P = np.eye(7 + m)
            P[3:7, 3:7] -= np.outer(pp, pp)
            Me, fe_ = z[f"{gravity}_M{k}"], z[f"{gravity}_f{k}"]
            dM.append(float(np.abs(P @ (Me - C.T @ Mo @ C) @ P).max() / np.abs(Me).max()))
            d = P @ (fe_ - C.T @ fo)
            df.append(float(np.abs(d).max() / np.abs(fe_).max()))
            # the gravity torque of the elastic shift of the first moment, (I3 q) × Aᵀg, in the p rows
            q = T @ xe[7:]
            term = P[3:7, 3:7] @ (2.0 * G_bar(pp).T @ cross(I3 @ q, rotation_matrix(pp).T @ g))
            scale = np.abs(P[3:7, 3:7] @ fe_[3:7]).max()
            dp.append(float(np.abs(d[3:7]).max() / scale))
            dtau.append(float(np.abs(d[3:7] + term).max() / scale))
        out[gravity] = {"M_rel_diff": dM, "f_rel_diff": df, "p_rows_rel_diff": dp, "p_rows_rel_diff_with_term": dtau}
    return out


# ================================================================ driver (project .venv)

def scene_for(dt: float, rho_inf: float, tol: float):
    import tomllib

    from contracts.scene import scene_from_dict
    raw = tomllib.loads(SCENE.read_text())
    raw["solver"].update({"method": "generalized-alpha", "dt": dt, "rho_inf": rho_inf, "tol": tol})
    return scene_from_dict(raw, base_dir=SCENE.parent, source=str(SCENE))


def tip_weights(fe):
    """Nodes and P2 (or P1) shape-function values of the cell holding TIP (geometry frame)."""
    from contracts.p2_tetrahedron import basis
    from multibody.point_location import barycentric
    lam = barycentric(fe.nodes[fe.cells[:, :4]], TIP)
    best = int(np.argmax(lam.min(axis=1)))
    return fe.cells[best].astype(np.int64), basis(lam[best], fe.order), float(lam[best].min())


def export_fe(fe, path: Path, n_modes: int, t_end, rho_inf, gravity, position):
    """The FE model for the worker; `runs` is added per round by write_runs."""
    import scipy.sparse as sp
    M = sp.kron(fe.M_s, sp.identity(3), format="csr")            # dof 3i+k, as in ffrf
    K = fe.K.tocsr()
    pin = fe.interfaces["pin"]
    tn, tw, lam_min = tip_weights(fe)
    data = dict(nodes=fe.nodes, M_data=M.data, M_indices=M.indices, M_indptr=M.indptr,
                K_data=K.data, K_indices=K.indices, K_indptr=K.indptr,
                pin_nodes=np.asarray(pin.nodes, np.int64), pin_center=np.asarray(pin.center, float),
                tip_nodes=tn, tip_weights=tw, n_modes=n_modes, t_end=t_end, rho_inf=rho_inf,
                gravity=np.asarray(gravity, float), position=np.asarray(position, float))
    return data, lam_min, float(abs(M - M.T).max()), float(abs(K - K.T).max())


def write_runs(data: dict, runs: list, path: Path):
    np.savez(path, runs=np.array(json.dumps(runs)), **data)


# Exudyn configurations, each run at every dt (Newton: Exudyn's defaults, residual based)
EXUDYN_VARIANTS = {
    "std": {"marker": "super", "gravity": "mass",
            "label": "MarkerSuperElementRigid on the 105 pin nodes, LoadMassProportional gravity"},
    "node": {"marker": "node", "gravity": "mass",
             "label": "frame on the pin face, joint on MarkerNodeRigid (the pin face does not deform)"},
    "exact": {"marker": "super", "gravity": "com",
              "label": "as std, gravity as m·g at a marker on the deformed center of mass (our gravity model, exact for the 8 modes)"},
}


def exudyn_runs(dts, rel_tol, abs_tol, variants, reference_dt=None):
    runs = []
    for i, dt in enumerate(dts):
        for v in variants:
            spec = {k: w for k, w in EXUDYN_VARIANTS[v].items() if k != "label"}
            runs.append({"tag": f"{v}{i}", "dt": dt, "rel_tol": rel_tol, "abs_tol": abs_tol, "residual_mode": 0, **spec})
    if reference_dt:
        runs.append({"tag": "ref", "dt": reference_dt, "rel_tol": rel_tol, "abs_tol": abs_tol, "residual_mode": 0,
                     "marker": "node", "gravity": "com"})
    return runs


def our_tol(dt: float, tol_ms: float) -> float:
    """Our Newton test is on |Δx|, and a position increment δ leaves an acceleration error
    β'δ ~ δ/h²: the tolerance that keeps the Newton error below the time error scales with h²."""
    return tol_ms * (dt / 1e-3) ** 2


def run_ours(dt, rho_inf, tol, roms, profile_to=None):
    import multibody.simulate as msim
    from multibody.generalized_alpha import GeneralizedAlpha
    counts = {"iterations": 0, "steps": 0}

    class Counting(GeneralizedAlpha):     # counts only; the integrator is the project's own
        def advance(self, s, k, T, X, V, L):
            r = super().advance(s, k, T, X, V, L)
            counts["iterations"] += int(self.iterations.sum())
            counts["steps"] += k
            return r

    scene = scene_for(dt, rho_inf, tol)
    saved, msim.GeneralizedAlpha = msim.GeneralizedAlpha, Counting
    try:
        with BusyMeter() as bm:
            t0 = time.perf_counter()
            if profile_to is None:
                h = msim.simulate(scene, roms)
            else:
                import cProfile
                prof = cProfile.Profile()
                h = prof.runcall(msim.simulate, scene, roms)
                prof.dump_stats(profile_to)
            wall = time.perf_counter() - t0
    finally:
        msim.GeneralizedAlpha = saved
    b = h.bodies[0]
    rom = roms["rod"]
    x_tip = TIP - np.asarray(rom.frame["origin_in_geometry"], float)
    rigid = b.R + np.einsum("nij,j->ni", b.A, x_tip)
    return {"wall": wall, "busy": bm.others, "t": h.t, "tip": h.sensors["tip"], "rigid_tip": rigid, "tol": tol,
            "energy": h.energy["total"], "residual": float(np.max(h.constraint_residual)), **counts}


def exudyn_worker(python, mode: str, inp: Path, out: Path):
    """This file run by the Exudyn venv's python in `mode` (--worker, --worker-eom), single-threaded,
    without our PYTHONPATH; its failure ends the benchmark."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    env.pop("PYTHONPATH", None)
    p = subprocess.run([str(python), str(Path(__file__).resolve()), mode, str(inp), str(out)],
                       capture_output=True, text=True, env=env, cwd=str(inp.parent))
    if p.returncode != 0:
        sys.stderr.write(p.stdout[-4000:] + p.stderr[-4000:])
        raise SystemExit(f"bench: the Exudyn worker ({mode}) failed (exit {p.returncode})")


def run_exudyn(python, inp: Path, out: Path):
    with BusyMeter() as bm:
        exudyn_worker(python, "--worker", inp, out)
    with np.load(out, allow_pickle=False) as z:
        r = {k: z[k] for k in z.files}
    r["process_wall"], r["busy"] = bm.wall_s, bm.others
    return r


def _on_grid(t_ref, t, y):
    """y sampled at t, picked at the times t_ref (t must contain them)."""
    idx = np.clip(np.searchsorted(t, t_ref), 1, len(t) - 1)
    idx = np.where(np.abs(t[idx - 1] - t_ref) < np.abs(t[idx] - t_ref), idx - 1, idx)     # the nearest sample
    if np.max(np.abs(t[idx] - t_ref)) > 1e-8:
        raise SystemExit("bench: time grids do not nest")
    return y[idx]


def tip_difference(t_a, tip_a, t_b, tip_b):
    """max |tip_a − tip_b| on the coarser of the two grids."""
    if len(t_a) <= len(t_b):
        return float(np.max(np.linalg.norm(tip_a - _on_grid(t_a, t_b, tip_b), axis=1)))
    return float(np.max(np.linalg.norm(_on_grid(t_b, t_a, tip_a) - tip_b, axis=1)))


def profile_summary(stats_file: str, top: int = 22) -> str:
    import io
    import pstats
    s = io.StringIO()
    st = pstats.Stats(stats_file, stream=s)
    st.sort_stats("tottime").print_stats(top)
    return s.getvalue()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--worker", nargs=2, metavar=("IN", "OUT"), help=argparse.SUPPRESS)
    ap.add_argument("--worker-eom", nargs=2, metavar=("IN", "OUT"), help=argparse.SUPPRESS)
    ap.add_argument("--dt", type=float, nargs="+", default=[1e-3, 1e-4])
    ap.add_argument("--rounds", type=int, default=3, help="timed repetitions, ours and Exudyn's alternating")
    ap.add_argument("--rho-inf", type=float, default=0.9)
    ap.add_argument("--tol", type=float, default=1e-12,
                    help="our Newton tolerance at dt = 1e-3 (error estimate θ/(1−θ) max |Δx| <= tol·max(1,|x|)), scaled by (dt/1e-3)²")
    ap.add_argument("--exudyn-rel-tol", type=float, default=1e-8, help="Exudyn newton.relativeTolerance (its default)")
    ap.add_argument("--exudyn-abs-tol", type=float, default=1e-10, help="Exudyn newton.absoluteTolerance (its default)")
    ap.add_argument("--variants", nargs="+", default=list(EXUDYN_VARIANTS), choices=list(EXUDYN_VARIANTS))
    ap.add_argument("--reference-dt", type=float, default=1e-5,
                    help="a converged reference: Exudyn with our gravity model at this dt, once (0: none)")
    ap.add_argument("--exudyn-python", default=str(DEFAULT_EXUDYN_PYTHON),
                    help=f"the python of a venv with Exudyn (default: {EXUDYN_VENV}/bin/python, see the docstring)")
    ap.add_argument("--profile", action="store_true", help="cProfile of multibody.simulate at the first dt")
    ap.add_argument("--max-wait", type=float, default=1800.0, help="s to wait for other bench/ jobs")
    ap.add_argument("--code-label", help="how to name the code under test (default: git state of this checkout)")
    ap.add_argument("--json", help="write the raw results here")
    ap.add_argument("--keep", action="store_true", help="keep the temporary directory")
    args = ap.parse_args(argv)
    if args.worker:
        return worker(*args.worker)
    if args.worker_eom:
        return worker_eom(*args.worker_eom)
    exudyn_python = os.path.abspath(args.exudyn_python)    # the workers run in a temporary directory
    if not os.path.isfile(exudyn_python):
        raise SystemExit(f"bench: no Exudyn python at {exudyn_python}: make it with `python3 -m venv {EXUDYN_VENV} && "
                         f"{EXUDYN_VENV}/bin/pip install exudyn numpy scipy` or give --exudyn-python")

    sys.path.insert(0, str(ROOT))
    from contracts.cache import cache_path
    from ffrf.pipeline import built_inputs
    from ffrf.simulation import simulate_scene
    from contracts.progress import Progress
    from contracts.rom import read_rom
    from preprocess import read_fe_body

    tmp = Path(tempfile.mkdtemp(prefix="ffrf-exudyn-"))
    rho = args.rho_inf
    wait_for_other_jobs(args.max_wait)

    # -- whole pipeline, once, on a fresh build directory
    say("whole ffrf pipeline (preprocess, reduce, simulate, results) on a fresh build dir ...")
    scene = scene_for(args.dt[0], rho, our_tol(args.dt[0], args.tol))
    prog = Progress(enabled=False)
    with BusyMeter() as bm:
        t0 = time.perf_counter()
        summary = simulate_scene(scene, tmp / "out", build_dir=tmp / "build", progress=prog)
        t_pipeline = time.perf_counter() - t0
    pipeline = {"wall_s": t_pipeline, "stage_s": dict(prog.times), "busy": bm.others, "steps": summary["steps"]}
    fe_hash, rom_hash = built_inputs(scene, scene.body("rod"))
    fe = read_fe_body(cache_path(tmp / "build", "rod", fe_hash, "fe"))
    roms = {"rod": read_rom(cache_path(tmp / "build", "rod", rom_hash, "rom"))}
    b = scene.body("rod")
    data, lam_min, asym_M, asym_K = export_fe(fe, tmp / "in.npz", b["reduction"]["modes"], scene.data["scene"]["t_end"],
                                              rho, scene.data["scene"]["gravity"], b["position"])
    say(f"FE model: {len(fe.nodes)} nodes, {3 * len(fe.nodes)} dofs, {len(fe.cells)} P{fe.order} cells, "
        f"pin {len(fe.interfaces['pin'].nodes)} nodes; tip cell min barycentric {lam_min:.3g}")

    say("equations of motion, ours against Exudyn's, at random states ...")
    eom = check_eom(exudyn_python, data, tmp, fe, roms["rod"], scene)
    say(f"  f rel. diff, LoadMassProportional: {max(eom['mass']['f_rel_diff']):.2g}, deformed-COM gravity: "
        f"{max(eom['com']['f_rel_diff']):.2g}")
    ours = {i: [] for i in range(len(args.dt))}
    exu = []
    for r in range(args.rounds):
        wait_for_other_jobs(args.max_wait)
        for i, dt in enumerate(args.dt):
            say(f"round {r + 1}/{args.rounds}: ffrf dt = {dt:g} (tol {our_tol(dt, args.tol):g}) ...")
            ours[i].append(run_ours(dt, rho, our_tol(dt, args.tol), roms))
            say(f"  ffrf {ours[i][-1]['wall']:.3f} s, {ours[i][-1]['iterations'] / ours[i][-1]['steps']:.2f} "
                f"Newton iterations/step, others kept {ours[i][-1]['busy']:.2f} cores busy")
        runs = exudyn_runs(args.dt, args.exudyn_rel_tol, args.exudyn_abs_tol, args.variants,
                           args.reference_dt if r == 0 else None)
        write_runs(data, runs, tmp / "in.npz")
        say(f"round {r + 1}/{args.rounds}: Exudyn ({len(runs)} runs{', with the reference' if r == 0 and args.reference_dt else ''}) ...")
        exu.append(run_exudyn(exudyn_python, tmp / "in.npz", tmp / f"exu{r}.npz"))
        say("  Exudyn solve " + ", ".join(f"{q['tag']} {exu[-1][q['tag'] + '_t_solve']:.3f} s" for q in runs)
            + f", others kept {exu[-1]['busy']:.2f} cores busy")

    extra = []                                    # untimed-for-the-goal accuracy rows: ours at the scene's default tol
    for i, dt in enumerate(args.dt):
        if our_tol(dt, args.tol) != args.tol:
            say(f"ffrf dt = {dt:g} at the scene's default tol {args.tol:g} (accuracy only) ...")
            extra.append((i, run_ours(dt, rho, args.tol, roms)))

    prof_txt = None
    if args.profile:
        say(f"cProfile of multibody.simulate at dt = {args.dt[0]:g} ...")
        po = run_ours(args.dt[0], rho, our_tol(args.dt[0], args.tol), roms, profile_to=str(tmp / "ours.prof"))
        prof_txt = f"profiled wall {po['wall']:.2f} s\n" + profile_summary(str(tmp / "ours.prof"))

    e0 = exu[0]
    ref = ("ref_t" in e0 and {"t": e0["ref_t"], "tip": e0["ref_tip"], "defl": e0["ref_tip"] - e0["ref_rigid_tip"]}) or None
    rows, accuracy = [], []
    for i, dt in enumerate(args.dt):
        o = ours[i][0]
        ow = [x["wall"] for x in ours[i]]
        defl = float(np.max(np.linalg.norm(o["tip"] - o["rigid_tip"], axis=1)))
        row = {"dt": dt, "steps": o["steps"], "ours_tol": o["tol"], "ours_sim_s_min": min(ow),
               "ours_sim_s_median": statistics.median(ow), "ours_newton_per_step": o["iterations"] / o["steps"],
               "ours_busy_max": max(x["busy"] for x in ours[i]),
               "ours_energy_drift_J": float(o["energy"][-1] - o["energy"][0]),
               "ours_max_constraint_residual": o["residual"], "max_deflection_m": defl,
               "max_tip_displacement_m": float(np.max(np.linalg.norm(o["tip"] - o["tip"][0], axis=1))), "exudyn": {}}
        for v in args.variants:
            tag = f"{v}{i}"
            es = [float(e[f"{tag}_t_assemble"] + e[f"{tag}_t_solve"]) for e in exu]
            d_tip = tip_difference(o["t"], o["tip"], e0[f"{tag}_t"], e0[f"{tag}_tip"])
            row["exudyn"][v] = {"sim_s_min": min(es), "sim_s_median": statistics.median(es),
                                "ratio_ours_over_exudyn": min(ow) / min(es),
                                "newton_per_step": int(e0[f"{tag}_newton_steps"]) / int(e0[f"{tag}_steps"]),
                                "jacobians": int(e0[f"{tag}_jacobians"]),
                                "max_tip_difference_m": d_tip, "tip_difference_rel_deflection": d_tip / defl,
                                "marker_vs_rebuilt_m": float(np.max(np.abs(e0[f"{tag}_tip"] - e0[f"{tag}_tip_rebuilt"])))}
            if ref:
                err = tip_difference(e0[f"{tag}_t"], e0[f"{tag}_tip"], ref["t"], ref["tip"])
                accuracy.append({"who": f"Exudyn {v}", "dt": dt, "tol": f"rel {args.exudyn_rel_tol:g}",
                                 "max_tip_error_m": err, "rel_deflection": err / defl})
        rows.append(row)
        if ref:
            err = tip_difference(o["t"], o["tip"], ref["t"], ref["tip"])
            accuracy.append({"who": "ffrf", "dt": dt, "tol": f"{o['tol']:g}", "max_tip_error_m": err, "rel_deflection": err / defl})
    for i, x in extra:
        row = rows[i]
        row["default_tol_run"] = {"tol": x["tol"], "wall_s": x["wall"], "newton_per_step": x["iterations"] / x["steps"]}
        for v in args.variants:
            tag = f"{v}{i}"
            d_tip = tip_difference(x["t"], x["tip"], e0[f"{tag}_t"], e0[f"{tag}_tip"])
            row["default_tol_run"][f"tip_difference_rel_deflection_{v}"] = d_tip / row["max_deflection_m"]
        if ref:
            err = tip_difference(x["t"], x["tip"], ref["t"], ref["tip"])
            accuracy.append({"who": "ffrf", "dt": args.dt[i], "tol": f"{x['tol']:g}", "max_tip_error_m": err,
                             "rel_deflection": err / row["max_deflection_m"]})
    result = {
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "machine": {"cpu": cpu_model(), "cores": os.cpu_count(), "platform": platform.platform(),
                    "python_ours": platform.python_version(), "numpy_ours": np.__version__},
        "exudyn_version": str(e0["exudyn_version"]), "exudyn_numpy": str(e0["numpy_version"]),
        "git": args.code_label or repo_commit(),
        "command": command_line(__file__, argv),
        "model": {"nodes": int(len(fe.nodes)), "dofs": int(3 * len(fe.nodes)), "cells": int(len(fe.cells)),
                  "order": int(fe.order), "pin_nodes": int(len(fe.interfaces["pin"].nodes)),
                  "modes": int(roms["rod"].n_modes), "M_asymmetry": asym_M, "K_asymmetry": asym_K},
        "frequencies_hz": {"ours": roms["rod"].frequencies_hz.tolist(), "exudyn": e0["frequencies_hz"].tolist()},
        "exudyn_pin_modal_max": float(e0["pin_modal_max"]),
        "exudyn_com_marker_residual": float(e0["com_marker_residual"]),
        "settings": {"rho_inf": rho, "ours_tol_at_1ms": args.tol, "exudyn_rel_tol": args.exudyn_rel_tol,
                     "exudyn_abs_tol": args.exudyn_abs_tol, "t_end": scene.data["scene"]["t_end"], "rounds": args.rounds,
                     "reference_dt": args.reference_dt, "variants": {v: EXUDYN_VARIANTS[v]["label"] for v in args.variants}},
        "pipeline_ours": pipeline,
        "pipeline_exudyn": {k: [float(e[k]) for e in exu] for k in ("t_import", "t_modes", "t_cms", "process_wall")},
        "exudyn_busy_max": max(float(e["busy"]) for e in exu),
        "reference": ref and {"dt": args.reference_dt, "solve_s": float(e0["ref_t_solve"]),
                              "max_deflection_m": float(np.max(np.linalg.norm(ref["defl"], axis=1)))},
        "rows": rows, "accuracy": accuracy, "eom_check": eom,
    }
    if prof_txt:
        result["profile_top"] = prof_txt
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1))
    print(markdown(result))
    if prof_txt:
        print("\n```\n" + prof_txt.strip() + "\n```")
    if not args.keep:
        import shutil
        shutil.rmtree(tmp, ignore_errors=True)
    else:
        say(f"kept {tmp}")


def markdown(r: dict) -> str:
    s = r["settings"]
    vs = list(s["variants"])
    lines = [f"{r['date']}, {r['machine']['cpu']} ({r['machine']['cores']} cores), Exudyn {r['exudyn_version']} "
             f"(numpy {r['exudyn_numpy']}), ours numpy {r['machine']['numpy_ours']}, git {r['git']}; "
             f"others kept at most {max(w['ours_busy_max'] for w in r['rows']):.2f} cores busy during our runs, "
             f"{r['exudyn_busy_max']:.2f} during Exudyn's.",
             f"Model: {r['model']['nodes']} nodes / {r['model']['dofs']} dofs, {r['model']['cells']} P{r['model']['order']} "
             f"tetrahedra, pin face {r['model']['pin_nodes']} nodes, {r['model']['modes']} Craig–Bampton modes; "
             f"ρ∞ = {s['rho_inf']}, t_end = {s['t_end']} s; Newton: ours θ/(1−θ) max|Δx| ≤ tol·max(1,|x|) with tol = "
             f"{s['ours_tol_at_1ms']:g}·(dt/1e-3)², Exudyn residual based, relativeTolerance {s['exudyn_rel_tol']:g}, "
             f"absoluteTolerance {s['exudyn_abs_tol']:g} (its defaults); wall times: min of {s['rounds']} rounds.",
             "Exudyn variants: " + "; ".join(f"**{v}**: {s['variants'][v]}" for v in vs) + ".",
             "",
             "| dt (s) | steps | our tol | our sim (s) | Newton it./step ours | "
             + " | ".join(f"Exudyn {v} (s)" for v in vs) + " | ratio ours/Exudyn std | Newton it./step Exudyn std | "
             + " | ".join(f"tip diff. vs Exudyn {v}" for v in vs) + " |",
             "| " + " | ".join(["---"] * (7 + 2 * len(vs))) + " |"]
    for w in r["rows"]:
        ex = w["exudyn"]
        std = ex.get("std", next(iter(ex.values())))
        lines.append(f"| {w['dt']:g} | {w['steps']} | {w['ours_tol']:g} | {w['ours_sim_s_min']:.2f} | {w['ours_newton_per_step']:.2f} | "
                     + " | ".join(f"{ex[v]['sim_s_min']:.3f}" for v in vs)
                     + f" | {std['ratio_ours_over_exudyn']:.2f} | {std['newton_per_step']:.2f} | "
                     + " | ".join(f"{100 * ex[v]['tip_difference_rel_deflection']:.2g} %" for v in vs) + " |")
    lines.append("")
    lines.append("Tip difference: max over t of |tip_ours − tip_Exudyn|, relative to the max elastic tip deflection "
                 + ", ".join(f"{1e3 * w['max_deflection_m']:.3f} mm (dt {w['dt']:g})" for w in r["rows"])
                 + "; the tip itself travels " + f"{r['rows'][0]['max_tip_displacement_m']:.3f} m.")
    for w in r["rows"]:
        if "default_tol_run" in w:
            x = w["default_tol_run"]
            lines.append(f"At dt {w['dt']:g} with the scene's default tol {x['tol']:g}: {x['wall_s']:.2f} s, "
                         f"{x['newton_per_step']:.2f} it./step, tip diff. vs Exudyn "
                         + ", ".join(f"{k.rsplit('_', 1)[1]} {100 * v:.2g} %" for k, v in x.items() if k.startswith("tip_")) + ".")
    if r.get("accuracy"):
        ref = r["reference"]
        lines += ["", f"Error against a converged reference (Exudyn, our gravity model, dt = {ref['dt']:g}, "
                      f"{ref['solve_s']:.0f} s; max deflection {1e3 * ref['max_deflection_m']:.3f} mm):", "",
                  "| who | dt (s) | tol | max tip error (m) | rel. to max deflection |", "| --- | --- | --- | --- | --- |"]
        for a in r["accuracy"]:
            lines.append(f"| {a['who']} | {a['dt']:g} | {a['tol']} | {a['max_tip_error_m']:.3g} | {100 * a['rel_deflection']:.3g} % |")
    if r.get("eom_check"):
        q = r["eom_check"]
        lines += ["", "Equations of motion at 4 random states (" + "; ".join(q["cases"]) + "), max |Exudyn − ours| / max |Exudyn| "
                  f"(mode spans agree to {q['mode_span_residual']:.1g}):"]
        for gname, label in (("mass", "LoadMassProportional"), ("com", "m·g at the deformed COM")):
            w = q[gname]
            lines.append(f"- {label}: mass matrix " + ", ".join(f"{v:.1g}" for v in w["M_rel_diff"]) + "; forces "
                         + ", ".join(f"{v:.1g}" for v in w["f_rel_diff"]) + "; Euler-parameter (rotation) rows alone "
                         + ", ".join(f"{v:.1g}" for v in w["p_rows_rel_diff"])
                         + ("; those rows once Exudyn's are given our elastic gravity torque 2Ḡᵀ((I3 q) × Aᵀg): "
                            + ", ".join(f"{v:.1g}" for v in w["p_rows_rel_diff_with_term"]) if gname == "mass" else ""))
    p, e = r["pipeline_ours"], r["pipeline_exudyn"]
    st = ", ".join(f"{k} {v:.2f}" for k, v in p["stage_s"].items())
    lines += ["",
              f"Whole ffrf pipeline at dt = {r['rows'][0]['dt']:g} (fresh build dir, one run): {p['wall_s']:.2f} s "
              f"(stages, s: {st}).",
              f"Exudyn from our matrices: import {min(e['t_import']):.2f} s, HCB modes {min(e['t_modes']):.2f} s, "
              f"ObjectFFRFreducedOrderInterface {min(e['t_cms']):.2f} s.",
              "Frequencies (Hz), ours: " + ", ".join(f"{f:.3f}" for f in r["frequencies_hz"]["ours"]) + "; Exudyn: "
              + ", ".join(f"{f:.3f}" for f in r["frequencies_hz"]["exudyn"]) + "."]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
