#!/usr/bin/env python3
"""CalculiX reference for the soft pendulum: full nonlinear FE (NLGEOM) transient, no floating frame.

The independent reference that the linear floating-frame model of the soft pendulum is compared
with. The problem (SI units):

- a bar, box 1.0 x 0.02 x 0.02 m centred at the origin (x in [-0.5, 0.5]), E = 7.0e9 Pa, nu = 0.33,
  rho = 2700 kg/m^3, linear elastic (St-Venant-Kirchhoff under NLGEOM), mass 1.08 kg;
- the face x = -0.5 is rigid (*RIGID BODY), its reference node at (-0.5, 0, 0) fixed in translation,
  its rotation node free only about z: a revolute joint about z through (-0.5, 0, 0);
- gravity 9.81 m/s^2 along -y as a step at t = 0 (an explicit *AMPLITUDE equal to 1 from t = 0 on;
  CalculiX ramps a load over the step only in static steps, the amplitude makes it explicit);
- it starts at rest, undeformed and horizontal, and swings down for t_end = 0.6 s.

Mesh: gmsh (python API), second-order tetrahedra (C3D10), size `size` (0.01 m: 15,402 DOFs) and
0.005 m at the pinned face, a node exactly at the tip centre (0.5, 0, 0) (a point embedded in the
face x = 0.5). gmsh writes the mesh as Abaqus .inp itself; its C3D10 node order is Abaqus' (the
edge nodes 1-2, 2-3, 3-1, 1-4, 2-4, 3-4: gmsh swaps its own last two), checked by `mesh()`.

Step: *STEP, NLGEOM with *DYNAMIC, DIRECT (fixed increment dt). CalculiX 2.20 integrates in time
with the alpha method of Hilber, Hughes and Taylor (HHT): alpha in [-1/3, 0], default -0.05,
beta = (1 - alpha)^2 / 4, gamma = 1/2 - alpha; alpha = 0 is the trapezoidal rule (Newmark 1/4, 1/2,
no dissipation). Both are second-order accurate; `ALPHA` below is what the ladder of steps of
`main()` showed to converge as such (see its printout). The linear systems are solved by SPOOLES
(the solver Debian's ccx is linked with), OMP_NUM_THREADS=2.

What is returned, per output time t (every increment, *NODE PRINT of U of three nodes):
- x_tip(t) = X_tip + u_tip(t), the tip centre's world position;
- theta(t), the rigid face's rotation about z: the rotation node's U holds the face's rotation
  vector, here (0, 0, theta);
- the tip's elastic deflection in the rigid face's frame (body axes, m):
      d(t) = A(theta)^T (x_tip - x_ref) - (X_tip - X_ref),  x_ref = X_ref = (-0.5, 0, 0) (fixed),
  A(theta) the rotation about z by theta: what a floating frame attached to the pinned face
  sees of the tip; |d| is of order 3e-3 m (the bar sags under its weight and vibrates).

Results are cached under work/ as CSV named by the sha256 of the deck text (the deck includes
the mesh), reused only if its header, the checksum of its data lines and its rows check. The
runs of the ladder are kept in bench/data/calculix/ too (same names, same checks), so that
the comparison does not need hours of CalculiX on a new machine; a deck that differs (another
gmsh mesh) finds none there and runs.

    .venv/bin/python bench/calculix_pendulum.py                     # dt 1e-3, 5e-4, 2.5e-4
    .venv/bin/python bench/calculix_pendulum.py --dt 1e-3 --t-end 0.1

Other code: `sys.path.insert(0, "bench"); from calculix_pendulum import solve`.
"""
from __future__ import annotations

import argparse
import hashlib
import io
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
PLOT = ROOT / "docs" / "accuracy" / "calculix_pendulum.png"
SHIPPED = ROOT / "bench" / "data" / "calculix"      # results kept in the repository (their README)

