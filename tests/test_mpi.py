"""preprocess under mpirun -n 2 gives the serial mass properties and one set of outputs."""
import json

import numpy as np
import pytest

from conftest import ROOT, run_ffrf, run_json
from preprocess import read_fe_body
from preprocess.mass_properties import mass_properties

pytestmark = pytest.mark.mpi
SCENE = ROOT / "scenes" / "flexible_pendulum.toml"


def test_mpirun_2_matches_serial(tmp_path):
    serial = run_json("preprocess", SCENE, "--body", "rod", "-o", tmp_path / "serial" / "rod.fe.h5")
    par = run_json("preprocess", SCENE, "--body", "rod", "-o", tmp_path / "mpi" / "rod.fe.h5", mpi=2)
    assert par["mpi_ranks"] == 2
    # The same gmsh mesh, assembled in two pieces: sums in another order, so round-off only.
    assert par["mass"] == pytest.approx(serial["mass"], rel=1e-12)
    J_s, J_p = np.array(serial["inertia"]), np.array(par["inertia"])
    assert np.abs(J_p - J_s).max() < 1e-12 * np.abs(J_s).max()
    assert np.abs(np.subtract(par["center_of_mass"], serial["center_of_mass"])).max() < 1e-12
    for key in ("nodes", "dofs", "cells", "interfaces"):
        assert par[key] == serial[key]
    # One set of outputs (rank 0 writes), no stray temporary files.
    assert sorted(p.name for p in (tmp_path / "mpi").iterdir()) == ["rod.fe.h5", "rod.mesh.vtu"]
    # The gathered file is a whole model: its own mass properties are the serial ones.
    body = read_fe_body(tmp_path / "mpi" / "rod.fe.h5")
    mp = mass_properties(body.M_s, body.nodes)
    assert mp["mass"] == pytest.approx(serial["mass"], rel=1e-12)
    assert np.abs(mp["inertia"] - J_s).max() < 1e-12 * np.abs(J_s).max()
    # Node numbering differs between partitions, the spectrum of K does not: compare traces.
    serial_body = read_fe_body(tmp_path / "serial" / "rod.fe.h5")
    assert body.K.diagonal().sum() == pytest.approx(serial_body.K.diagonal().sum(), rel=1e-12)


def _schema(path):
    import h5py
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: out.__setitem__(name, getattr(obj, "shape", None)))
        out["@attrs"] = sorted(f.attrs)
    return out


def test_reduce_mpirun_2_matches_serial(tmp_path):
    serial = run_json("reduce", SCENE, "--body", "rod", "--build-dir", tmp_path / "serial")
    par = run_json("reduce", SCENE, "--body", "rod", "--build-dir", tmp_path / "mpi", mpi=2)
    assert par["mpi_ranks"] == 2 and par["modes"] == serial["modes"]
    # The same mesh and the same converged eigenpairs (residual es.TOL), partitioned differently.
    f_s, f_p = np.array(serial["frequencies_hz"]), np.array(par["frequencies_hz"])
    assert np.abs(f_p / f_s - 1).max() < 1e-8
    assert _schema(par["rom"]) == _schema(serial["rom"])
    suffixes = sorted(p.name.removeprefix("rod-")[12:] for p in (tmp_path / "mpi").iterdir())
    assert suffixes == [".fe.h5", ".mesh.vtu", ".rom.h5"]


OUT_OF_CORE = """
import json, os, sys
sys.path.insert(0, {tests!r})
from mpi4py import MPI
from conftest import scene_dict, solid_body
from contracts.scene import scene_from_dict
from reduce import reduce_body
face = {{"center": [-0.5, 0, 0], "select": {{"plane": {{"point": [-0.5, 0, 0], "normal": [1, 0, 0]}}}}}}
scene = scene_from_dict(scene_dict(solid_body(geometry={{"box": [1.0, 0.1, 0.1]}}, size=0.03, interfaces={{"root": face}},
                                              reduction={{"method": "craig-bampton", "modes": 20, "frame": "root"}})))
runs = [reduce_body(scene, "bar", out={out!r} + "/in.rom.h5", build_dir={out!r})]
os.environ["FFRF_REDUCE_MEMORY"] = "1e6"
runs.append(reduce_body(scene, "bar", out={out!r} + "/ooc.rom.h5", build_dir={out!r}))
if MPI.COMM_WORLD.rank == 0:
    print(json.dumps([r["frequencies_hz"] for r in runs]))
"""


