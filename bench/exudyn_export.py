#!/usr/bin/env python3
"""The ROM export to Exudyn, proved on the flexible pendulum: ffrf and Exudyn, from the file
`ffrf export --to exudyn` writes, give the same tip trajectory.

    PYTHONPATH=. .venv/bin/python bench/exudyn_export.py                     # t_end 0.5 s, dt 1e-3 and 5e-4
    PYTHONPATH=. .venv/bin/python bench/exudyn_export.py --t-end 0.2 --dt 2e-3 1e-3

Exudyn needs numpy 2 and lives in bench/.exudyn-venv (git ignores it), never in the project's
.venv; from the repository root:

    python3 -m venv bench/.exudyn-venv && bench/.exudyn-venv/bin/pip install exudyn numpy scipy

What runs
- ffrf (this process): the scene scenes/flexible_pendulum.toml with t_end shortened, its ROM
  (Craig–Bampton, 8 modes, frame on the pin face) built through the build cache, simulated by
  multibody.simulate at each dt; then `ffrf export` (ffrf.export.export_body) writes
  rod.exudyn.npz.
- Exudyn (`--worker`, bench/.exudyn-venv/bin/python running this file, without our
  PYTHONPATH): `exudyn_body` below is the recipe of docs/rom-format.md, "ROMs in other tools":
  it reads the .npz with allow_pickle=False and builds NodeRigidBodyEP + NodeGenericODE2 +
  ObjectFFRFreducedOrder from its arrays alone (no FE matrices, no FEMinterface); the revolute
  joint (ObjectJointRevoluteZ) on a MarkerSuperElementRigid with the interface 'pin''s nodes,
  weights and offset; gravity as m·g at the deformed centre of mass (MarkerSuperElementPosition
  with the export's gravity nodes and weights): LoadMassProportional on an FFRF body omits the
  gravity torque (∫ρΦ dV q) × Aᵀg, ffrf's model has it (bench/exudyn_pendulum.py, the equations
  of motion at random states). Generalized-α with the scene's ρ∞ and the same fixed dt.
- The tip: the scene's sensor point (0.5, 0, 0), both codes through the P2 shape functions of
  the cell holding it (a MarkerSuperElementPosition in Exudyn).

What is compared: the elastic tip deflection d(t) = tip − (R + A x̄_tip) (the tip minus where
the pin-face frame carries it rigidly), max over t of |d_ffrf − d_Exudyn| relative to max |d|,
at each dt; and each code's step error at dt, max |d(dt) − d(dt/2)| / max |d| (the finer dt
of the list stands in for the converged motion), and of the tip position. The codes agree
when their difference is below their step errors. (The deflection's step error exceeds the
tip's: the frame angle's phase error and the deflection's partly cancel in the tip.)
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SCENE = ROOT / "scenes" / "flexible_pendulum.toml"
EXUDYN_PYTHON = ROOT / "bench" / ".exudyn-venv" / "bin" / "python"
TIP = np.array([0.5, 0.0, 0.0])                 # geometry frame: the scene's sensor "tip"


# ============================================================== Exudyn side (bench venv)

def exudyn_body(mbs, exu, eii, d: dict, position):
    """The recipe: an ObjectFFRFreducedOrder from an `ffrf export --to exudyn` file's arrays
    `d`, its body frame origin at world point `position` (axes: world's); returns (object,
    rigid node, modal node)."""
    m = d["modeBasis"].shape[1]
    n_rigid = mbs.AddNode(eii.NodeRigidBodyEP(referenceCoordinates=list(position) + [1.0, 0.0, 0.0, 0.0]))
    n_modal = mbs.AddNode(eii.NodeGenericODE2(numberOfODE2Coordinates=m, referenceCoordinates=[0.0] * m,
                                              initialCoordinates=[0.0] * m, initialCoordinates_t=[0.0] * m))

    def container(A):
        mc = exu.MatrixContainer()
        mc.SetWithDenseMatrix(np.asarray(A), useDenseMatrix=False)
        return mc

    keys = ("mass", "inertia", "centerOfMass", "mPsiTildePsi", "mPsiTildePsiTilde", "mPhitTPsi", "mPhitTPsiTilde",
            "mXRefTildePsi", "mXRefTildePsiTilde")
    obj = mbs.AddObject(eii.ObjectFFRFreducedOrder(
        nodeNumbers=[n_rigid, n_modal], massMatrixReduced=container(d["massMatrixReduced"]),
        stiffnessMatrixReduced=container(d["stiffnessMatrixReduced"]),
        dampingMatrixReduced=container(d["dampingMatrixReduced"]), modeBasis=d["modeBasis"],
        referencePositions=d["referencePositions"], computeFFRFterms=True,
        visualization=eii.VObjectFFRFreducedOrder(show=False), **{k: d[k] for k in keys}))
    return obj, n_rigid, n_modal


def worker(inp: str, out: str):
    """Runs in the bench venv (numpy 2, exudyn); never imports ffrf."""
    import exudyn as exu
    import exudyn.itemInterface as eii

    spec = json.loads(Path(inp).read_text())
    with np.load(spec["export"], allow_pickle=False) as z:
        d = {k: z[k] for k in z.files}
    origin = np.asarray(spec["position"]) + d["frame_origin_in_geometry"]     # the body frame's world origin
    tip_nodes, tip_w = np.asarray(spec["tip_nodes"]), np.asarray(spec["tip_weights"])
    x_tip = tip_w @ d["referencePositions"].reshape(-1, 3)[tip_nodes]
    res = {}
    for i, dt in enumerate(spec["dt"]):
        SC = exu.SystemContainer()
        mbs = SC.AddSystem()
        obj, n_rigid, n_modal = exudyn_body(mbs, exu, eii, d, origin)
        pin = "interface.pin."
        m_pin = mbs.AddMarker(eii.MarkerSuperElementRigid(bodyNumber=obj, meshNodeNumbers=d[pin + "nodes"].tolist(),
                                                          weightingFactors=d[pin + "weights"].tolist(),
                                                          offset=d[pin + "offset"].tolist()))
        ground = mbs.AddObject(eii.ObjectGround())
        m_ground = mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=ground, localPosition=list(origin + d[pin + "center"])))
        mbs.AddObject(eii.ObjectJointRevoluteZ(markerNumbers=[m_ground, m_pin]))
        m_com = mbs.AddMarker(eii.MarkerSuperElementPosition(bodyNumber=obj, meshNodeNumbers=d["gravity.nodes"].tolist(),
                                                             weightingFactors=d["gravity.weights"].tolist()))
        mbs.AddLoad(eii.LoadForceVector(markerNumber=m_com, loadVector=list(float(d["mass"]) * np.asarray(spec["gravity"]))))
        m_tip = mbs.AddMarker(eii.MarkerSuperElementPosition(bodyNumber=obj, meshNodeNumbers=tip_nodes.tolist(),
                                                             weightingFactors=tip_w.tolist()))
        kw = dict(writeToFile=False, storeInternal=True)
        OV = exu.OutputVariableType
        s_tip = mbs.AddSensor(eii.SensorMarker(markerNumber=m_tip, outputVariableType=OV.Position, **kw))
        s_R = mbs.AddSensor(eii.SensorNode(nodeNumber=n_rigid, outputVariableType=OV.Position, **kw))
        s_A = mbs.AddSensor(eii.SensorNode(nodeNumber=n_rigid, outputVariableType=OV.RotationMatrix, **kw))
        mbs.Assemble()
        ss = exu.SimulationSettings()
        ti = ss.timeIntegration
        ti.endTime, ti.numberOfSteps = float(spec["t_end"]), int(round(spec["t_end"] / dt))
        ga = ti.generalizedAlpha
        ga.spectralRadius = float(spec["rho_inf"])
        ga.useIndex2Constraints, ga.useNewmark, ga.computeInitialAccelerations = False, False, True
        ti.verboseMode = 0
        ss.solution.file.write = False
        ss.solution.sensors.writePeriod = dt
        ss.parallel.numberOfThreads = 1
        t0 = time.perf_counter()
        mbs.SolveDynamic(ss)
        res[f"solve_s{i}"] = time.perf_counter() - t0
        tip, R, A = (mbs.GetSensorStoredData(s) for s in (s_tip, s_R, s_A))
        res[f"t{i}"], res[f"tip{i}"] = tip[:, 0], tip[:, 1:]
        res[f"rigid_tip{i}"] = R[:, 1:] + A[:, 1:].reshape(-1, 3, 3) @ x_tip
    res["exudyn_version"] = np.array(exu.__version__)
    np.savez(out, **res)


# ================================================================ driver (project .venv)

def scene(t_end: float, dt: float):
    import tomllib

    from contracts.scene import scene_from_dict
    raw = tomllib.loads(SCENE.read_text())
    raw["scene"]["t_end"] = t_end
    raw["solver"]["dt"] = dt
    return scene_from_dict(raw, base_dir=SCENE.parent, source=str(SCENE))


def tip_weights(rom):
    """Nodes and shape-function values of the ROM cell holding TIP."""
    from contracts.p2_tetrahedron import basis
    from multibody.point_location import barycentric
    x = TIP - np.asarray(rom.frame["origin_in_geometry"])
    lam = barycentric(rom.nodes[rom.cells[:, :4]], x)
    best = int(np.argmax(lam.min(axis=1)))
    return rom.cells[best].astype(np.int64), basis(lam[best], rom.order)


def run_ffrf(sc, roms, tip_nodes, tip_w):
    from multibody.simulate import simulate
    t0 = time.perf_counter()
    h = simulate(sc, roms)
    wall = time.perf_counter() - t0
    b, rom = h.bodies[0], roms["rod"]
    x_tip = tip_w @ rom.nodes[tip_nodes]
    return h.t, h.sensors["tip"], b.R + np.einsum("nij,j->ni", b.A, x_tip), wall


def on(t_ref, t, y):
    """y at the times t_ref (a subset of t)."""
    idx = np.searchsorted(t, t_ref - 1e-9)
    assert np.abs(t[idx] - t_ref).max() < 1e-8, "time grids do not nest"
    return y[idx]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--worker", nargs=2, metavar=("IN", "OUT"), help=argparse.SUPPRESS)
    ap.add_argument("--t-end", type=float, default=0.5)
    ap.add_argument("--dt", type=float, nargs="+", default=[1e-3, 5e-4], help="steps, coarse to fine")
    ap.add_argument("--build-dir", default=str(ROOT / "build"))
    ap.add_argument("--exudyn-python", default=str(EXUDYN_PYTHON))
    ap.add_argument("--json", help="write the numbers here")
    args = ap.parse_args(argv)
    if args.worker:
        return worker(*args.worker)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    if not Path(args.exudyn_python).is_file():
        raise SystemExit(f"bench: no Exudyn python at {args.exudyn_python} (see this file's docstring)")
    from ffrf.export import export_body
    from ffrf.pipeline import body_roms

    tmp = Path(tempfile.mkdtemp(prefix="ffrf-exudyn-export-"))
    scenes = [scene(args.t_end, dt) for dt in args.dt]
    roms = body_roms(scenes[0], args.build_dir)
    rom = roms["rod"]
    export = tmp / "rod.exudyn.npz"
    t0 = time.perf_counter()
    export_body(SCENE, "rod", "exudyn", export, args.build_dir)
    t_export = time.perf_counter() - t0
    tip_nodes, tip_w = tip_weights(rom)
    sc0 = scenes[0].data
    spec = {"export": str(export), "dt": args.dt, "t_end": args.t_end, "rho_inf": sc0["solver"]["rho_inf"],
            "gravity": sc0["scene"]["gravity"], "position": scenes[0].body("rod")["position"],
            "tip_nodes": tip_nodes.tolist(), "tip_weights": tip_w.tolist()}
    (tmp / "in.json").write_text(json.dumps(spec))
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    p = subprocess.run([args.exudyn_python, str(Path(__file__).resolve()), "--worker", str(tmp / "in.json"),
                        str(tmp / "out.npz")], env=env, capture_output=True, text=True, cwd=tmp)
    if p.returncode:
        sys.stderr.write(p.stdout[-3000:] + p.stderr[-3000:])
        raise SystemExit("bench: the Exudyn worker failed")
    with np.load(tmp / "out.npz", allow_pickle=False) as z:
        ex = {k: z[k] for k in z.files}
    ours, theirs = [], []
    for i, sc in enumerate(scenes):
        t, tip, rigid, wall = run_ffrf(sc, roms, tip_nodes, tip_w)
        ours.append({"t": t, "d": tip - rigid, "tip": tip, "wall": wall})
        theirs.append({"t": ex[f"t{i}"], "d": ex[f"tip{i}"] - ex[f"rigid_tip{i}"], "tip": ex[f"tip{i}"],
                       "wall": float(ex[f"solve_s{i}"])})
    signal = float(np.linalg.norm(ours[-1]["d"], axis=1).max())
    rows = []
    for i, dt in enumerate(args.dt):
        o, e = ours[i], theirs[i]
        diff = float(np.linalg.norm(o["d"] - on(o["t"], e["t"], e["d"]), axis=1).max())
        tip_diff = float(np.linalg.norm(o["tip"] - on(o["t"], e["t"], e["tip"]), axis=1).max())
        row = {"dt": dt, "steps": len(o["t"]) - 1, "ffrf_s": o["wall"], "exudyn_s": e["wall"],
               "deflection_diff_rel": diff / signal, "tip_diff_m": tip_diff}
        if i + 1 < len(args.dt):
            fine_o, fine_e = ours[-1], theirs[-1]
            row["ffrf_step_error_rel"] = float(np.linalg.norm(o["d"] - on(o["t"], fine_o["t"], fine_o["d"]), axis=1).max()) / signal
            row["exudyn_step_error_rel"] = float(np.linalg.norm(e["d"] - on(e["t"], fine_e["t"], fine_e["d"]), axis=1).max()) / signal
            row["ffrf_tip_step_error_m"] = float(np.linalg.norm(o["tip"] - on(o["t"], fine_o["t"], fine_o["tip"]), axis=1).max())
        rows.append(row)
    result = {"t_end": args.t_end, "modes": rom.n_modes, "nodes": rom.n_nodes, "export_s": t_export,
              "export_bytes": export.stat().st_size, "max_deflection_m": signal,
              "exudyn_version": str(ex["exudyn_version"]), "rows": rows}
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1))
    print(f"flexible pendulum, t_end {args.t_end} s, {rom.n_modes} Craig–Bampton modes, {rom.n_nodes} nodes; export "
          f"{t_export:.2f} s, {export.stat().st_size / 1e6:.1f} MB; Exudyn {result['exudyn_version']}; max elastic tip "
          f"deflection {1e3 * signal:.4f} mm\n")
    print("| dt (s) | steps | ffrf (s) | Exudyn (s) | deflection diff. / max defl. | tip diff. (m) | ffrf step error | "
          "Exudyn step error | ffrf tip step error (m) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        se = (f"{100 * r['ffrf_step_error_rel']:.3g} % | {100 * r['exudyn_step_error_rel']:.3g} % | "
              f"{r['ffrf_tip_step_error_m']:.3g}" if "ffrf_step_error_rel" in r else "(reference) | (reference) | (reference)")
        print(f"| {r['dt']:g} | {r['steps']} | {r['ffrf_s']:.2f} | {r['exudyn_s']:.2f} | "
              f"{100 * r['deflection_diff_rel']:.3g} % | {r['tip_diff_m']:.3g} | {se} |")
    import shutil
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
