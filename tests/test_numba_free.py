"""The kernels' numba-free path (multibody/kernels/ runs as plain Python with numpy when numba
cannot be imported) checked by the same independent reference as the compiled one: the
Lagrange tests of the body terms, and a short rigid-pendulum run, in a process where importing
numba fails."""
import subprocess
import sys

from conftest import ROOT

WITHOUT_NUMBA = "import sys; sys.modules['numba'] = None\n"   # `import numba` raises ImportError


def run_without_numba(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", WITHOUT_NUMBA + code], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)


def test_body_terms_satisfy_lagranges_equations_without_numba():
    p = run_without_numba(
        "import multibody.kernels as k\n"
        "assert not k.COMPILED, 'numba was imported'\n"
        "import pytest\n"
        "sys.exit(pytest.main(['-q', '-p', 'no:cacheprovider', 'tests/test_kernel_lagrange.py']))\n")
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert " passed" in p.stdout and "failed" not in p.stdout


def test_a_pendulum_swings_the_same_without_numba():
    # 100 steps of the rigid pendulum, compiled and not: the same arithmetic in another order,
    # so the tracks agree to round-off amplified over the run (1e-12 m here), not bit for bit
    script = (
        "import json\n"
        "import multibody.kernels as k\n"
        "from contracts.scene import load_scene\n"
        "from ffrf.pipeline import body_roms\n"
        "from multibody.simulate import simulate\n"
        "s = load_scene('scenes/rigid_pendulum.toml'); s.data['scene']['t_end'] = 0.1\n"
        "h = simulate(s, body_roms(s, build_dir='build'))\n"
        "print(json.dumps({'compiled': k.COMPILED, 'tip': h.sensors['tip'][-1].tolist()}))\n")
    import json
    free = run_without_numba(script)
    compiled = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert free.returncode == 0 and compiled.returncode == 0, free.stderr[-2000:] + compiled.stderr[-2000:]
    a, b = json.loads(free.stdout.splitlines()[-1]), json.loads(compiled.stdout.splitlines()[-1])
    assert a["compiled"] is False and b["compiled"] is True
    assert max(abs(x - y) for x, y in zip(a["tip"], b["tip"])) < 1e-12


def test_spring_potential_in_3d_and_planar_without_numba():
    # ½ k (|d| − l0)² of a spring at a displaced state, from the energy kernel (kernels/loads.py _potential)
    # of a 3-D and a planar system; run numba-free: the same source, no compile of two more variants
    script = (
        "import numpy as np\n"
        "from contracts.scene import scene_from_dict\n"
        "from ffrf.pipeline import body_roms\n"
        "from multibody.model import build_model\n"
        "k, l0, d = 800.0, 0.05, np.array([0.3, 0.4])\n"
        "for planar in (False, True):\n"
        "    s = scene_from_dict({'scene': {'planar': planar, 'gravity': [0, 0, 0]}, 'bodies': [{'name': 'm', "
        "'type': 'rigid', 'mass': 1.0, 'center_of_mass': [0, 0, 0], 'inertia': np.eye(3).tolist(), "
        "'points': {'c': [0, 0, 0]}, 'position': [d[0], d[1], 0.0]}], 'forces': [{'type': 'spring-damper', "
        "'bodies': ['ground', 'm.c'], 'stiffness': k, 'length': l0, 'anchor': [0, 0, 0]}]})\n"
        "    model = build_model(s, body_roms(s))\n"
        "    E, _ = model.system.history(np.zeros(1), model.x0[None], np.zeros((1, len(model.x0))))\n"
        "    assert abs(E[0, 1] - 0.5 * k * (0.5 - l0) ** 2) < 1e-12 * E[0, 1], (planar, E)\n"
        "print('ok')\n")
    p = run_without_numba(script)
    assert p.returncode == 0 and p.stdout.strip().endswith("ok"), p.stdout[-2000:] + p.stderr[-2000:]
