"""The harness the bench/ scripts share: machine, quiet-machine wait, measurements, workers, box scene, RESULTS.md sections."""
from __future__ import annotations

# The scripts import it as `from harness import ...`: `python bench/NAME.py` puts bench/ first on sys.path.
# Standard library only at module level: the Exudyn worker imports this module in a venv of its own.
import contextlib
import json
import math
import os
import platform
import resource
import shlex
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MARK = "BENCH-RESULT "                # a worker's result: this prefix, then one line of JSON on stdout
MPI_ENV = {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1", "OPENBLAS_NUM_THREADS": "1"}


# ------------------------------------------------------------------ machine and command

def _proc_value(path: str, key: str) -> str | None:
    """What follows "key:" on the first line of a /proc file that starts with key; None if none."""
    try:
        with open(path) as f:
            for line in f:
                if line.startswith(key):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo), else what platform knows."""
    return _proc_value("/proc/cpuinfo", "model name") or platform.processor() or "unknown"


def memory_gib() -> float:
    """Total memory (/proc/meminfo), GiB; 0 where unknown."""
    kib = _proc_value("/proc/meminfo", "MemTotal:")                # "24576000 kB"
    return int(kib.split()[0]) * 1024 / 2**30 if kib else 0.0


def repo_commit() -> str:
    """The checkout under test: `git describe --always --dirty`, "?" without git."""
    try:
        out = subprocess.run(["git", "-C", str(ROOT), "describe", "--always", "--dirty"],
                             capture_output=True, text=True).stdout.strip()
    except OSError:
        return "?"
    return out or "?"


def module_versions(names) -> dict[str, str]:
    """`__version__` of each module (imported here), "not installed" or "?" where there is none."""
    versions = {}
    for name in names:
        try:
            versions[name] = str(__import__(name).__version__)
        except ImportError:
            versions[name] = "not installed"
        except Exception:  # noqa: BLE001 - report what is there
            versions[name] = "?"
    return versions


def machine(versions=()) -> dict:
    """Cores, CPU, memory, kernel, Python, load average (now), the commit, and the given modules' versions."""
    return {"nproc": os.cpu_count(), "model": cpu_model(), "mem_gib": memory_gib(), "kernel": platform.release(),
            "python": platform.python_version(), "load": os.getloadavg(), "commit": repo_commit(),
            "versions": module_versions(versions)}


def loadavg() -> str:
    """The 1, 5 and 15 minute load averages, as "0.12 0.34 0.56"."""
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def command_line(script: str, argv=None, python: str | None = ".venv/bin/python") -> str:
    """How this run was invoked, as a shell command from the repository root (argv: sys.argv[1:] if None)."""
    words = [f"bench/{Path(script).name}", *(sys.argv[1:] if argv is None else argv)]
    return shlex.join(([python] if python else []) + words)


def say(message: str):
    """Progress on stderr, "bench: " first."""
    print(f"bench: {message}", file=sys.stderr, flush=True)


# ------------------------------------------------------------------ waiting for a quiet machine

