"""The solver kernels a scene's runs will call, known from the scene alone and compiled in a
background process while its bodies are meshed and reduced: numba's one-time compile
(COMPILE_SECONDS) then overlaps the FE work instead of following it.

    python -m multibody.compile_ahead '[planar, [load codes], project]' | SCENE.toml | all

compiles the kernels for those kernels.switches arguments (or a scene's) into numba's cache,
which writes each file atomically, and prints the seconds it took. Nothing depends on it being
right: a run whose kernels are still missing compiles them itself (multibody.simulate).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from contracts.progress import Progress
from contracts.scene import Scene

from . import kernels
from .forces import KINDS as LOAD_KINDS
from .generalized_alpha import UNDAMPED_RHO_INF

COMPILE_SECONDS = {"3-D": 55, "planar": 40}  # the first compile, quiet 2-core machine (bench/RESULTS.md)


def switch_args(scene: Scene) -> tuple:
    """(planar, load codes, project) of the system a run of `scene` builds, as kernels.switches
    takes them (System.use_projection)."""
    data, solver = scene.data, scene.data["solver"]
    codes = tuple(sorted({LOAD_KINDS[f["type"]].code for f in data["forces"]}))
    project = solver["method"] == "generalized-alpha" and solver["rho_inf"] > UNDAMPED_RHO_INF
    return bool(data["scene"]["planar"]), codes, project


def every_switch_set() -> list:
    """kernels.switches of every system (frame x loads x velocity projection), the most used first:
    3-D and planar without the velocity projection (rho_inf <= UNDAMPED_RHO_INF), with it, then
    with loads and springs."""
    codes = ((), (LOAD_KINDS["force"].code,), (LOAD_KINDS["spring-damper"].code,))
    return [kernels.switches(planar, c, project) for c in codes for project in (False, True) for planar in (False, True)]


class Ahead:
    """A background compile: `wait` for it before the first run."""

    def __init__(self, proc: subprocess.Popen):
        self.proc, self.t0 = proc, time.perf_counter()

    def running(self) -> bool:
        return self.proc.poll() is None

    def wait(self, progress: Progress):
        if self.proc is None:
            return
        if self.running():
            progress.say(f"waiting for the solver kernels' compile ({time.perf_counter() - self.t0:.0f} s so far) ...")
        t_wait = time.perf_counter()
        out, err = self.proc.communicate()
        waited = time.perf_counter() - t_wait
        if self.proc.returncode == 0:
            spent = float(out.split()[-1])
            progress.times["compile"] = spent
            progress.say(f"compiled the solver kernels in the background: {spent:.1f} s, {waited:.1f} s of it waited for")
        else:
            last = (err.strip().splitlines() or ["no message"])[-1]
            progress.warn(f"the background compile of the solver kernels failed ({last}); the run compiles them")
        self.proc = None

    def stop(self):
        """End the compile if it still runs (the run failed or was interrupted): by SIGINT, so that
        numba removes the temporary file of a cache entry it was writing."""
        if self.proc is not None and self.running():
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.proc = None


def start(scene: Scene, progress: Progress) -> Ahead | None:
    """Start compiling the kernels of runs of `scene` (and of its variants: none changes the
    switches) in the background; None when numba has them already (or is not installed)."""
    args = switch_args(scene)
    if kernels.compiled([kernels.switches(*args)]):
        return None
    progress.say(f"compiling the solver kernels once, in the background while the bodies are built "
                 f"(~{COMPILE_SECONDS['planar' if args[0] else '3-D']} s; cached afterwards)")
    root = str(Path(__file__).resolve().parents[1])               # the child imports this very code
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")]))}
    proc = subprocess.Popen([sys.executable, "-m", "multibody.compile_ahead", json.dumps(args)], env=env,
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return Ahead(proc)


def main(argv) -> int:
    """argv[1]: the switch arguments as JSON, a scene file (`make` compiles the demo's kernels
    while apt installs the FE stack), or `all` (every_switch_set: the test session's)."""
    try:
        if argv[1] == "all":
            sws = every_switch_set()
        elif argv[1].endswith(".toml"):
            from contracts.scene import load_scene
            sws = [kernels.switches(*switch_args(load_scene(argv[1])))]
        else:
            sws = [kernels.switches(*json.loads(argv[1]))]
        t0 = time.perf_counter()
        kernels.warm_up(sws)
        print(f"{time.perf_counter() - t0:.3f}")
        return 0
    except KeyboardInterrupt:              # Ctrl-C reaches the whole process group: the run says it
        return 130


if __name__ == "__main__":
    sys.exit(main(sys.argv))