def test_reduce_mpirun_2_out_of_core_matches_in_core(tmp_path):
    """Under mpirun, with less memory said to be free (FFRF_REDUCE_MEMORY) than MUMPS's in-core
    estimate, reduce factorises out of core (the 1:10 box of test_reduce_eigensolver.py, 1.4e4
    DOFs), says so once, removes its factor files, and gives the in-core frequencies of the same
    FE file to 1e-10 (the same pairs, each converged to es.TOL)."""
    import os
    import subprocess
    import sys

    temp = tmp_path / "temp"
    temp.mkdir()
    script = tmp_path / "ooc.py"
    script.write_text(OUT_OF_CORE.format(tests=str(ROOT / "tests"), out=str(tmp_path)))
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OPENBLAS_NUM_THREADS="1",
               OMPI_MCA_rmaps_base_oversubscribe="1", TMPDIR=str(temp), PYTHONPATH=str(ROOT))
    p = subprocess.run(["mpirun", "-n", "2", "--oversubscribe", sys.executable, str(script)], capture_output=True,
                       text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stderr
    lines = [line for line in p.stderr.splitlines() if "out of core" in line]
    assert len(lines) == 1 and str(temp) in lines[0], p.stderr
    assert list(temp.iterdir()) == []
    f_in, f_ooc = (np.array(f) for f in json.loads(p.stdout.strip().splitlines()[-1]))
    assert np.abs(f_ooc / f_in - 1).max() < 1e-10


TIMING = {"preprocess_s", "reduce_s", "simulate_s", "total_s", "peak_rss_mb", "estimate_s", "pareto"}


def test_a_study_on_mpi_workers_gives_the_local_rows(tmp_path):
    """`ffrf study --executor mpi` under mpirun (mpi4py.futures: rank 0 plans, the other ranks
    start the runs' processes, on any node) gives the rows of the local executor but for the
    timing columns (and the Pareto front, which follows from them); FE model and ROMs built there."""
    import csv
    import os
    import subprocess
    import sys

    scene = tmp_path / "flex.toml"
    scene.write_text(SCENE.read_text().replace("t_end = 1.0", "t_end = 0.01").replace("size = 0.01", "size = 0.04")
                     .replace("mesh_size = 0.005", "mesh_size = 0.02"))
    args = ["study", scene, "--vary", "modes=2,4", "--vary", "solver.dt=1e-3,5e-4", "--quiet"]
    run_json(*args, "--out", tmp_path / "local")
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OMPI_MCA_rmaps_base_oversubscribe="1")
    cmd = ["mpirun", "-n", "3", "--oversubscribe", sys.executable, "-m", "mpi4py.futures", "-m", "ffrf.cli",
           *map(str, args), "--out", str(tmp_path / "mpi"), "--executor", "mpi", "--json"]
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stderr
    rows = {}
    for kind in ("local", "mpi"):
        with open(tmp_path / kind / "study.csv", newline="") as f:
            rows[kind] = [{k: v for k, v in r.items() if k not in TIMING} for r in csv.DictReader(f)]
    assert len(rows["mpi"]) == 4 and all(r["status"] == "ok" for r in rows["mpi"])
    assert rows["mpi"] == [{**r, "sensors_csv": r["sensors_csv"].replace("/local/", "/mpi/")} if "sensors_csv" in r
                           else r for r in rows["local"]]