LENGTH, WIDTH = 1.0, 0.02                  # m: the bar is LENGTH x WIDTH x WIDTH
E, NU, RHO, GRAVITY = 7.0e9, 0.33, 2700.0, 9.81
FINE = 0.005                               # m: mesh size on and near the pinned face x = -0.5
X_REF = np.array([-0.5, 0.0, 0.0])         # the rigid face's reference node: the pin
X_TIP = np.array([0.5, 0.0, 0.0])          # the tip centre
ALPHA = -0.05                              # HHT alpha of *DYNAMIC (CalculiX's default)
THREADS = 2                                # OMP_NUM_THREADS of ccx (SPOOLES, element loops)
# Newton: converged when the largest correction is below 0.1 % of the increment's largest
# displacement (CalculiX: 1 %). The residual test is let go (10 % of the mean force, CalculiX:
# 0.5 %): with the rigid face's nonlinear MPCs the second iteration reports a residual of ~5 %
# whose correction, the third iteration, is ~1e-7 of the increment; 2 iterations instead of 3,
# the same displacements to the 7 digits of the .dat.
CONTROLS = "*CONTROLS, PARAMETERS=FIELD\n0.1, 0.001"
SMOOTH = 1.5e-3                            # s: sigma of the Gaussian that keeps d's low frequencies
CCX_MISSING = "CalculiX (ccx) not found: apt-get install calculix-ccx"
COLUMNS = ["t", "x_tip", "y_tip", "z_tip", "theta", "d_x", "d_y", "d_z"]


def say(message: str):
    print(message, flush=True)


# ------------------------------------------------------------------ mesh and deck

def mesh(size: float) -> str:
    """The bar meshed by gmsh (C3D10), as the text of the Abaqus .inp gmsh writes."""
    import gmsh

    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("bar")
        occ = gmsh.model.occ
        box = occ.addBox(-0.5 * LENGTH, -0.5 * WIDTH, -0.5 * WIDTH, LENGTH, WIDTH, WIDTH)
        occ.synchronize()
        faces = {round(occ.getCenterOfMass(2, s)[0], 9): s
                 for _, s in gmsh.model.getBoundary([(3, box)], oriented=False)}
        pin, tip = faces[X_REF[0]], faces[X_TIP[0]]
        point = occ.addPoint(*X_TIP)
        occ.synchronize()
        gmsh.model.mesh.embed(0, [point], 2, tip)          # a node exactly at the tip centre
        field = gmsh.model.mesh.field                       # size: FINE at the pin face -> size
        field.add("Distance", 1)
        field.setNumbers(1, "SurfacesList", [pin])
        field.add("Threshold", 2)
        for name, value in [("InField", 1), ("SizeMin", FINE), ("SizeMax", size),
                            ("DistMin", 2 * FINE), ("DistMax", 0.05)]:
            field.setNumber(2, name, value)
        field.setAsBackgroundMesh(2)
        for name, value in [("MeshSizeExtendFromBoundary", 0), ("MeshSizeFromPoints", 0),
                            ("MeshSizeFromCurvature", 0), ("Algorithm3D", 1), ("ElementOrder", 2),
                            ("SecondOrderLinear", 1)]:
            gmsh.option.setNumber("Mesh." + name, value)
        gmsh.model.addPhysicalGroup(3, [box], 1)
        gmsh.model.setPhysicalName(3, 1, "EALL")
        gmsh.model.mesh.generate(3)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "mesh.inp"
            gmsh.write(str(path))
            text = path.read_text()
    finally:
        gmsh.finalize()
    # gmsh's *Heading names the file it wrote: a heading of our own keeps the deck's hash stable
    text = f"*HEADING\nsoft pendulum bar, gmsh C3D10, size {size:g} m\n" + text[text.index("*NODE"):]
    check_mesh(text)
    return text


def inp_block(text: str, keyword: str) -> list[list[str]]:
    """The data lines (split at commas) under the first card of text that starts with keyword."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.upper().startswith(keyword.upper()))
    rows = []
    for line in lines[start + 1:]:
        if line.startswith("*"):
            break
        rows.append([v.strip() for v in line.split(",") if v.strip()])
    return rows


def nodes(text: str) -> tuple[np.ndarray, np.ndarray]:
    """Node ids and coordinates of a gmsh .inp."""
    rows = inp_block(text, "*NODE")
    return np.array([int(r[0]) for r in rows]), np.array([[float(v) for v in r[1:4]] for r in rows])


def check_mesh(text: str):
    """The C3D10s are in Abaqus order (edge nodes at the edges' midpoints) with positive volumes."""
    ids, x = nodes(text)
    where = {n: i for i, n in enumerate(ids)}
    conn = np.array([[where[int(v)] for v in r[1:]] for r in inp_block(text, "*ELEMENT, type=C3D10")])
    p = x[conn]                                             # (elements, 10, 3)
    for mid, (a, b) in enumerate([(0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3)], start=4):
        assert np.abs(p[:, mid] - 0.5 * (p[:, a] + p[:, b])).max() < 1e-9, "C3D10 node order"
    volume = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p[:, 3] - p[:, 0]) / 6
    assert volume.min() > 0, "negative C3D10 volume"
    assert abs(volume.sum() - LENGTH * WIDTH**2) < 1e-12, volume.sum()


