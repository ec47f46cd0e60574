"""Shared test helpers: scenes built as dicts, and the CLI run as a user runs it."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
PARTS = ROOT / "meshes"
FFRF = [sys.executable, "-m", "ffrf.cli"]
STEEL = {"E": 2.1e11, "nu": 0.3, "rho": 7850.0}


# ---------------------------------------------------------------- the solver kernels, compiled ahead

_AHEAD = []


def pytest_sessionstart(session):
    """A fresh clone's numba cache is empty, and the tests compiled the solver kernels' switch sets
    one by one as they first needed them (eight in the default suite): they compile meanwhile in
    a background process at low priority into the same cache (multibody.compile_ahead all; numba
    writes each entry atomically; all twelve took under 2 min in a fresh clone's CI here), and a
    test that gets there first compiles its own as before. Nothing is started when they are all
    cached. Under pytest-xdist the controller starts it, not each worker."""
    from multibody import compile_ahead, kernels
    if hasattr(session.config, "workerinput") or not kernels.COMPILED or kernels.compiled(compile_ahead.every_switch_set()):
        return
    _AHEAD.append(compile_ahead.Ahead(subprocess.Popen(
        [sys.executable, "-m", "multibody.compile_ahead", "all"], cwd=ROOT, stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env={**os.environ, "PYTHONPATH": str(ROOT)},
        preexec_fn=lambda: os.nice(10))))


def pytest_sessionfinish(session, exitstatus):
    """Stop the background compile if it still runs (Ahead.stop: SIGINT, so that numba removes the
    temporary file of an entry it was writing)."""
    for ahead in _AHEAD:
        ahead.stop()


def solid_body(name="bar", geometry=None, size=0.02, order=2, material=None, **extra):
    body = {"name": name, "type": "flexible", "model": "solid",
            "geometry": geometry or {"box": [1.0, 0.1, 0.05]},
            "material": material or dict(STEEL), "mesh": {"size": size, "order": order}}
    body.update(extra)
    return body


def scene_dict(*bodies):
    return {"bodies": list(bodies)}


def write_scene(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def run_ffrf(*args, cwd=None, mpi=0, timeout=600, env=None):
    """Run the CLI in a subprocess (`env`: variables added to this one's); returns
    CompletedProcess (stdout, stderr, returncode)."""
    cmd = list(FFRF) + [str(a) for a in args]
    env = {**os.environ, **(env or {})}
    if mpi:
        cmd = ["mpirun", "-n", str(mpi), "--oversubscribe"] + cmd
        env.update(OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1", OPENBLAS_NUM_THREADS="1",
                   OMPI_MCA_rmaps_base_oversubscribe="1")
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


def run_json(*args, **kw):
    p = run_ffrf(*args, "--json", "--quiet", **kw)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


def assert_same(a, b, where="rom"):
    """Exact equality, recursively, of dataclass fields (a ROM, an FE body), dicts (with key
    order), arrays, sparse matrices, scalars."""
    import dataclasses

    import scipy.sparse as sp
    if dataclasses.is_dataclass(a):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            assert_same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), where
        for k in a:
            assert_same(a[k], b[k], f"{where}.{k}")
    elif sp.issparse(a):
        assert sp.issparse(b) and a.shape == b.shape and (a != b).nnz == 0, where
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        assert a.shape == b.shape and np.array_equal(a, b), where
    else:
        assert type(a) is type(b) and a == b, (where, a, b)


@pytest.fixture
def tmp_scene(tmp_path):
    def make(text: str, name="scene.toml"):
        return write_scene(tmp_path / name, text)
    return make
