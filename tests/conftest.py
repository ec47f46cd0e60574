"""Shared test helpers: scenes built as dicts, and the CLI run as a user runs it."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PARTS = ROOT / "meshes"
FFRF = [sys.executable, "-m", "ffrf.cli"]
STEEL = {"E": 2.1e11, "nu": 0.3, "rho": 7850.0}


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


@pytest.fixture
def tmp_scene(tmp_path):
    def make(text: str, name="scene.toml"):
        return write_scene(tmp_path / name, text)
    return make
