"""Compiling a scene's solver kernels ahead (multibody/compile_ahead.py): what the scene alone
says must be what its run compiles, or the background compile is wasted.

- The switches read from a scene equal those of the system its run builds (frame, loads,
  velocity projection), for 3-D and planar, rigid and flexible, stiffened, with loads.
- After kernels.warm_up of those switches a run and its error estimate's calls compile
  nothing more: kernels.signatures lists every type a run passes.
- The background process loads from numba's cache, reports its time, and is stopped cleanly.
"""
import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import ROOT
from contracts.progress import Progress
from contracts.rom import load_cases
from contracts.scene import load_scene, scene_from_dict
from ffrf.pipeline import body_roms
from multibody import compile_ahead, kernels
from multibody.generalized_alpha import GeneralizedAlpha
from multibody.model import build_model
from multibody.simulate import simulate

pytestmark = pytest.mark.skipif(not kernels.COMPILED, reason="numba is not installed")

RIGID = {"type": "rigid", "mass": 1.0, "center_of_mass": [0.0, 0.0, 0.0],
         "inertia": [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]], "points": {"c": [0.0, 0.0, 0.0]}}


def loaded(planar: bool):
    """A rigid mass on a spring with a torque (both load kinds with springs)."""
    return scene_from_dict({
        "scene": {"t_end": 0.01, "gravity": [0, 0, 0], "planar": planar}, "solver": {"dt": 1e-3, "rho_inf": 0.8},
        "bodies": [{"name": "mass", **RIGID}],
        "forces": [{"type": "spring-damper", "bodies": ["ground", "mass.c"], "stiffness": 10.0, "length": 0.0,
                    "anchor": [0.1, 0, 0]}, {"type": "torque", "at": "mass.c", "value": [0, 0, 1.0]}],
        "sensors": [{"name": "c", "body": "mass", "point": "c"}]})


def bundled(name: str, steps=5):
    scene = load_scene(ROOT / "scenes" / f"{name}.toml")
    scene.data["scene"]["t_end"] = steps * scene.data["solver"]["dt"]
    return scene


SCENES = {"flexible 3-D": lambda: bundled("flexible_pendulum"), "rigid 3-D, rho_inf 1": lambda: bundled("rigid_pendulum"),
          "stiffened planar beam": lambda: bundled("spin_up_beam_stiffened"),
          "loads 3-D": lambda: loaded(False), "loads planar": lambda: loaded(True)}


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    return tmp_path_factory.mktemp("build")


@pytest.mark.parametrize("name", SCENES)
def test_switches_from_the_scene_are_the_systems(name, build):
    scene = SCENES[name]()
    sys_ = build_model(scene, body_roms(scene, build)).system
    solver = scene.data["solver"]
    GeneralizedAlpha(sys_, solver["dt"], solver["rho_inf"], solver["tol"], solver["max_iterations"])
    ahead = kernels.switches(*compile_ahead.switch_args(scene))
    assert [a.ndim for a in ahead] == [a.ndim for a in sys_.switches]


def _overloads():
    return {name: set(d.overloads) for name, d in vars(kernels).items() if hasattr(d, "overloads")}


@pytest.mark.parametrize("name", ["flexible 3-D", "stiffened planar beam"])
def test_a_run_compiles_nothing_after_the_warm_up(name, build):
    scene = SCENES[name]()
    roms = body_roms(scene, build)
    kernels.warm_up([kernels.switches(*compile_ahead.switch_args(scene))])
    before = _overloads()
    h = simulate(scene, roms)
    sys_ = build_model(scene, roms).system                   # the modes estimate's load factors
    n = h.coordinates.shape[1]
    sys_.load_factors(0, h.coordinates[-1], h.velocities[-1], np.zeros(n), h.multipliers[-1], h.t[-1],
                      len(load_cases(roms[scene.bodies[0]["name"]])))
    after = _overloads()
    new = {k: after[k] - before.get(k, set()) for k in after if after[k] - before.get(k, set())}
    assert not {k for k in new if not k.startswith("_")}, new      # entries: every type was in the warm-up