def id_list(values) -> str:
    values = [str(v) for v in values]
    return "\n".join(", ".join(values[k:k + 8]) for k in range(0, len(values), 8))


def model_cards(mesh_text: str) -> tuple[list[str], dict]:
    """Mesh, node sets, material, rigid face and joint: the deck before its step; node ids."""
    ids, x = nodes(mesh_text)
    face = ids[np.abs(x[:, 0] - X_REF[0]) < 1e-12]
    tip = ids[np.linalg.norm(x - X_TIP, axis=1) < 1e-12]
    assert len(tip) == 1, "no node at the tip centre"
    ref, rot = ids.max() + 1, ids.max() + 2                 # the rigid face's two extra nodes
    cards = [
        mesh_text.rstrip(),
        f"*NODE\n{ref}, {X_REF[0]}, 0.0, 0.0\n{rot}, {X_REF[0]}, 0.0, 0.0",
        "*NSET, NSET=FACE\n" + id_list(face),
        f"*NSET, NSET=NOUT\n{tip[0]}, {ref}, {rot}",
        f"*MATERIAL, NAME=BAR\n*ELASTIC\n{E:.6e}, {NU}\n*DENSITY\n{RHO}",
        "*SOLID SECTION, ELSET=EALL, MATERIAL=BAR",
        f"*RIGID BODY, NSET=FACE, REF NODE={ref}, ROT NODE={rot}",
        f"*BOUNDARY\n{ref}, 1, 3\n{rot}, 1, 2",             # the pin; rotation about z free
    ]
    return cards, {"tip": int(tip[0]), "ref": int(ref), "rot": int(rot), "dofs": 3 * len(ids)}


def increments(dt: float, t_end: float) -> int:
    n = round(t_end / dt)
    if n < 1 or abs(n * dt - t_end) > 1e-9 * t_end:
        raise ValueError(f"t_end = {t_end} is not a whole number of steps dt = {dt}")
    return n


def dynamic_deck(mesh_text: str, dt: float, t_end: float, alpha: float) -> tuple[str, dict]:
    """The deck of the transient, and the node ids."""
    cards, info = model_cards(mesh_text)
    n = increments(dt, t_end)
    cards += [
        f"*AMPLITUDE, NAME=ON\n0.0, 1.0, {2 * t_end:.6g}, 1.0",   # gravity on from t = 0: a step
        f"*STEP, NLGEOM, INC={10 * n}",
        f"*DYNAMIC, DIRECT, ALPHA={alpha:.6g}\n{dt:.10g}, {t_end:.10g}",
        CONTROLS,
        f"*DLOAD, AMPLITUDE=ON\nEALL, GRAV, {GRAVITY}, 0.0, -1.0, 0.0",
        "*NODE PRINT, NSET=NOUT, FREQUENCY=1\nU",             # no *NODE FILE: a small .frd
        "*END STEP",
    ]
    return "\n".join(cards) + "\n", info


def mass_deck(mesh_text: str) -> str:
    """One static increment, the rigid face clamped, printing the bar's volume and mass."""
    cards, info = model_cards(mesh_text)
    cards += [
        f"*BOUNDARY\n{info['rot']}, 3, 3",
        "*STEP\n*STATIC\n*DLOAD\nEALL, GRAV, 9.81, 0.0, -1.0, 0.0",
        "*EL PRINT, ELSET=EALL, TOTALS=ONLY\nEVOL, EMAS",
        "*END STEP",
    ]
    return "\n".join(cards) + "\n"


# ------------------------------------------------------------------ running CalculiX

def ccx_executable() -> str:
    path = shutil.which("ccx")
    if path is None:
        raise FileNotFoundError(CCX_MISSING)
    return path