def _parent(pid: int) -> int | None:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return int(f.read().rsplit(")", 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return None


def _lineage(pid: int) -> set[int]:
    """pid and its ancestors."""
    line = set()
    while pid and pid > 1 and pid not in line:
        line.add(pid)
        pid = _parent(pid)
    return line


def other_bench_jobs() -> list[str]:
    """`pgrep -fa bench/` lines but this process, its ancestors and its descendants."""
    try:
        out = subprocess.run(["pgrep", "-fa", "bench/"], capture_output=True, text=True).stdout
    except FileNotFoundError:
        return []
    me = os.getpid()
    mine = _lineage(me)
    return [line for line in out.splitlines()
            if int(line.split()[0]) not in mine and me not in _lineage(int(line.split()[0]))]


def wait_for_other_jobs(max_s: float, poll: float = 15.0) -> list[str]:
    """Wait (at most max_s) while another bench/ job runs; returns those still running then."""
    t_end = time.monotonic() + max_s
    jobs = other_bench_jobs()
    while jobs and time.monotonic() < t_end:
        say(f"waiting for other benchmark jobs: {jobs[0][:100]}")
        time.sleep(poll)
        jobs = other_bench_jobs()
    if jobs:
        say(f"still running after {max_s:g} s, going on: {jobs}")
    return jobs


def busy_jiffies() -> int:
    """Clock ticks all cores spent busy since boot (/proc/stat: user, nice, system, irq, softirq)."""
    with open("/proc/stat") as f:
        user, nice, system, _idle, _iowait, irq, softirq = (int(x) for x in f.readline().split()[1:8])
    return user + nice + system + irq + softirq


def wait_idle(max_s: float, threshold: float = 0.3, window: float = 3.0) -> float:
    """Wait (at most max_s) until the machine keeps fewer than `threshold` cores busy over
    `window` seconds; returns the last measured load (cores)."""
    hz, t_end = os.sysconf("SC_CLK_TCK"), time.monotonic() + max_s
    while True:
        b0 = busy_jiffies()
        time.sleep(window)
        busy = (busy_jiffies() - b0) / hz / window
        if busy < threshold or time.monotonic() >= t_end:
            return busy


def wait_for_quiet(max_s: float) -> float:
    """Wait (at most max_s in all) until no other bench/ job runs and the machine is idle;
    returns the busy cores measured last."""
    t_end = time.monotonic() + max_s
    wait_for_other_jobs(max_s)
    return wait_idle(max(0.0, t_end - time.monotonic()))


class BusyMeter:
    """Over a `with` span: `others`, the cores the rest of the machine kept busy (this process and
    its waited-for children left out), `cpu_s`, the CPU seconds of those, and `wall_s`."""

    def __enter__(self):
        self._jiffies, self._times, self._t0 = busy_jiffies(), os.times(), time.perf_counter()
        return self

    def __exit__(self, *exc):
        times = os.times()
        self.wall_s = time.perf_counter() - self._t0
        self.cpu_s = sum(times[:4]) - sum(self._times[:4])     # user, system; self and children
        machine_s = (busy_jiffies() - self._jiffies) / os.sysconf("SC_CLK_TCK")
        self.others = max(0.0, (machine_s - self.cpu_s) / max(self.wall_s, 1e-9))


# ------------------------------------------------------------------ memory

def maxrss() -> int:
    """Peak resident memory of this process, KiB (Linux's ru_maxrss)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def gib(kib: float) -> float:
    return kib * 1024 / 2**30


def mem_progress():
    """A silent contracts.progress.Progress that also records in `peak_after` the peak RSS (KiB)
    reached by the end of each stage."""
    from contracts.progress import Progress

    class MemProgress(Progress):
        def __init__(self):
            super().__init__(enabled=False)
            self.peak_after: dict[str, int] = {}

        @contextlib.contextmanager
        def stage(self, name, what=""):
            try:
                with super().stage(name, what) as info:
                    yield info
            finally:
                self.peak_after[name] = maxrss()

    return MemProgress()


# ------------------------------------------------------------------ worker processes

def timed_on_ranks(comm, call):
    """call() on every rank of comm, from a barrier: (its result, wall seconds, the ranks' peak RSS in
    KiB, a list on rank 0 and None elsewhere)."""
    comm.Barrier()
    t0 = time.perf_counter()
    result = call()
    wall = time.perf_counter() - t0
    return result, wall, comm.gather(maxrss())


def emit(result: dict):
    """A worker's result, for run_worker to find on stdout."""
    print(MARK + json.dumps(result), flush=True)


def mpi_command(cmd: list[str], ranks: int, mpirun_args: str = "") -> tuple[list[str], dict]:
    """cmd and its environment as is (ranks <= 1) or under `mpirun -n ranks` (oversubscribed
    beyond the cores)."""
    env = dict(os.environ)
    if ranks <= 1:
        return cmd, env
    extra = ["--oversubscribe"] if ranks > (os.cpu_count() or 1) else []
    return ["mpirun", "-n", str(ranks), *extra, *mpirun_args.split(), *cmd], {**env, **MPI_ENV}


def run_worker(cmd: list[str], *, env=None, cwd=None, timeout=None) -> dict:
    """Run a worker process; its emitted result with `process_s` (wall, as seen from here),
    `cpu_s` and `others_busy_cores` added, or {"failed": True, ...} with its exit code and stderr."""
    with BusyMeter() as meter:
        proc = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith(MARK)]
    if proc.returncode != 0 or not lines:
        return {"failed": True, "cmd": shlex.join(cmd), "returncode": proc.returncode,
                "stderr": proc.stderr[-4000:], "process_s": meter.wall_s}
    result = json.loads(lines[-1][len(MARK):])
    result.update(process_s=meter.wall_s, cpu_s=meter.cpu_s, others_busy_cores=meter.others)
    return result


# ------------------------------------------------------------------ the steel box

BOX = (1.0, 0.1, 0.1)                                       # m, along x
STEEL = {"E": 2.1e11, "nu": 0.3, "rho": 7850.0}


def box_scene(size: float, order: int = 2, *, algorithm: str | None = None, reduction: dict | None = None,
              tip: bool = False) -> dict:
    """A scene of the steel box along x: interface `root`, the face x = -L/2 (rigid coupling, the
    Craig-Bampton frame), and with `tip` a ball interface at x = L/2 (so that interface selection
    runs on the full node set)."""
    lx, ly, lz = BOX
    interfaces = {"root": {"center": [-lx / 2, 0.0, 0.0], "coupling": "rigid",
                           "select": {"plane": {"point": [-lx / 2, 0.0, 0.0], "normal": [1.0, 0.0, 0.0]}}}}
    if tip:
        interfaces["tip"] = {"center": [lx / 2, 0.0, 0.0], "coupling": "average", "select": {"within": 0.5 * min(ly, lz)}}
    body = {"name": "box", "type": "flexible", "model": "solid", "geometry": {"box": list(BOX)},
            "material": dict(STEEL), "mesh": {"size": size, "order": order, **({"algorithm": algorithm} if algorithm else {})},
            "interfaces": interfaces}
    if reduction:
        body["reduction"] = reduction
    return {"bodies": [body]}


def size_for_dofs(dofs: float, order: int = 2) -> float:
    """Mesh size that gives about `dofs` DOFs, inverting preprocess.meshing.estimate_dofs."""
    from preprocess import meshing
    return (meshing.estimate_dofs(math.prod(BOX), 1.0, order) / dofs) ** (1 / 3)


def gmsh_dofs(size: float, order: int, algorithm: str | None) -> int:
    """DOFs of the box meshed by gmsh alone (no dolfinx): the pre-pass that picks the mesh size.
    Mirrors preprocess.meshing.generate's options; the benchmarks' DOFs are those of the real runs."""
    import gmsh
    from preprocess import meshing
    algo = algorithm or "auto"
    if algo == "auto":
        algo = meshing.choose_algorithm(algo, math.prod(BOX), size) if hasattr(meshing, "choose_algorithm") else "hxt"
    gmsh.initialize(readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("pick")
        gmsh.model.occ.addBox(*(-x / 2 for x in BOX), *BOX)
        gmsh.model.occ.synchronize()
        for name, value in (("Mesh.MeshSizeMax", size), ("Mesh.MeshSizeMin", 0.0),
                            ("Mesh.Algorithm3D", meshing.ALGORITHMS_3D[algo]),
                            ("General.NumThreads", 2 if algo == "hxt" else 1), ("Mesh.SecondOrderLinear", 0),
                            ("Mesh.SecondOrderIncomplete", 0)):
            gmsh.option.setNumber(name, value)
        gmsh.model.mesh.generate(3)
        gmsh.model.mesh.setOrder(order)
        return 3 * len(gmsh.model.mesh.getNodes()[0])
    finally:
        gmsh.finalize()


def pick_size(target: float, order: int, algorithm: str | None, tol: float = 0.03) -> float:
    """Mesh size whose gmsh mesh has target DOFs within `tol`: start from the calibrated estimate
    (exact for large meshes), correct small meshes for their surface nodes (secant in h^-3)."""
    size = size_for_dofs(target, order)
    for _ in range(5):
        dofs = gmsh_dofs(size, order, algorithm)
        if abs(dofs / target - 1) <= tol:
            break
        size *= (dofs / target) ** (1 / 3)
    return size


# ------------------------------------------------------------------ Markdown and RESULTS.md

def md_row(cells) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def md_head(cells) -> list[str]:
    """A table's header row and its rule."""
    return [md_row(cells), "|" + "---|" * len(cells)]


def write_section(path: Path, text: str):
    """Replace the section of a RESULTS.md that starts with text's first line (a "## " heading)
    by text, up to the next "## " heading, or append it; the other sections stay as they are."""
    from contracts.files import atomic_path
    path = Path(path)
    heading = text.split("\n", 1)[0]
    block = text.rstrip() + "\n"
    old = path.read_text() if path.exists() else "# Benchmark results\n"
    start = ("\n" + old).find("\n" + heading + "\n")
    if start < 0:
        new = old.rstrip("\n") + "\n\n" + block
    else:
        nxt = old.find("\n## ", start + len(heading))
        new = old[:start] + block + ("\n" + old[nxt + 1:] if nxt >= 0 else "")
    with atomic_path(path) as tmp:
        tmp.write_text(new)