def test_the_background_process_loads_from_the_cache_and_stops_cleanly(tmp_path):
    args = compile_ahead.switch_args(bundled("rigid_pendulum"))
    kernels.warm_up([kernels.switches(*args)])
    p = subprocess.run([sys.executable, "-m", "multibody.compile_ahead", json.dumps(args)], capture_output=True,
                       text=True, cwd=tmp_path, timeout=300)
    assert p.returncode == 0, p.stderr
    assert float(p.stdout.split()[-1]) < 30                       # loaded, not compiled (~50 s)
    assert compile_ahead.start(bundled("rigid_pendulum"), Progress(enabled=False)) is None   # nothing to do
    cache = tmp_path / "cache"                                     # a cold compile, stopped midway
    cold = subprocess.Popen([sys.executable, "-m", "multibody.compile_ahead", json.dumps(args)],
                            env={**os.environ, "NUMBA_CACHE_DIR": str(cache)},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ahead = compile_ahead.Ahead(cold)
    t0 = time.perf_counter()
    while not list(cache.rglob("*.nbi")) and time.perf_counter() - t0 < 60:
        time.sleep(0.2)
    assert ahead.running() and list(cache.rglob("*.nbi"))          # some kernels cached, the rest compiling
    ahead.stop()
    assert cold.returncode is not None
    assert not list(cache.rglob("*.tmp.*"))                        # no half-written cache entry left


def test_an_edit_to_any_kernel_source_starts_a_new_cache(tmp_path):
    """numba checks only the file that defines a kernel, while a cached `run` holds the code of
    every kernel it calls: the cache folder is named by the hash of all kernel sources."""
    import shutil
    shutil.copytree(ROOT / "multibody", tmp_path / "multibody", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "contracts", tmp_path / "contracts", ignore=shutil.ignore_patterns("__pycache__"))
    probe = "import multibody.kernels as k; print(k.CACHE_KEY, k.run._cache._cache_path)"

    def key():
        p = subprocess.run([sys.executable, "-c", probe], cwd=tmp_path, capture_output=True, text=True,
                           env={**os.environ, "PYTHONPATH": str(tmp_path)}, timeout=120)
        assert p.returncode == 0, p.stderr
        k, path = p.stdout.split()
        assert f"kernels-{k}" in path and path.startswith(str(tmp_path))
        return k
    before = key()
    with open(tmp_path / "multibody" / "kernels" / "algebra.py", "a") as f:
        f.write("# an edit\n")
    assert key() != before


PROBE = """
import json, sys
from contracts.scene import load_scene
from ffrf.pipeline import body_roms
from preprocess import csr, stress_operator
body_roms(load_scene(sys.argv[1]), sys.argv[2])
kernels = [csr._asymmetry, csr._is_upper, csr._principal, csr._nodal_product, stress_operator._stress_sums]
print(json.dumps({k.__name__: [sum(k.stats.cache_misses.values()), sum(k.stats.cache_hits.values())] for k in kernels}))
"""


def test_the_reduce_stages_kernels_compiled_ahead_are_those_it_calls(tmp_path):
    """After preprocess.compile_ahead into an empty numba cache, building a solid body's FE model
    and ROM (the FE file's checks, Craig–Bampton, stress modes) loads every csr and stress kernel
    from that cache and compiles none."""
    scene = tmp_path / "flex.toml"
    scene.write_text((ROOT / "scenes" / "flexible_pendulum.toml").read_text().replace("size = 0.01", "size = 0.04")
                     .replace("mesh_size = 0.005", "mesh_size = 0.02"))
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"), PYTHONPATH=str(ROOT))
    subprocess.run([sys.executable, "-m", "preprocess.compile_ahead"], env=env, check=True, capture_output=True,
                   timeout=600)
    p = subprocess.run([sys.executable, "-c", PROBE, str(scene), str(tmp_path / "build")], env=env,
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    stats = json.loads(p.stdout.splitlines()[-1])
    assert all(misses == 0 and hits > 0 for misses, hits in stats.values()), stats


def test_every_switch_set_holds_each_scenes_once():
    """`compile_ahead all` (the test session's background compile) covers the switches of every
    scene kind here, each of the 2 x 3 x 2 sets once."""
    every = [tuple(a.ndim for a in sw) for sw in compile_ahead.every_switch_set()]
    assert len(every) == len(set(every)) == 12
    for make in SCENES.values():
        assert tuple(a.ndim for a in kernels.switches(*compile_ahead.switch_args(make()))) in every