def run_ccx(deck: str, folder: Path, expected: int = 0, threads: int = THREADS) -> float:
    """Run ccx on deck in folder (job.inp, its output job.*, ccx's log job.log); wall seconds.

    Prints progress every ~5 % of `expected` increments."""
    folder.mkdir(parents=True, exist_ok=True)
    for old in folder.glob("job.*"):
        old.unlink()
    (folder / "job.inp").write_text(deck)
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    every = max(1, expected // 20)
    start = time.perf_counter()
    with open(folder / "job.log", "w") as log, subprocess.Popen(
            [ccx_executable(), "-i", "job"], cwd=folder, env=env, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True) as ccx:
        for line in ccx.stdout:
            log.write(line)
            found = re.match(r"\s*increment (\d+) attempt", line)
            if found and expected and int(found.group(1)) % every == 0:
                done = int(found.group(1))
                spent = time.perf_counter() - start
                say(f"  ccx increment {done}/{expected}, {spent:.0f} s, "
                    f"~{spent * (expected - done) / done:.0f} s to go")
    seconds = time.perf_counter() - start
    text = (folder / "job.log").read_text()
    if ccx.returncode != 0 or "*ERROR" in text or "Job finished" not in text:
        tail = "\n".join(text.splitlines()[-15:])
        raise RuntimeError(f"ccx failed (rc {ccx.returncode}) in {folder}:\n{tail}")
    return seconds


def node_print(dat: Path, nodes_: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Times (k,) and U (k, len(nodes_), 3) of the displacement blocks of a .dat file."""
    times, blocks = [], []
    current = None
    for line in dat.read_text().splitlines():
        head = re.match(r"\s*displacements \(vx,vy,vz\) for set \S+ and time\s+(\S+)", line)
        if head:
            times.append(float(head.group(1)))
            current = {}
            blocks.append(current)
        elif current is not None and line.strip():
            fields = line.split()
            if len(fields) == 4 and fields[0].isdigit():
                current[int(fields[0])] = [float(v) for v in fields[1:]]
            else:
                current = None
    u = np.array([[block[n] for n in nodes_] for block in blocks])
    return np.array(times), u


def print_totals(dat: Path) -> dict[str, float]:
    """The '*EL PRINT, TOTALS=ONLY' scalars of a .dat: {'volume': ..., 'mass': ...}."""
    lines = dat.read_text().splitlines()
    totals = {}
    for i, line in enumerate(lines):
        for key in ("volume", "mass"):
            if line.strip().startswith(f"total {key} for set"):
                totals[key] = float(next(v for v in lines[i + 1:] if v.strip()).split()[0])
    return totals


# ------------------------------------------------------------------ what the output means

def rotation_z(theta: np.ndarray) -> np.ndarray:
    """A(theta), the rotations about z, (n, 3, 3)."""
    c, s = np.cos(theta), np.sin(theta)
    a = np.zeros((len(theta), 3, 3))
    a[:, 0, 0], a[:, 0, 1], a[:, 1, 0], a[:, 1, 1], a[:, 2, 2] = c, -s, s, c, 1.0
    return a


def kinematics(u_tip: np.ndarray, u_rot: np.ndarray) -> dict:
    """x_tip, theta and the deflection d in the rigid face's frame, from the nodes' U."""
    x_tip = X_TIP + u_tip
    theta = u_rot[:, 2]                                      # rotation vector (0, 0, theta)
    d = np.einsum("nji,nj->ni", rotation_z(theta), x_tip - X_REF) - (X_TIP - X_REF)
    return {"x_tip": x_tip, "theta": theta, "deflection": d}


# ------------------------------------------------------------------ cache

def cache_header(sha: str, dofs: int, seconds: float, rows: int, data_sha: str) -> str:
    return (f"calculix_pendulum deck_sha256={sha} dofs={dofs} seconds={seconds:.3f} rows={rows} "
            f"data_sha256={data_sha}")


def save(path: Path, result: dict, sha: str):
    """The arrays as CSV, written atomically (a temporary file, then os.replace); the header holds
    the deck's sha256 and that of the data lines."""
    table = np.column_stack([result["t"], result["x_tip"], result["theta"], result["deflection"]])
    body = io.StringIO()
    np.savetxt(body, table, delimiter=",", fmt="%.17g")
    data = body.getvalue()
    header = cache_header(sha, result["dofs"], result["seconds"], len(table), hashlib.sha256(data.encode()).hexdigest())
    with tempfile.NamedTemporaryFile("w", dir=path.parent, suffix=".tmp", delete=False) as f:
        f.write(f"# {header}\n# {','.join(COLUMNS)}\n{data}")
    os.chmod(f.name, 0o644)                                 # NamedTemporaryFile makes it 0600
    os.replace(f.name, path)


def load(path: Path, sha: str, rows: int) -> dict | None:
    """The cached arrays if the file is there, of this deck, its data lines those its header's
    checksum names, with `rows` finite rows; else None."""
    try:
        text = path.read_text()
        first, _, rest = text.partition("\n")
        meta = dict(item.split("=", 1) for item in first.lstrip("# ").split()[1:])
        data = rest.partition("\n")[2]
        if meta.get("deck_sha256") != sha or meta.get("data_sha256") != hashlib.sha256(data.encode()).hexdigest():
            return None
        table = np.loadtxt(io.StringIO(data), delimiter=",", ndmin=2)
    except (OSError, ValueError):
        return None
    if int(meta.get("rows", -1)) != rows or table.shape != (rows, len(COLUMNS)) or not np.isfinite(table).all():
        return None
    return {"t": table[:, 0], "x_tip": table[:, 1:4], "theta": table[:, 4], "deflection": table[:, 5:8],
            "dofs": int(meta["dofs"]), "seconds": float(meta["seconds"])}


# ------------------------------------------------------------------ the solution

def solve(dt: float, t_end: float = 0.6, size: float = 0.01, work: Path = Path("build/calculix"),
          alpha: float = ALPHA, threads: int = THREADS) -> dict:
    """The CalculiX solution with step dt to t_end, mesh size `size`, HHT alpha (cached in work/).

    Returns numpy arrays "t" (n,), "x_tip" (n, 3) (m), "theta" (n,) (rad, about z),
    "deflection" (n, 3) (m, in the rigid face's axes), with t = 0 first, n = t_end/dt + 1;
    "dofs" (3 x mesh nodes) and "seconds" (CalculiX's wall time). A relative `work` is taken
    from the repository's root."""
    work = work if work.is_absolute() else ROOT / work
    work.mkdir(parents=True, exist_ok=True)
    n = increments(dt, t_end)
    deck, info = dynamic_deck(mesh(size), dt, t_end, alpha)
    sha = hashlib.sha256(deck.encode()).hexdigest()
    cache = work / f"pendulum-{sha[:16]}.csv"
    for place in (SHIPPED / cache.name, cache):
        cached = load(place, sha, n + 1)
        if cached is not None:
            say(f"dt={dt:g}: cached {place.relative_to(ROOT) if place.is_relative_to(ROOT) else place}")
            return cached
    ccx_executable()
    say(f"running ccx, dt={dt:g}, {n} increments, {info['dofs']} DOFs, alpha={alpha:g} "
        f"(in {work / sha[:16]})")
    folder = work / sha[:16]
    seconds = run_ccx(deck, folder, expected=n, threads=threads)
    t, u = node_print(folder / "job.dat", [info["tip"], info["ref"], info["rot"]])
    if len(t) != n or abs(t[-1] - t_end) > 1e-6 * t_end or np.abs(u[:, 1]).max() > 0:
        raise RuntimeError(f"unexpected ccx output in {folder}: {len(t)} of {n} increments, "
                           f"reference node moved {np.abs(u[:, 1]).max():g}")
    t = np.concatenate([[0.0], dt * np.arange(1, n + 1)])    # the printed times have 7 digits
    u = np.concatenate([np.zeros((1,) + u.shape[1:]), u])
    result = {"t": t, **kinematics(u[:, 0], u[:, 2]), "dofs": info["dofs"], "seconds": seconds}
    save(cache, result, sha)
    return result


def mass_check(size: float, work: Path = Path("build/calculix")) -> dict[str, float]:
    """The bar's volume (m^3) and mass (kg) as CalculiX computes them (a one-increment static run)."""
    work = work if work.is_absolute() else ROOT / work
    folder = work / "mass"
    run_ccx(mass_deck(mesh(size)), folder)
    return print_totals(folder / "job.dat")


# ------------------------------------------------------------------ checks against the rigid bar

def rigid_theta(t: np.ndarray) -> np.ndarray:
    """theta(t) of the rigid bar released horizontal: I theta'' = -m g l cos(theta) about the pin."""
    from scipy.integrate import solve_ivp

    inertia = (LENGTH**2 + WIDTH**2) / 12 + (0.5 * LENGTH) ** 2          # per unit mass, about z
    rate = GRAVITY * 0.5 * LENGTH / inertia
    sol = solve_ivp(lambda _, y: [y[1], -rate * math.cos(y[0])], (0, t[-1]), [0.0, 0.0],
                    t_eval=t, rtol=1e-11, atol=1e-13)
    return sol.y[0]


def tip_acceleration(t: np.ndarray, y: np.ndarray, window: float) -> float:
    """The tip's mean vertical acceleration over [0, window]: the a of the fit y = a t^2 / 2."""
    keep = t <= window + 1e-12
    tt = 0.5 * t[keep] ** 2
    return float(tt @ y[keep] / (tt @ tt))


def report_rigid(r: dict):
    """The run against the rigid compound pendulum: theta and the initial tip acceleration."""
    t = r["t"]
    rigid = rigid_theta(t)
    k = int(np.argmin(np.abs(t - 0.3)))
    rel = r["x_tip"] - X_REF
    chord = np.arctan2(rel[:, 1], rel[:, 0])                  # the tip's angle seen from the pin
    say(f"  theta(t={t[k]:.3f}) = {r['theta'][k]:.5f} rad, rigid bar {rigid[k]:.5f} rad, "
        f"difference {r['theta'][k] - rigid[k]:+.5f} rad")
    say(f"  max |theta - rigid| = {np.abs(r['theta'] - rigid).max():.4f} rad, "
        f"max |tip chord angle - theta| = {np.abs(chord - r['theta']).max():.4f} rad")
    for window in (0.005, 0.01, 0.02, 0.05):
        if window <= t[-1]:
            a = tip_acceleration(t, r["x_tip"][:, 1] - X_TIP[1], window)
            say(f"  tip acceleration (mean over {1e3 * window:.0f} ms) {a:.3f} m/s^2 = {a / GRAVITY:.3f} g "
                "(rigid bar: -1.5 g)")


# ------------------------------------------------------------------ the ladder of steps

def smoothed(r: dict, sigma: float = SMOOTH) -> np.ndarray:
    """d convolved in time with a Gaussian of standard deviation sigma, on the run's own samples.

    Its gain exp(-(2 pi f sigma)^2 / 2) at 1.5 ms: 0.98 and 0.78 for the first two in-plane bending
    modes (23, 74 Hz), 0.35 at 153 Hz, below 0.05 from the fourth (261 Hz) on; d = 0 before t = 0."""
    dt = r["t"][1] - r["t"][0]
    half = math.ceil(4 * sigma / dt)
    kernel = np.exp(-0.5 * (dt * np.arange(-half, half + 1) / sigma) ** 2)
    kernel /= kernel.sum()
    return np.column_stack([np.convolve(c, kernel, mode="same") for c in r["deflection"].T])


def ladder(runs: list[dict]):
    """max_t |d_dt - d_dt/2| between successive steps, the observed order, Richardson's estimate;
    for d and for d smoothed (its low-frequency part; the last 4 sigma, where the smoothing
    runs out of samples, left out)."""
    scale = max_deflection(runs[-1])
    for label, series, tail in [("d", [r["deflection"] for r in runs], 0.0),
                                (f"smoothed d (Gaussian, sigma {1e3 * SMOOTH:g} ms)",
                                 [smoothed(r) for r in runs], 4 * SMOOTH)]:
        diffs = []
        for k in range(len(runs) - 1):
            coarse, fine = runs[k], runs[k + 1]
            stride = round(coarse["dt"] / fine["dt"])
            assert np.allclose(fine["t"][::stride], coarse["t"]), "steps do not nest"
            keep = coarse["t"] <= coarse["t"][-1] - tail + 1e-12
            diffs.append(np.linalg.norm(series[k] - series[k + 1][::stride], axis=1)[keep].max())
            say(f"{label}: dt {coarse['dt']:g} -> {fine['dt']:g}: max_t |d_dt - d_dt/2| = {diffs[-1]:.3e} m "
                f"({100 * diffs[-1] / scale:.2f} % of max|d|)")
        for k in range(len(diffs) - 1):
            ratio = runs[k]["dt"] / runs[k + 1]["dt"]
            order = math.log(diffs[k] / diffs[k + 1]) / math.log(ratio)
            err = diffs[k + 1] / (ratio**order - 1) if order > 0.2 else math.nan
            say(f"{label}: observed order log(D{k + 1}/D{k + 2})/log({ratio:g}) = {order:.2f}; Richardson "
                f"D{k + 2}/({ratio:g}^p - 1): time-step error of dt={runs[k + 2]['dt']:g} ~{err:.2e} m "
                f"({100 * err / scale:.2f} % of max|d|)")


def max_deflection(r: dict) -> float:
    return float(np.linalg.norm(r["deflection"], axis=1).max())


def envelope(t: np.ndarray, y: np.ndarray, window: float) -> tuple[np.ndarray, np.ndarray]:
    """The maximum of y over consecutive windows of t: (window centres, maxima)."""
    bins = np.floor(t / window).astype(int)
    edges = np.flatnonzero(np.diff(bins)) + 1
    return (np.array([c.mean() for c in np.split(t, edges)]),
            np.array([c.max() for c in np.split(y, edges)]))


def plot(runs: list[dict], path: Path):
    """d_x(t), d_y(t) of every run, and how far each is from the finest (its 5 ms maxima)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    finest = runs[-1]
    for r in runs:
        label = f"dt = {r['dt']:g} s"
        axes[0].plot(r["t"], 1e6 * r["deflection"][:, 0], label=label, lw=0.8)
        axes[1].plot(r["t"], 1e3 * r["deflection"][:, 1], label=label, lw=0.8)
        stride = round(r["dt"] / finest["dt"])
        if r is not finest and np.allclose(finest["t"][::stride], r["t"]):
            diff = np.linalg.norm(r["deflection"] - finest["deflection"][::stride], axis=1)
            axes[2].semilogy(*envelope(r["t"], 1e3 * diff, 0.005), label=f"{label} vs {finest['dt']:g} s",
                             lw=1, marker=".", ms=3)
    axes[0].set_ylabel("$d_x$ (µm), axial")
    axes[1].set_ylabel("$d_y$ (mm), transverse")
    axes[2].set_ylabel("$|d - d_{finest}|$ (mm),\nmaximum over 5 ms")
    axes[2].set_xlabel("t (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=8, loc="best")
    axes[0].set_title("CalculiX 2.20 NLGEOM soft pendulum: tip deflection d in the pinned face's frame\n"
                      f"C3D10, {finest['dofs']} DOFs, *DYNAMIC, DIRECT, HHT alpha = {finest['alpha']:g}",
                      fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    say(f"wrote {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dt", type=float, nargs="+", default=[1e-3, 5e-4, 2.5e-4])
    parser.add_argument("--t-end", type=float, default=0.6)
    parser.add_argument("--size", type=float, default=0.01)
    parser.add_argument("--alpha", type=float, default=ALPHA, help="HHT alpha of *DYNAMIC, [-1/3, 0]")
    parser.add_argument("--work", type=Path, default=Path("build/calculix"))
    parser.add_argument("--threads", type=int, default=THREADS, help="OMP_NUM_THREADS of ccx")
    parser.add_argument("--mass", action="store_true", help="also CalculiX's volume and mass of the mesh")
    parser.add_argument("--no-plot", action="store_true")
    args = parser.parse_args(argv)
    try:
        ccx_executable()
    except FileNotFoundError as missing:
        print(missing, file=sys.stderr)
        return 2
    if args.mass:
        totals = mass_check(args.size, args.work)
        say(f"CalculiX: volume {totals['volume']:.6e} m^3 (box 4e-4), mass {totals['mass']:.6f} kg (1.08)")
    runs = []
    for dt in sorted(args.dt, reverse=True):
        r = solve(dt, args.t_end, args.size, args.work, args.alpha, args.threads)
        r.update(dt=dt, alpha=args.alpha)
        runs.append(r)
        say(f"dt={dt:g}: {r['dofs']} DOFs, CalculiX {r['seconds']:.1f} s, max|d| = {max_deflection(r):.4e} m")
        report_rigid(r)
    ladder(runs)
    if not args.no_plot:
        plot(runs, PLOT)
    return 0


if __name__ == "__main__":
    sys.exit(main())
