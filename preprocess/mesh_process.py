"""Run gmsh's part of preprocessing in a child process (mesh_worker.py) and take its mesh back.

gmsh can abort the interpreter (SIGABRT from a C++ assertion, after minutes); in a child that
is one line naming the body and the mesh size. The child is a fresh `python -m` (~0.5 s of
imports), not a fork: mpi4py has initialised MPI in this process by now, Open MPI supports
fork() after MPI_Init only on some transports (Open MPI FAQ, "fork()"), and this process has
threads; the child imports no MPI. Results come back as files, no pickle: the mesh as gmsh
binary .msh, the rest as JSON. Its progress lines arrive through a pipe and are printed here as
they come; gmsh's and OpenCASCADE's own prints go to a log file, shown only for a defect.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

from contracts.errors import InputError
from contracts.progress import Progress


# the folder this `preprocess` package was imported from: the child imports the same code
SOURCE_ROOT = str(Path(__file__).resolve().parent.parent)


def worker_command(request: Path, progress_fd: int) -> list[str]:
    # -P: no current folder on sys.path (a `preprocess` folder there would shadow this one)
    return [sys.executable, "-P", "-m", "preprocess.mesh_worker", str(request), str(progress_fd)]


def run_child(cmd: list[str], progress_fd: int, read_fd: int, stream, log: Path) -> int:
    """Start `cmd` with `progress_fd` open in it, copy what it writes there to `stream` line by
    line until it exits; its return code (negative: killed by that signal)."""
    with open(log, "wb") as out:
        env = os.environ | {"PYTHONPATH": os.pathsep.join(filter(None, [SOURCE_ROOT, os.environ.get("PYTHONPATH")]))}
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=out, stderr=out, pass_fds=(progress_fd,), env=env)
    os.close(progress_fd)
    with os.fdopen(read_fd, "r", errors="replace") as lines:
        for line in lines:
            stream.write(line)
            stream.flush()
    code = proc.wait()
    proc.stdin.close()
    return code


def died(code: int, body: dict, where: str) -> InputError:
    """A child ended by a signal (SIGABRT: gmsh's abort) as the one-line error of its mesh size."""
    name = signal.Signals(-code).name if -code in signal.valid_signals() else f"signal {-code}"
    return InputError(f"{where}.mesh.size", body["mesh"]["size"],
                      f"gmsh ended the meshing of body {body['name']} with {name}; allowed: another "
                      f"mesh.size, mesh.algorithm (now '{body['mesh']['algorithm']}') or interface mesh_size")


def mesh_in_child(body: dict, base_dir: Path, where: str, progress: Progress, workdir: Path,
                  command=worker_command) -> dict:
    """Mesh `body` in a child process; returns the child's result (geometry, quality, times)
    with the path of the .msh file it wrote in `workdir`. The child's InputError is raised here."""
    request, result, msh, log = (workdir / n for n in ("request.json", "result.json", "mesh.msh", "gmsh.log"))
    request.write_text(json.dumps({
        "body": body, "base_dir": str(base_dir), "where": where, "msh": str(msh), "result": str(result),
        "progress": {"enabled": progress.enabled, "warnings": progress.warnings, "context": progress.context}}))
    read_fd, write_fd = os.pipe()
    code = run_child(command(request, write_fd), write_fd, read_fd, progress.stream, log)
    if code == -signal.SIGINT:                  # Ctrl-C reached the child first: the CLI's exit 130
        raise KeyboardInterrupt
    if code < 0:
        raise died(code, body, where)
    if code != 0 or not result.is_file():
        tail = log.read_text(errors="replace").strip().splitlines()[-1:] or ["no output"]
        raise RuntimeError(f"the meshing process of body {body['name']} failed (exit {code}): {tail[0]}")
    out = json.loads(result.read_text())
    if "error" in out:
        raise InputError(*out["error"])
    out["msh"] = str(msh)
    return out
