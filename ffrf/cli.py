"""The `ffrf` command: argument parsing, progress and exit codes over the Python API.

Exit codes: 0 ok, 2 bad input (one line on stderr naming the field, the value and what is
allowed), 1 an internal error. `--json` prints one JSON object on stdout.
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import warnings
from pathlib import Path

from contracts import cache, interrupt
from contracts.errors import InputError, SimulationError
from contracts.files import STUDY_ENTRIES, check_output_dir, check_output_file, check_results_folder
from contracts.progress import Progress

from . import __version__

DEFAULT_SCENE = Path(__file__).resolve().parent.parent / "scenes" / "flexible_pendulum.toml"
DEMO_ACCURACY = 0.1          # the demo's target: the cheapest model of the default scene within 10 %
BUILD_DIR_HELP = "the build cache of FE models and ROMs (default build; see ffrf cache --help)"


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's usage errors are bad input too: exit 2, one line
        print(f"ffrf: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="ffrf", description="Flexible multibody dynamics by the floating frame of reference formulation.",
                epilog="Each command has --help. Exit codes: 0 ok, 2 bad input or a run that cannot go on, "
                       "130 interrupted.")
    p.add_argument("--version", action="version", version=f"ffrf {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    def common(sp):
        sp.add_argument("--json", action="store_true", help="print one JSON object on stdout")
        sp.add_argument("--quiet", action="store_true", help="no progress on stderr")

    d = sub.add_parser("demo", help="the main job on the bundled default scene, to an accuracy target")
    d.add_argument("--out", default="results/demo", help="output folder (default results/demo)")
    d.add_argument("--accuracy", type=float, metavar="X", default=DEMO_ACCURACY,
                   help=f"the target, as simulate's (default {DEMO_ACCURACY:g}: within {100 * DEMO_ACCURACY:g} %% "
                        "of the tip's deflection)")
    d.add_argument("--build-dir", default="build", help=BUILD_DIR_HELP)
    common(d)

    def one_body(name, what, out_help):
        """A command on one body of a scene, writing one file."""
        sp = sub.add_parser(name, help=what)
        sp.add_argument("scene", help="scene file (TOML)")
        sp.add_argument("--body", required=True, help="name of the body in the scene")
        sp.add_argument("-o", "--out", help=out_help)
        common(sp)
        return sp

    pp = one_body("preprocess", "mesh + FE model of one body (gmsh, dolfinx; runs under mpirun)",
                  "FE body file to write (default: the build cache, <build-dir>/<body>-<hash>.fe.h5, then bounded "
                  "as after every build)")
    pp.add_argument("--build-dir", default="build", help="the build cache the FE model goes to without -o "
                                                         "(default build)")
    rd = one_body("reduce", "modal reduction of one body into a ROM file (SLEPc; runs under mpirun)",
                  "ROM file to write (default: the build cache, <build-dir>/<body>-<hash>.rom.h5)")
    rd.add_argument("--build-dir", default="build", help="the build cache: FE models read and built there, "
                                                         "bounded after a build (default build)")

    ex = sub.add_parser("export", help="one body in another tool's format: its FE model as a CalculiX/Abaqus deck "
                                       "(--to inp) or its ROM for Exudyn, MBDyn or Simpack (--to exudyn, mbdyn, sid)", description=(
        "Build (through the build cache) or read the body's FE model, and with --to exudyn, mbdyn or sid its ROM, "
        "and write it for another tool: --to inp a CalculiX/Abaqus .inp (nodes, C3D4/C3D10, materials, interface "
        "*NSETs; SI units), --to exudyn one .npz (no pickle) of ObjectFFRFreducedOrder's arrays, --to mbdyn a modal "
        "element's FEM file (.fem), --to sid a Standard Input Data file (ASCII). docs/rom-format.md, 'ROMs in other "
        "tools', says what each carries."))
    ex.add_argument("source", metavar="SOURCE", help="scene file (TOML, with --body), or with --to inp an FE body "
                                                     "file (.fe.h5)")
    ex.add_argument("--body", help="name of the body in the scene")
    ex.add_argument("--to", required=True, metavar="{inp,exudyn,mbdyn,sid}", help="the format: inp, exudyn, mbdyn or sid")
    ex.add_argument("-o", "--out", required=True, help="file to write (e.g. rod.inp, rod.exudyn.npz, rod.fem, rod.sid)")
    ex.add_argument("--build-dir", default="build", help=BUILD_DIR_HELP)
    common(ex)

    sm = sub.add_parser("simulate", help="build missing ROMs, integrate the scene, write results")
    sm.add_argument("scene", help="scene file (TOML)")
    sm.add_argument("--out", required=True, help="results folder (sensors.csv, results.h5, plots, animation)")
    sm.add_argument("--build-dir", default="build", help=BUILD_DIR_HELP)
    sm.add_argument("--accuracy", type=float, metavar="X",
                    help="refine dt, modes, mesh and stiffening until the estimated error of every flexible sensor's "
                         "deflection is at most X (0 < X < 1) of its deflection signal ([accuracy] target)")
    sm.add_argument("--frames", type=int, metavar="N",
                    help="frames of the animation, evenly spread over the run (default: the scene's "
                         "[output] frames or frame_interval, else 100)")
    common(sm)

    an = sub.add_parser("animate", help="render a results folder's animation without ParaView (PNG, GIF, MP4)",
                        description="Render the animation of a results folder of `ffrf simulate` off-screen: every "
                                    "body, its elastic deformation scaled, coloured by von Mises stress (or the "
                                    "deflection), with the time and a colour bar.")
    an.add_argument("dir", metavar="DIR", help="results folder (of ffrf simulate or demo)")
    an.add_argument("-o", "--out", help="movie.gif, movie.mp4 (needs ffmpeg) or frame.png (one frame; default "
                                        "<DIR>.gif beside DIR)")
    an.add_argument("--scale", type=float, metavar="S",
                    help="warp factor of the elastic displacement (default: the suggested one results.h5 stores; "
                         "1: true size)")
    an.add_argument("--time", type=float, metavar="T",
                    help="for a .png: the frame nearest time T of the run (default: the frame of the largest "
                         "deflection)")
    an.add_argument("--fps", type=float, help="frames per second of a .gif or .mp4 (default 20)")
    common(an)

    st = sub.add_parser("study", help="speed-accuracy study: a grid of scene variants, each run's error and cost, "
                                      "tables and a Pareto plot", description=(
        "Run every combination of the --vary values (each in fresh processes, FE models and ROMs "
        "built once per distinct setting and charged to every run that uses them), measure each "
        "run's sensor error against the reference and its preprocess, reduce and simulate wall "
        "time and peak memory, and write DIR/study.csv, DIR/study.md and DIR/pareto.png."))
    st.add_argument("scene", help="scene file (TOML)")
    st.add_argument("--vary", action="append", required=True, metavar="FIELD=V1,V2,...",
                    help="a dotted scene field and its values, e.g. solver.dt=1e-3,1e-4 or "
                         "bodies.rod.mesh.size=0.02,0.01; 'modes' sets reduction.modes of every flexible body; "
                         "repeat for a grid (the product of the lists)")
    st.add_argument("--reference", default="finest",
                    help="'finest' (default: the grid point with the smallest dt, tol and mesh size, the most "
                         "modes, elements and the highest order and rho_inf) or a sensors.csv of a converged run")
    st.add_argument("--sensor", help="the sensor compared (default: the scene's first)")
    st.add_argument("--target", type=float, metavar="X",
                    help="name the cheapest run whose error (relative to the deflection signal) is at most X")
    st.add_argument("--estimate", action="store_true",
                    help="also each run's own error estimate (its companion models built in the study's cache), "
                         "beside its measured error: columns est_*_rel and est_over_true")
    st.add_argument("--jobs", type=int, help="processes at a time (default: min(cores or MPI workers, runs of a stage))")
    st.add_argument("--executor", choices=("local", "mpi"), default="local",
                    help="where the runs' processes start: this machine (default), or the MPI workers of "
                         "mpirun -n N python -m mpi4py.futures -m ffrf.cli study ... (any node; DIR on a shared "
                         "file system)")
    st.add_argument("--out", required=True, help="study folder (study.csv, study.md, pareto.png, runs/, build/)")
    common(st)

    ca = sub.add_parser("cache", help="list or clean the build cache of FE models and ROMs", description=(
        f"FE models and ROMs are cached as <body>-<{cache.HASH_CHARS} hex digits of the input hash>.fe.h5 "
        f"(+ .mesh.vtu) and .rom.h5; a file's use is its mtime. After every build the {cache.KEEP} most "
        "recently used entries of each body and kind are kept and older ones removed. Only files named "
        "like that (and the temporary folders of killed runs) are ever removed."))
    act = ca.add_subparsers(dest="action", metavar="{list,clean}", required=True, parser_class=_Parser)
    ls = act.add_parser("list", help="the cached FE models and ROMs, most recently used first")
    cl = act.add_parser("clean", help="remove stale entries (beyond --keep per body and kind) and the temporary "
                                      "folders of killed runs (a live run's are locked and stay)")
    cl.add_argument("--all", action="store_true", help="remove every cache entry instead")
    cl.add_argument("--keep", type=int, default=cache.KEEP,
                    help=f"entries kept per body name and kind (default {cache.KEEP})")
    for sp in (ls, cl):
        sp.add_argument("--build-dir", default=str(cache.BUILD_DIR), help="the cache folder (default build)")
        common(sp)
    return p


def _preprocess(scene_path, body, out, build_dir, progress):
    from mpi4py import MPI

    from preprocess import preprocess_body

    from contracts.scene import load_scene
    scene = load_scene(scene_path)
    summary = preprocess_body(scene, body, out, MPI.COMM_WORLD, progress, build_dir)
    if out is None and MPI.COMM_WORLD.rank == 0:
        cache.bound(build_dir, body, progress)
    return summary, MPI.COMM_WORLD.rank


def _reduce(scene_path, body, out, build_dir, progress):
    from contracts.scene import load_scene
    scene = load_scene(scene_path)
    if scene.body(body)["model"] == "beam":          # the seed's route: numpy only, serial
        from reduce.beam import reduce_beam
        rank = interrupt.launch_rank()               # under mpirun rank 0 alone builds it
        summary = reduce_beam(scene, body, out, build_dir, progress) if rank == 0 else None
    else:
        from mpi4py import MPI

        from reduce import reduce_body
        summary, rank = reduce_body(scene, body, out, build_dir, MPI.COMM_WORLD, progress), MPI.COMM_WORLD.rank
    if rank == 0:                                    # the FE model, and the ROM without -o, went into the cache
        cache.bound(build_dir, body, progress)
    return summary, rank


def _human_reduce(s: dict) -> str:
    lines = [f"body {s['body']}: {s['method']}, {s['modes']} modes ({s['normal_modes']} normal, "
             f"{s['constraint_modes']} constraint) from {s['dofs']} dofs"]
    lines.append("  frequencies (Hz): " + ", ".join(f"{f:.6g}" for f in s["frequencies_hz"]))
    lines.append(f"  wrote {s['rom']}")
    lines.append(f"  wall time {s['wall_s']:.2f} s")
    return "\n".join(lines)


def _export(args, progress):
    from .export import check_target, export_body
    check_target(args.to)
    return export_body(args.source, args.body, args.to, args.out, args.build_dir, progress), 0


def _human_export(s: dict) -> str:
    modes = f", {s['modes']} {s['method']} modes" if "modes" in s else ""
    return (f"body {s['body']}: {s['nodes']} nodes, {_elements(s)}{modes}, interfaces "
            f"{', '.join(s['interfaces']) or 'none'}\n  wrote {s['output']} ({s['to']})\n  wall time {s['wall_s']:.2f} s")


def _simulate(scene_path, out, build_dir, progress, accuracy=None, frames=None):
    from .simulation import simulate_scene
    from contracts.scene import load_scene
    scene = load_scene(scene_path)
    if frames is not None:
        if not 2 <= frames <= 100_000:
            raise InputError("--frames", frames, "allowed: an integer from 2 to 100000 (first and last step are kept)")
        scene.data["output"] = {"frames": frames}                  # instead of the scene's count or interval
    if accuracy is not None:
        from contracts.references import check_references
        from contracts.scene import target_problem
        if target_problem(accuracy):
            raise InputError("--accuracy", accuracy, target_problem(accuracy))
        scene.data["accuracy"]["target"] = accuracy
        check_references(scene.data, scene.resolve)          # a target needs a sensor on a flexible body
    return simulate_scene(scene, out, build_dir, progress), 0


def _human_simulate(s: dict) -> str:
    lines = [f"{s['steps']} steps in {s['wall_s']:.2f} s (time integration {s['integrate_s']:.2f} s)",
             f"  energy {s['energy']['initial']:.6g} J -> {s['energy']['final']:.6g} J, "
             f"max constraint violation {s['max_constraint_violation']:.2e} m"]
    sc = s.get("step_control")
    if sc is not None:
        lines.insert(1, f"  step-size control: steps from {sc['h_min']:.3g} to {sc['h_max']:.3g} s, "
                        f"{sc['rejected']} taken again shorter")
    tgt = s.get("accuracy_target")
    if tgt is not None:
        from .accuracy_target import model_label
        lines.append(f"  accuracy target {tgt['target']:g} met for the sources estimated "
                     f"({', '.join(x.replace('_', ' ') for x in tgt['estimated'])}) after {len(tgt['models'])} "
                     f"model(s), {tgt['cost_s']:.3g} s:")
        lines += [f"    {i + 1}. {model_label(m)}: estimated {100 * m['total_rel']:.3g} %, dominant {m['dominant'].replace('_', ' ')}, "
                  f"{m['simulate_s'] + m['estimate_s']:.3g} s" for i, m in enumerate(tgt["models"])]
    for name, a in s.get("accuracy", {}).items():
        pct = lambda v: "not estimated" if v is None else f"{100 * v:.3g} %"  # noqa: E731
        lines.append(f"  sensor {name}: max deflection {a['signal_m']:.3g} m, estimated error "
                     f"{pct(a['total_rel'])} of it{'' if a['complete'] else ' (a lower bound)'}: "
                     + ", ".join(f"{k.replace('_', ' ')} {pct(a[k]['rel'])}" for k in
                                 ("time_step", "modes", "mesh", "model_form")))
    lines += [f"  wrote {v}" for v in s["outputs"].values()]
    return "\n".join(lines)


def _animate(args, progress):
    from .animate import animate
    return animate(args.dir, args.out, args.scale, args.time, args.fps, progress), 0


def _human_animate(s: dict) -> str:
    return (f"rendered {s['frames']} frame(s) of {', '.join(s['bodies'])} (t = {s['t'][0]:.6g} to {s['t'][1]:.6g} s), "
            f"deformation x {s['scale']:.3g}, colour: {s['colour'].replace('_', ' ')}, "
            f"{s['per_frame_s']:.2f} s per frame\n  wrote {s['output']}")


def _study(args, progress):
    from .study import parse_vary
    from .study_runner import run_study
    knobs = [parse_vary(v) for v in args.vary]
    return run_study(args.scene, knobs, args.out, args.reference, args.sensor, args.jobs, progress, args.target,
                     args.estimate, args.executor), 0


def _human_study(s: dict) -> str:
    lines = [f"{s['runs']} runs ({s['failed']} failed) in {s['wall_s']:.1f} s with {s['jobs']} process(es) at a time; "
             f"sensor {s['sensor']}, reference {s['reference']}"]
    for r in s["rows"]:
        knobs = ", ".join(f"{k}={v}" for k, v in r["settings"].items())
        if r["status"] != "ok":
            lines.append(f"  run {r['run']:3d} {knobs}: {r['diagnosis']}")
        elif r.get("max_defl_err_rel") is not None:
            est = (f" (its own estimate {r['est_total_rel']:.3g})" if r.get("est_total_rel") is not None else "")
            lines.append(f"  run {r['run']:3d} {knobs}: {r['total_s']:.3g} s, deflection error "
                         f"{r['max_defl_err_rel']:.3g} of the deflection signal{est}, {r['max_err_m']:.3g} m in "
                         f"position{'  (Pareto)' if r['pareto'] else ''}")
        elif r.get("max_err_rel") is not None:
            lines.append(f"  run {r['run']:3d} {knobs}: {r['total_s']:.3g} s, max error {r['max_err_m']:.3g} m, "
                         f"{r['max_err_rel']:.3g} of the excursion{'  (Pareto)' if r['pareto'] else ''}")
        else:
            lines.append(f"  run {r['run']:3d} {knobs}: {r['total_s']:.3g} s, {r['diagnosis']}")
    if s.get("target"):
        run = s["target"]["run"]
        lines.append(f"  target {s['target']['target']:g}: " + (f"run {run} is the cheapest that meets it"
                                                               if run is not None else "no run meets it"))
    lines += [f"  wrote {v}" for v in s["outputs"].values()]
    return "\n".join(lines)


def _cache(args, progress):
    """`ffrf cache list|clean`: the entries, or what was removed."""
    folder = Path(args.build_dir)
    if not folder.is_dir():
        raise InputError("--build-dir", args.build_dir, f"{'is a file' if folder.exists() else 'no such folder'}; "
                         "allowed: an existing build cache folder")
    if args.action == "list":
        return {"build_dir": str(folder), "entries": [_entry_json(e) for e in cache.entries(folder)]}, 0
    if args.keep < 1:
        raise InputError("--keep", args.keep, "allowed: an integer >= 1 (use --all to empty the cache)")
    removed = cache.clean(folder, everything=args.all, keep=args.keep, progress=progress)
    return {"build_dir": str(folder), "removed": [str(p) for p in removed],
            "kept": [_entry_json(e) for e in cache.entries(folder)]}, 0


def _entry_json(e) -> dict:
    return {"body": e.name, "kind": e.kind, "hash": e.hash, "files": [str(p) for p in e.files],
            "bytes": e.size, "last_used": e.last_used}


def _human_cache(s: dict) -> str:
    from datetime import datetime
    listed = s.get("entries", s.get("kept"))
    lines = [f"removed {len(s['removed'])} file(s) from {s['build_dir']}"] if "removed" in s else []
    lines.append(f"{len(listed)} cache entr{'y' if len(listed) == 1 else 'ies'} in {s['build_dir']}"
                 + (", most recently used first:" if listed else ""))
    for e in listed:
        used = datetime.fromtimestamp(e["last_used"]).strftime("%Y-%m-%d %H:%M:%S")
        lines.append(f"  {e['body']:<16} {e['kind']:<3} {e['hash']}  {e['bytes'] / 1e6:9.2f} MB  used {used}")
    return "\n".join(lines)


def _elements(summary: dict) -> str:
    """'1008 C3D4', '48 C3D8', '2400 P2 tetrahedra': what the body is made of."""
    return ", ".join(f"{n} {name}" for name, n in summary["elements"].items())


def _human(summary: dict) -> str:
    lines = [f"body {summary['body']}: {_elements(summary)}, {summary['nodes']} nodes, "
             f"{summary['dofs']} dofs"
             + (f", mesh quality min {summary['quality']['min']:.3f}" if summary["quality"] else ", imported")]
    lines.append(f"  mass {summary['mass']:.6g} kg, volume {summary['volume']:.6g} m^3"
                 + (f" (CAD {summary['cad_volume']:.6g})" if summary.get("cad_volume") else ""))
    lines.append("  center of mass [" + ", ".join(f"{c:.6g}" for c in summary["center_of_mass"]) + "] m")
    lines.append("  inertia about the center of mass (kg m^2):")
    lines += ["    [" + ", ".join(f"{c: .6e}" for c in row) + "]" for row in summary["inertia"]]
    for name, n in summary["interfaces"].items():
        lines.append(f"  interface {name}: {n} nodes")
    lines += [f"  wrote {v}" for v in summary["outputs"].values()]
    lines.append(f"  wall time {summary['wall_s']:.2f} s")
    return "\n".join(lines)


def _check_launch(args):
    """Under mpirun with several ranks, simulate and demo are refused (each rank would run the
    whole scene and write the same results); what mpirun serves is named."""
    size = interrupt.launch_size()
    if size > 1 and args.command in ("simulate", "demo"):
        raise InputError("mpirun -n", size, f"`{args.command}` runs in one process; under mpirun: `preprocess` and "
                         "`reduce` (distributed over the ranks) and `study --executor mpi`: reduce the scene's large "
                         "bodies with mpirun -n N ffrf reduce SCENE --body NAME, then run ffrf simulate SCENE, "
                         "which finds their ROMs in the build cache")


def _check_outputs(args):
    """Output paths are refused before any scene is loaded or anything built: one that is the
    scene file itself, and a results folder that is, holds or lies in the build cache (the
    cache's files would sit among the results, and the folder could not be rewritten)."""
    out = getattr(args, "out", None)
    scene = getattr(args, "scene", None) or getattr(args, "source", None)
    if out is not None:
        if scene is not None and os.path.realpath(out) == os.path.realpath(scene):    # a symlink loop: no error here
            raise InputError("--out", str(out), "is the scene file it reads; allowed: another path")
        check = {"preprocess": check_output_file, "reduce": check_output_file,
                 "study": lambda p, f: check_results_folder(p, f, STUDY_ENTRIES, "study"),
                 "animate": check_output_file, "export": check_output_file}
        check.get(args.command, check_results_folder)(out, "--out")
    build = getattr(args, "build_dir", None) if args.command != "cache" else None
    if build is not None:
        check_output_dir(build, "--build-dir")
        if out is not None and args.command in ("simulate", "demo"):
            a, b = Path(os.path.realpath(out)), Path(os.path.realpath(build))
            if a == b or a in b.parents or b in a.parents:
                raise InputError("--build-dir", str(build), f"{'is' if a == b else 'overlaps'} the results folder "
                                 f"--out {out}; allowed: a folder apart from it")


def _keep_traceback() -> str:
    """Write the current exception's traceback to a new file in the temporary folder; its path."""
    import tempfile
    import traceback

    fd, path = tempfile.mkstemp(prefix="ffrf-traceback-", suffix=".txt")
    with os.fdopen(fd, "w") as f:
        f.write(traceback.format_exc())
    return path


SPMD = ("preprocess", "reduce")                      # the commands every rank of mpirun runs


def main(argv=None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:                         # `ffrf` alone: what it can do
        parser.print_help()
        return 0
    logging.getLogger().setLevel(logging.WARNING)   # FFCx logs each form compilation at INFO
    # numpy's overflow and invalid-value warnings: bad numbers are refused by name, not by these
    warnings.filterwarnings("ignore", category=RuntimeWarning)
    if args.command in SPMD and interrupt.launch_size() > 1:
        from mpi4py import MPI

        from contracts.parallel import LeaveTogether
        together = LeaveTogether(MPI.COMM_WORLD)
        return together.leave(_run(args))
    return _run(args)


def _run(args) -> int:
    """The command; its exit code."""
    progress = Progress(enabled=not args.quiet)
    try:
        _check_launch(args)
        _check_outputs(args)
        if args.command == "preprocess":
            summary, rank = _preprocess(args.scene, args.body, args.out, args.build_dir, progress)
            text = _human
        elif args.command == "reduce":
            summary, rank = _reduce(args.scene, args.body, args.out, args.build_dir, progress)
            text = _human_reduce
        elif args.command == "export":
            summary, rank = _export(args, progress)
            text = _human_export
        elif args.command == "study":
            summary, rank = _study(args, progress)
            text = _human_study
        elif args.command == "animate":
            summary, rank = _animate(args, progress)
            text = _human_animate
        elif args.command == "cache":
            summary, rank = _cache(args, progress)
            text = _human_cache
        elif args.command == "simulate":
            summary, rank = _simulate(args.scene, args.out, args.build_dir, progress, args.accuracy, args.frames)
            text = _human_simulate
        else:  # demo: the main job on the bundled default scene, to an accuracy target
            summary, rank = _simulate(DEFAULT_SCENE, args.out, args.build_dir, progress, args.accuracy)
            summary["scene"] = str(DEFAULT_SCENE)
            text = lambda s: f"scene {s['scene']}\n" + _human_simulate(s) + \
                f"\nopen {Path(args.out) / 'animation.pvd'} in ParaView (or: ffrf animate {args.out}); " \
                f"plots: {args.out}/*.png"  # noqa: E731
    except (InputError, SimulationError) as e:
        if interrupt.launch_rank() == 0:
            print("ffrf: error: " + " ".join(str(e).splitlines()), file=sys.stderr)
        return 2
    except KeyboardInterrupt:                        # atomic writes have removed their temporary files
        interrupt.report()
        return interrupt.EXIT_CODE
    except OSError as e:                             # the file system said no: a path and why
        reason = (str(e.strerror or e).splitlines() or [type(e).__name__])[0]
        print(f"ffrf: error: {e.filename or e.filename2 or ''}: {reason}", file=sys.stderr)
        return 2
    except Exception as e:                           # a defect: one line, the traceback kept for the report
        log = _keep_traceback()
        print(f"ffrf: internal error: {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''} "
              f"(please report it with {log})", file=sys.stderr)
        return 1
    if rank == 0:
        print(json.dumps(summary) if args.json else text(summary), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
