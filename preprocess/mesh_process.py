"""Run gmsh's part of preprocessing in a child process (mesh_worker.py) and take its mesh back.

gmsh can abort the interpreter (SIGABRT from a C++ assertion, after minutes); in a child that
is one line naming the body and the mesh size. The child is a fresh `python -m` (~0.17 s of
imports, gmsh's half of it), kept for the process's later meshes (an accuracy target meshes
each body at three sizes), not a fork: mpi4py has initialised MPI in this process by now, Open MPI supports
fork() after MPI_Init only on some transports (Open MPI FAQ, "fork()"), and this process has
threads; the child imports no MPI. Results come back as files, no pickle: the mesh as gmsh
binary .msh, the rest as JSON. Its progress lines arrive through a pipe and are printed here as
they come; gmsh's and OpenCASCADE's own prints go to a log file, shown only for a defect.
"""
from __future__ import annotations

import atexit
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

from contracts.errors import InputError
from contracts.progress import Progress


DONE = "\x00done"        # the line that ends a request's progress lines (mesh_worker.py)

# the folder this `preprocess` package was imported from: the child imports the same code
SOURCE_ROOT = str(Path(__file__).resolve().parent.parent)


def worker_command(progress_fd: int) -> list[str]:
    # -P: no current folder on sys.path (a `preprocess` folder there would shadow this one)
    return [sys.executable, "-P", "-m", "preprocess.mesh_worker", str(progress_fd)]


class Worker:
    """A meshing child started by `command(progress_fd)` (its stdout and stderr first to `log`),
    which serves one request after another (mesh_worker.py)."""

    def __init__(self, command, log: Path):
        read_fd, write_fd = os.pipe()
        env = os.environ | {"PYTHONPATH": os.pathsep.join(filter(None, [SOURCE_ROOT, os.environ.get("PYTHONPATH")]))}
        with open(log, "wb") as out:
            self.proc = subprocess.Popen(command(write_fd), stdin=subprocess.PIPE, stdout=out, stderr=out,
                                         pass_fds=(write_fd,), env=env)
        os.close(write_fd)
        self.lines = os.fdopen(read_fd, "r", errors="replace")

    def mesh(self, request: Path, stream) -> int | None:
        """Send `request`, copy its progress lines to `stream` as they come; None once it is
        done, else the child's exit code (negative: killed by that signal): it ended."""
        try:
            self.proc.stdin.write(f"{request}\n".encode())
            self.proc.stdin.flush()
        except BrokenPipeError:
            return self.close()
        for line in self.lines:
            if line.rstrip("\n") == DONE:
                return None
            stream.write(line)
            stream.flush()
        return self.close()

    def close(self) -> int:
        """End the child (its stdin closed) and its return code."""
        try:
            self.proc.stdin.close()
        except BrokenPipeError:
            pass
        code = self.proc.wait()
        self.lines.close()
        return code


_shared: dict = {}          # the worker kept for the next mesh of this process


def _shared_worker(log: Path) -> Worker:
    """This process's meshing child, started (its first output to `log`) when there is none or
    the one there ended since its last mesh (killed from outside)."""
    worker = _shared.get("worker")
    if worker is not None and worker.proc.poll() is not None:
        worker.close()
        worker = None
    if worker is None:
        worker = _shared["worker"] = Worker(worker_command, log)
    return worker


def _close_shared():
    """At exit: end the meshing child; a Ctrl-C while it ends (its process group got the same
    SIGINT) kills it instead of printing a traceback after the run's one line."""
    if "worker" in _shared:
        worker = _shared.pop("worker")
        try:
            worker.close()
        except KeyboardInterrupt:
            worker.proc.kill()
            worker.proc.wait()


atexit.register(_close_shared)


def died(code: int, body: dict, where: str) -> InputError:
    """A child ended by a signal (SIGABRT: gmsh's abort) as the one-line error of its mesh size."""
    name = signal.Signals(-code).name if -code in signal.valid_signals() else f"signal {-code}"
    return InputError(f"{where}.mesh.size", body["mesh"]["size"],
                      f"gmsh ended the meshing of body {body['name']} with {name}; allowed: another "
                      f"mesh.size, mesh.algorithm (now '{body['mesh']['algorithm']}') or interface mesh_size")


def mesh_in_child(body: dict, base_dir: Path, where: str, progress: Progress, workdir: Path,
                  command=None) -> dict:
    """Mesh `body` in the meshing child, this process's one (started at its first mesh: ~0.17 s
    of imports saved on every mesh after) or, with `command`, one of its own; returns the child's
    result (geometry, quality, times) with the path of the .msh file it wrote in `workdir`. The
    child's InputError is raised here; a child that ended is not used again."""
    request, result, msh, log = (workdir / n for n in ("request.json", "result.json", "mesh.msh", "gmsh.log"))
    request.write_text(json.dumps({
        "body": body, "base_dir": str(base_dir), "where": where, "msh": str(msh), "result": str(result),
        "log": str(log), "progress": {"enabled": progress.enabled, "warnings": progress.warnings,
                                      "context": progress.context}}))
    worker = Worker(command, log) if command is not None else _shared_worker(log)
    code = worker.mesh(request, progress.stream)
    if code is not None or command is not None:        # ended, or not kept: not used again
        if _shared.get("worker") is worker:
            del _shared["worker"]
        if code is None:
            worker.close()
    if code == -signal.SIGINT:                  # Ctrl-C reached the child first: the CLI's exit 130
        raise KeyboardInterrupt
    if code is not None and code < 0:
        raise died(code, body, where)
    if code is not None or not result.is_file():
        tail = log.read_text(errors="replace").strip().splitlines()[-1:] if log.is_file() else []
        raise RuntimeError(f"the meshing process of body {body['name']} failed (exit {code}): "
                           f"{(tail or ['no output'])[0]}")
    out = json.loads(result.read_text())
    if "error" in out:
        raise InputError(*out["error"])
    out["msh"] = str(msh)
    return out
