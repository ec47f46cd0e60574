#!/usr/bin/env python3
"""Multibody step cost: µs per generalized-α step and Newton iterations per step against the
number of modes (one flexible pendulum, 1 ... 64 modes) and the number of bodies (a chain of
1 ... 8 rigid or flexible links), 3-D and planar, and the two example pendulum scenes.

    .venv/bin/python bench/step_cost.py                              # this checkout
    .venv/bin/python bench/step_cost.py --before /tmp/old            # + the multibody package in
                                                                     #   /tmp/old/multibody (e.g. git archive)
    .venv/bin/python bench/step_cost.py --results bench/RESULTS.md   # + (re)write its "Multibody step cost" section

One Craig–Bampton ROM with 64 modes is reduced once (reduce.reduce_body: an aluminium bar
1.0 x 0.02 x 0.02 m, P2 mesh 0.02 m, frame on the pin face); the m-mode ROMs are its first m
modes (planar.py's `_with_modes`: every invariant transforms with the mode matrix, so the
truncation is a consistent ROM). Planar scenes keep the in-plane modes of each (in_plane_modes),
hence fewer. Chains: link i is pinned (revolute about z) at its pin face to the tip point of
link i − 1, the first to the ground; rigid links have the bar's mass properties, flexible links
4 modes. All start horizontal and fall under gravity; dt = 1e-3, rho_inf = 0.9, tol 1e-12.

Each code version runs in a fresh worker process (`--worker`); `multibody` is imported from
the given directory. A configuration is timed on the time loop alone (the integrator's
`advance` if it has one, else `step` in a Python loop, as that version's simulate does), best
of --rounds after a warm-up run (numba compile or cache load excluded). For the two example
scenes the whole simulation phase (multibody.simulate.simulate: model, initial state, loop,
history) is timed too. Before each worker the script waits while another `bench/` job runs.
`--compile` measures numba's first-call compile time with an empty cache (fresh
NUMBA_CACHE_DIR) and the cached start-up.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from harness import ROOT, command_line, machine, say, wait_for_other_jobs, write_section

MODES = (1, 2, 4, 8, 16, 32, 64)
LINKS = (1, 2, 4, 8)
ALU = {"E": 7.0e10, "nu": 0.33, "rho": 2700.0}
SECTION = "## Multibody step cost"


# ---------------------------------------------------------------- scenes

def bar(name="rod", modes=64):
    return {"name": name, "type": "flexible", "geometry": {"box": [1.0, 0.02, 0.02]}, "material": ALU,
            "mesh": {"size": 0.02, "order": 2}, "position": [0.5, 0.0, 0.0],
            "reduction": {"method": "craig-bampton", "modes": modes, "frame": "pin"},
            "interfaces": {"pin": {"center": [-0.5, 0.0, 0.0],
                                   "select": {"plane": {"point": [-0.5, 0, 0], "normal": [1, 0, 0]}}}},
            "points": {"tip": [0.5, 0.0, 0.0]}}


def chain_scene(links: int, flexible: bool, planar: bool, steps: int, mass_props=None):
    bodies, joints = [], []
    for i in range(links):
        name = f"l{i}"
        if flexible:
            b = {**bar(name), "position": [i + 0.5, 0.0, 0.0]}
        else:
            mp = mass_props
            b = {"name": name, "type": "rigid", "mass": mp["mass"], "center_of_mass": mp["center_of_mass"],
                 "inertia": mp["inertia"], "position": [i + 0.5, 0.0, 0.0],
                 "points": {"pin": [-0.5, 0.0, 0.0], "tip": [0.5, 0.0, 0.0]}}
        bodies.append(b)
        joints.append({"type": "revolute", "bodies": ["ground" if i == 0 else f"l{i - 1}.tip", f"{name}.pin"],
                       "axis": [0.0, 0.0, 1.0]})
    return {"scene": {"t_end": steps * 1e-3, "gravity": [0.0, -9.81, 0.0], "planar": planar},
            "solver": {"dt": 1e-3, "rho_inf": 0.9, "tol": 1e-12}, "bodies": bodies, "joints": joints}


# ---------------------------------------------------------------- worker (one code version)

def worker(args):
    sys.path.insert(0, args.code)
    os.chdir(ROOT)
    import dataclasses

    import numpy as np

    import multibody
    from ffrf.pipeline import body_roms
    from contracts.rom import read_rom, rigid_rom
    from contracts.scene import load_scene, scene_from_dict
    from multibody.generalized_alpha import GeneralizedAlpha, consistent_initial_state
    from multibody.initial_state import project_rigid
    from multibody.model import build_model
    from multibody.planar import _with_modes
    from multibody.simulate import simulate

    assert Path(multibody.__file__).resolve().parent == (Path(args.code) / "multibody").resolve(), multibody.__file__
    full = read_rom(args.rom)
    m_full = full.n_modes
    truncated = {m: _with_modes(full, np.eye(m_full)[:, :m]) for m in MODES if m <= m_full}
    mp = full.mass_properties
    com = (np.asarray(mp["center_of_mass"]) + np.asarray(full.frame["origin_in_geometry"])).tolist()
    rigid_props = {"mass": float(mp["mass"]), "center_of_mass": com, "inertia": np.asarray(mp["inertia"]).tolist()}

    def run_loop(scene, roms):
        scene = scene_from_dict(scene) if isinstance(scene, dict) else scene
        model = build_model(scene, roms)
        sys_ = model.system
        solver = scene.data["solver"]
        rigid = np.array([i for i, nm in enumerate(model.coordinate_names) if ".q." not in nm])
        x0, xd0 = project_rigid(sys_, model.x0, model.xd0, 0.0, rigid)
        s0 = consistent_initial_state(sys_, x0, xd0, 0.0)
        steps = int(round(scene.data["scene"]["t_end"] / solver["dt"]))

        def once(k):
            integ = GeneralizedAlpha(sys_, solver["dt"], solver["rho_inf"], solver["tol"], solver["max_iterations"])
            t0 = time.perf_counter()
            if hasattr(integ, "advance"):
                n, nc = sys_.n, sys_.n_constraints
                integ.advance(s0, k, np.empty(k), np.empty((k, n)), np.empty((k, n)), np.empty((k, nc)))
                its = integ.iterations
            else:
                s, its = s0, []
                for _ in range(k):
                    s = integ.step(s)
                    its.append(s.iterations)
            return time.perf_counter() - t0, float(np.mean(its))

        once(min(steps, 20))                                   # compile or load the kernels
        wall, its = min(once(steps) for _ in range(args.rounds))
        return {"us_per_step": wall / steps * 1e6, "iterations": its, "steps": steps, "n": sys_.n,
                "nc": sys_.n_constraints,
                "modes": [b.m for b in sys_.bodies]}

    out = {"code": args.code, "modes": [], "chains": [], "scenes": []}
    for planar in (False, True):
        for m, rom in truncated.items():
            r = run_loop(chain_scene(1, True, planar, args.steps), {"l0": dataclasses.replace(rom, name="l0")})
            out["modes"].append({"planar": planar, "m": m, **r})
            print(f"  {'planar' if planar else '3-D'} {m} modes: {r['us_per_step']:.1f} us, "
                  f"{r['iterations']:.2f} it", file=sys.stderr, flush=True)
        for flexible in (False, True):
            for links in LINKS:
                roms = {f"l{i}": (dataclasses.replace(truncated[4], name=f"l{i}") if flexible
                                  else rigid_rom(f"l{i}", rigid_props["mass"], com, rigid_props["inertia"]))
                        for i in range(links)}
                steps = max(20, args.steps // links) if args.slow else args.steps
                r = run_loop(chain_scene(links, flexible, planar, steps, rigid_props), roms)
                out["chains"].append({"planar": planar, "flexible": flexible, "links": links, **r})
                print(f"  {'planar' if planar else '3-D'} chain {links} {'flexible' if flexible else 'rigid'}: "
                      f"{r['us_per_step']:.1f} us, {r['iterations']:.2f} it", file=sys.stderr, flush=True)
    for name in ("rigid_pendulum", "flexible_pendulum"):
        scene = load_scene(ROOT / "scenes" / f"{name}.toml")
        roms = body_roms(scene, build_dir=args.build)
        simulate(scene, roms)                                  # warm-up
        best = None
        for _ in range(args.rounds):
            t0 = time.perf_counter()
            h = simulate(scene, roms)
            wall = time.perf_counter() - t0
            best = wall if best is None else min(best, wall)
        steps = len(h.t) - 1
        loop = run_loop(scene, roms)
        out["scenes"].append({"scene": name, "steps": steps, "simulate_s": best, **loop})
        print(f"  {name}: simulate {best:.3f} s, loop {loop['us_per_step']:.1f} us/step", file=sys.stderr, flush=True)
    Path(args.out).write_text(json.dumps(out, indent=1))


def compile_worker(args):
    """First simulate of a short 3-D and planar run with an empty cache, then cached (new process)."""
    sys.path.insert(0, args.code)
    os.chdir(ROOT)
    t0 = time.perf_counter()
    from ffrf.pipeline import body_roms
    from contracts.scene import load_scene
    from multibody.simulate import simulate
    res = {"import_s": time.perf_counter() - t0}
    for name in ("rigid_pendulum", "slider_crank"):
        scene = load_scene(ROOT / "scenes" / f"{name}.toml")
        scene.data["scene"]["t_end"] = 20 * scene.data["solver"]["dt"]
        roms = body_roms(scene, build_dir=args.build)
        t0 = time.perf_counter()
        simulate(scene, roms)
        res[name] = time.perf_counter() - t0
    Path(args.out).write_text(json.dumps(res))


# ---------------------------------------------------------------- driver

def launch(mode: str, code: str, args, tmp: Path, rom: str, build: str, extra=(), env=None) -> dict:
    wait_for_other_jobs(args.wait)
    out = tmp / f"{mode}-{abs(hash(code))}.json"
    cmd = [sys.executable, str(Path(__file__).resolve()), f"--{mode}", "--code", code, "--rom", rom,
           "--build", build, "--out", str(out), "--rounds", str(args.rounds), *extra]
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env={**os.environ, "OPENBLAS_NUM_THREADS": "1", **(env or {})})
    r = json.loads(out.read_text())
    r["wall_s"], r["loadavg_before"], r["loadavg_after"] = time.perf_counter() - t0, load0, os.getloadavg()
    return r


def build_rom(tmp: Path) -> str:
    from contracts.rom import read_rom  # noqa: F401  (fails early if the stack is missing)
    from contracts.scene import scene_from_dict
    from reduce import reduce_body
    scene = scene_from_dict({"bodies": [bar("rod", 64)]})
    return str(reduce_body(scene, "rod", build_dir=tmp / "rom")["rom"])


def table(after: dict, before: dict | None) -> list[str]:
    def key(r, *fields):
        return tuple(r[f] for f in fields)

    def idx(res, part, fields):
        return {key(r, *fields): r for r in res[part]} if res else {}

    lines = []
    b_modes, b_chain, b_scene = (idx(before, p, f) for p, f in (("modes", ("planar", "m")),
                                                                ("chains", ("planar", "flexible", "links")),
                                                                ("scenes", ("scene",))))
    hdr_b = " before µs/step | before it./step |" if before else ""
    sep_b = "---|---|" if before else ""

    def cells(r, b):
        s = f" {r['us_per_step']:.1f} | {r['iterations']:.2f} |"
        if before:
            s += (f" {b['us_per_step']:.0f} | {b['iterations']:.2f} | {b['us_per_step'] / r['us_per_step']:.0f}x |"
                  if b else " – | – | – |")
        return s

    speed = " speed-up |" if before else ""
    lines += ["### Example scenes (scenes/*.toml)", "",
              f"| scene | steps | n | µs/step (loop) | it./step |{hdr_b}{speed} simulate() s |"
              + (" before simulate() s |" if before else ""),
              f"|---|---|---|---|---|{sep_b}{'---|' if before else ''}---|{'---|' if before else ''}"]
    for r in after["scenes"]:
        b = b_scene.get((r["scene"],))
        lines.append(f"| {r['scene']} | {r['steps']} | {r['n']} |{cells(r, b)} {r['simulate_s']:.3f} |"
                     + (f" {b['simulate_s']:.2f} |" if before and b else (" – |" if before else "")))
    lines += ["", "### Against the number of modes (one flexible pendulum)", "",
              f"| frame | modes | n | µs/step | it./step |{hdr_b}{speed}",
              f"|---|---|---|---|---|{sep_b}{'---|' if before else ''}"]
    for r in after["modes"]:
        b = b_modes.get((r["planar"], r["m"]))
        m = r["modes"][0]
        lines.append(f"| {'planar' if r['planar'] else '3-D'} | {r['m']}" + (f" ({m} in-plane)" if r["planar"] else "")
                     + f" | {r['n']} |{cells(r, b)}")
    lines += ["", "### Against the number of bodies (a chain of links, flexible: 4 modes each)", "",
              f"| frame | links | n | nc | µs/step | it./step |{hdr_b}{speed}",
              f"|---|---|---|---|---|---|{sep_b}{'---|' if before else ''}"]
    for r in after["chains"]:
        b = b_chain.get((r["planar"], r["flexible"], r["links"]))
        lines.append(f"| {'planar' if r['planar'] else '3-D'} | {r['links']} {'flexible' if r['flexible'] else 'rigid'}"
                     f" | {r['n']} | {r['nc']} |{cells(r, b)}")
    return lines


def machine_line() -> str:
    m = machine(("numpy", "numba"))
    return (f"{m['nproc']} cores, {m['model']}, Linux {m['kernel']}, Python {m['python']}, "
            f"numpy {m['versions']['numpy']}, numba {m['versions']['numba']}; repo at `{m['commit']}`")


def run_all(args):
    """The ROM, then the workers: compile times (--compile), this checkout, --before."""
    with tempfile.TemporaryDirectory(prefix="ffrf-step-cost-") as td:
        tmp = Path(td)
        wait_for_other_jobs(args.wait)
        t0 = time.perf_counter()
        rom = build_rom(tmp)
        build = str(tmp / "scenes")
        say(f"ROM {rom} in {time.perf_counter() - t0:.1f} s")
        comp = None
        if args.compile:
            cache = tmp / "numba-cache"
            comp = {"first": launch("compile-worker", str(ROOT), args, tmp, rom, build,
                                    env={"NUMBA_CACHE_DIR": str(cache)}),
                    "cached": launch("compile-worker", str(ROOT), args, tmp, rom, build,
                                     env={"NUMBA_CACHE_DIR": str(cache)})}
        after = launch("worker", str(ROOT), args, tmp, rom, build, ["--steps", str(args.steps)])
        before = None
        if args.before:
            before = launch("worker", str(Path(args.before).resolve()), args, tmp, rom, build,
                            ["--steps", str(args.before_steps), "--slow"])
    return after, before, comp


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--before", help="directory holding an older multibody package, to compare with")
    ap.add_argument("--before-label", default="", help="what --before is (e.g. the commit it was archived from)")
    ap.add_argument("--steps", type=int, default=500, help="steps per configuration (this checkout)")
    ap.add_argument("--before-steps", type=int, default=100, help="steps per configuration (--before)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--compile", action="store_true", help="also measure numba compile time (empty cache)")
    ap.add_argument("--wait", type=float, default=3600, help="wait at most S seconds for other bench/ jobs")
    ap.add_argument("--json", help="write all results to this file")
    ap.add_argument("--results", help="(re)write the section of this RESULTS.md")
    ap.add_argument("--render", help="no runs: the section from the --json file of an earlier run")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--compile-worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--code", help=argparse.SUPPRESS)
    ap.add_argument("--rom", help=argparse.SUPPRESS)
    ap.add_argument("--build", help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    ap.add_argument("--slow", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return worker(args)
    if args.compile_worker:
        return compile_worker(args)
    if args.render:
        saved = json.loads(Path(args.render).read_text())
        date, cmd, after, before, comp = (saved[k] for k in ("date", "command", "after", "before", "compile"))
        for k, key in (("steps", "steps"), ("before_steps", "before_steps"), ("rounds", "rounds"),
                       ("before", "before_code"), ("before_label", "before_label")):
            setattr(args, k, saved.get(key, getattr(args, k)))
        machine_text = saved.get("machine") or machine_line()
    else:
        cmd = command_line(__file__, argv, python=None)
        date = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        machine_text = machine_line()
        after, before, comp = run_all(args)
    lines = [f"- date: {date}", f"- machine: {machine_text}", f"- command: `.venv/bin/python {cmd}`",
             "- what: the generalized-α time loop alone (µs per step, best of "
             f"{args.rounds} after a warm-up run), dt 1e-3, rho_inf 0.9, tol 1e-12; one Craig–Bampton ROM "
             "of a 1.0 x 0.02 x 0.02 m aluminium bar with 64 modes, truncated to its first m; chains of links "
             "pinned tip to pin, released horizontal; simulate() = the whole simulation phase (model, initial "
             "state, loop, history)",
             "- it./step: this checkout: residual evaluations per step (each followed by a Newton update; the "
             "last one, after the convergence test, polishes the accepted state); before: Newton updates per "
             "step (each after a residual evaluation), not counting its extra constraint evaluation per step "
             "nor the 4n residual evaluations of each finite-difference tangent",
             f"- steps per configuration: {args.steps}" + (f" (before: {args.before_steps}, chains of k links "
                                                          f"{args.before_steps} / k, at least 20)" if before else ""),
             f"- load average before / after: {' '.join(f'{v:.2f}' for v in after['loadavg_before'])} / "
             f"{' '.join(f'{v:.2f}' for v in after['loadavg_after'])}"]
    if before:
        lines.append(f"- before: the multibody package in `{args.before}`"
                     + (f" ({args.before_label})" if args.before_label else ""))
    if comp:
        lines.append(f"- numba compile, empty cache: first simulate() of a 20-step 3-D scene "
                     f"{comp['first']['rigid_pendulum']:.1f} s, then of a planar one {comp['first']['slider_crank']:.1f} s "
                     f"(the planar kernels on top); from the cache (new process): {comp['cached']['rigid_pendulum']:.2f} s "
                     f"and {comp['cached']['slider_crank']:.2f} s, importing the package {comp['cached']['import_s']:.2f} s")
    lines += [""] + table(after, before)
    print("\n".join(lines))
    if args.json:
        Path(args.json).write_text(json.dumps({"date": date, "command": cmd, "machine": machine_text, "after": after,
                                               "before": before, "compile": comp, "steps": args.steps,
                                               "before_steps": args.before_steps, "rounds": args.rounds,
                                               "before_code": args.before, "before_label": args.before_label},
                                              indent=1))
    if args.results:
        write_section(Path(args.results), "\n".join([SECTION, ""] + lines))


if __name__ == "__main__":
    sys.exit(main())