def test_a_numba_kernel_under_mpirun_leaves_stdout_to_the_caller(tmp_path):
    # under mpirun stdout is a terminal: numba's coloured error messages (colorama) wrote an
    # escape code there at exit, after a command's JSON, once a kernel had run
    import os
    import subprocess
    import sys

    script = ("import json, numpy as np\n"
              "from multibody.kernels import rotation_matrix\n"
              "print(json.dumps({'a00': float(rotation_matrix(np.array([1.0, 0.0, 0.0, 0.0]))[0, 0])}))\n")
    env = {**os.environ, "OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
           "PYTHONPATH": str(ROOT)}
    env.pop("NUMBA_DISABLE_ERROR_MESSAGE_HIGHLIGHTING", None)    # as a user's shell has it: unset
    p = subprocess.run(["mpirun", "-n", "1", "--oversubscribe", sys.executable, "-c", script], cwd=tmp_path,
                       env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert p.stdout == '{"a00": 1.0}\n', repr(p.stdout)


def _mpirun_script(script, cwd):
    """`script` run by Python under mpirun -n 2 (the CLI's own runs: conftest.run_ffrf)."""
    import os
    import subprocess
    import sys
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", PYTHONPATH=str(ROOT))
    return subprocess.run(["mpirun", "-n", "2", "--oversubscribe", sys.executable, str(script)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


LEFT_WAITING = """
import sys
from mpi4py import MPI
from contracts.parallel import LeaveTogether
together = LeaveTogether(MPI.COMM_WORLD, wait_s={wait})
if MPI.COMM_WORLD.rank == 0:
    print("ffrf: error: rank 0 alone", file=sys.stderr, flush=True)
    sys.exit(together.leave(2))
{rank_1}
"""


def test_a_rank_that_fails_alone_ends_the_job_instead_of_leaving_the_others_waiting(tmp_path):
    """Rank 1 waits in a broadcast that rank 0, ending with an error, never makes: without
    LeaveTogether mpirun would wait for ever; with it the job ends with rank 0's code once
    its wait (1 s here) is over. Where rank 1 reaches the end too, the job ends without the
    wait, every rank with the larger code."""
    import time
    script = tmp_path / "alone.py"
    script.write_text(LEFT_WAITING.format(wait=1.0, rank_1="MPI.COMM_WORLD.Bcast(bytearray(8), root=0)"))
    t0 = time.monotonic()
    p = _mpirun_script(script, tmp_path)
    assert p.returncode == 2 and "rank 0 alone" in p.stderr, p.stderr
    assert time.monotonic() - t0 < 60
    script.write_text(LEFT_WAITING.format(wait=1e6, rank_1="sys.exit(together.leave(0))"))   # no abort: the
    p = _mpirun_script(script, tmp_path)                                                 # ranks' codes reduced
    assert p.returncode == 2, p.stderr


def test_reduce_a_beam_under_mpirun_builds_once_and_refuses_on_every_rank(tmp_path):
    """The beam route is serial: under mpirun rank 0 alone builds the ROM and prints; its
    refusal of the input ends every rank with exit 2 (the others have nothing to wait for)."""
    scene = ROOT / "scenes" / "slider_crank_beam.toml"
    p = run_ffrf("reduce", scene, "--body", "rod", "--build-dir", tmp_path / "b", "--json", "--quiet", cwd=tmp_path,
                 mpi=2)
    assert p.returncode == 0, p.stderr
    assert len(p.stdout.splitlines()) == 1 and json.loads(p.stdout)["modes"] == 2
    bad = tmp_path / "bad.toml"
    text = scene.read_text()
    assert "elements = 8" in text and "modes = 2 }" in text
    bad.write_text(text.replace("elements = 8", "elements = 2").replace("modes = 2 }", "modes = 40 }"))
    p = run_ffrf("reduce", bad, "--body", "rod", "--build-dir", tmp_path / "c", "--quiet", cwd=tmp_path, mpi=2)
    assert p.returncode == 2 and p.stdout == ""
    said = [line for line in p.stderr.splitlines() if line.startswith("ffrf:")]
    assert len(said) == 1 and said[0].startswith("ffrf: error: bodies.rod.reduction.modes = 40: allowed:"), p.stderr
    assert not (tmp_path / "c").exists() or not list((tmp_path / "c").glob("*.rom.h5"))


def test_simulate_under_mpirun_is_refused_and_uses_the_roms_mpirun_reduced(tmp_path):
    """`mpirun -n 2 ffrf simulate` is refused in one line naming what mpirun serves (each rank
    would run the whole scene); the ROM `mpirun -n 2 ffrf reduce` put in the build cache is the
    one a serial `ffrf simulate` then runs with."""
    scene = tmp_path / "flex.toml"
    scene.write_text(SCENE.read_text().replace("t_end = 1.0", "t_end = 0.01").replace("size = 0.01", "size = 0.04")
                     .replace("mesh_size = 0.005", "mesh_size = 0.02") + "\n[accuracy]\nestimate = false\n")
    build = tmp_path / "build"
    p = run_ffrf("simulate", scene, "--out", tmp_path / "out", "--build-dir", build, "--quiet", cwd=tmp_path, mpi=2)
    said = [line for line in p.stderr.splitlines() if line.startswith("ffrf:")]
    assert p.returncode == 2 and len(said) == 1 and said[0].startswith("ffrf: error: mpirun -n = 2:"), p.stderr
    assert not (tmp_path / "out").exists() and not build.exists()
    rom = run_json("reduce", scene, "--body", "rod", "--build-dir", build, cwd=tmp_path, mpi=2)["rom"]
    p = run_ffrf("simulate", scene, "--out", tmp_path / "out", "--build-dir", build, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert f"ROM {rom} is up to date" in p.stderr
