"""The main job: only what a scene requires is built, and cached ROMs are reused by hash."""
import json
import subprocess
import sys

from conftest import ROOT, run_json
from contracts.cache import cache_path
from ffrf.pipeline import body_roms
from contracts.scene import load_scene, scene_from_dict

SCENES = sorted((ROOT / "scenes").glob("*.toml"))


def test_every_example_scene_is_valid():
    assert len(SCENES) >= 4
    for path in SCENES:
        load_scene(path)


def test_rigid_scene_never_imports_fe_code(tmp_path):
    code = (
        "import sys, json\n"
        "from ffrf.simulation import simulate_scene\n"
        "from contracts.scene import load_scene\n"
        f"s = load_scene({str(ROOT / 'scenes' / 'rigid_pendulum.toml')!r})\n"
        "s.data['scene']['t_end'] = 0.05\n"
        f"simulate_scene(s, {str(tmp_path / 'out')!r}, {str(tmp_path / 'build')!r})\n"
        "print(json.dumps(sorted(m for m in ('dolfinx', 'petsc4py', 'slepc4py', 'gmsh') if m in sys.modules)))\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout.strip().splitlines()[-1]) == []
    assert not (tmp_path / "build").exists()


def test_roms_are_reused_until_their_inputs_change(tmp_path):
    body = {"name": "bar", "geometry": {"box": [0.5, 0.02, 0.02]}, "material": {"E": 7e10, "nu": 0.3, "rho": 2700.0},
            "mesh": {"size": 0.02, "order": 2}, "reduction": {"method": "free-free", "modes": 2}}
    scene = scene_from_dict({"bodies": [body]})
    first = body_roms(scene, tmp_path)["bar"]
    rom_file = cache_path(tmp_path, "bar", first.input_hash, "rom")
    stamp = rom_file.stat().st_ino                 # a rewrite is a new file (temporary + rename)
    again = body_roms(scene, tmp_path)["bar"]
    assert rom_file.stat().st_ino == stamp and again.input_hash == first.input_hash
    stiffer = scene_from_dict({"bodies": [{**body, "material": {**body["material"], "E": 2.1e11}}]})
    rebuilt = body_roms(stiffer, tmp_path)["bar"]
    assert rebuilt.input_hash != first.input_hash
    # sqrt(E) scaling of every frequency: the rebuilt ROM is really the new body
    assert abs(rebuilt.frequencies_hz[0] / first.frequencies_hz[0] - (2.1e11 / 7e10) ** 0.5) < 1e-9


def test_the_estimates_companions_are_reduced_with_the_body(tmp_path):
    """A body's more-modes and stiffened companions come from its own factorisation and
    eigensolve (one reduce): in the cache afterwards, and equal to each built alone within the
    eigensolver's tolerance (relative residual 1e-10: eigenvalues to ~1e-10, frequencies to half
    that; 1e-8 leaves room for the Rayleigh–Ritz of a different vector count)."""
    from ffrf.pipeline import _estimate_variants, _siblings
    from reduce.run import shares_factorisation
    body = {"name": "bar", "geometry": {"box": [0.4, 0.03, 0.02]}, "material": {"E": 7e10, "nu": 0.3, "rho": 2700.0},
            "mesh": {"size": 0.02, "order": 2}, "reduction": {"method": "craig-bampton", "modes": 3, "frame": "end"},
            "interfaces": {"end": {"center": [-0.2, 0, 0], "coupling": "rigid",
                                   "select": {"plane": {"point": [-0.2, 0, 0], "normal": [1, 0, 0]}}}}}
    scene = scene_from_dict({"bodies": [body]})
    siblings = _siblings(scene)
    assert [s["modes"] for s in siblings["bar"]] == [6, 3]
    assert [bool(s.get("geometric_stiffening")) for s in siblings["bar"]] == [False, True]
    body_roms(scene, tmp_path / "together", siblings=siblings)
    for source, (variant,) in _estimate_variants(scene, {"modes", "model_form"}).items():
        together = body_roms(variant, tmp_path / "together", build=False)["bar"]     # no build: in the cache
        alone = body_roms(variant, tmp_path / "alone")["bar"]
        assert together.input_hash == alone.input_hash
        assert abs(together.frequencies_hz / alone.frequencies_hz - 1).max() < 1e-8, source
        assert bool(together.geometric_stiffness) == (source == "model_form")
    assert not shares_factorisation(body["reduction"], {**body["reduction"], "frame": "other"})
    assert not shares_factorisation(body["reduction"], {**body["reduction"], "modes": "auto"})


def test_a_mesh_size_reached_two_ways_is_one_model():
    """The mesh estimate's ladder (x √2, then x √2 again) of a model refined to half its element
    size ends at the model before it, and must be that model: the same content hash, so that its
    FE model, ROM and run are reused, not a second gmsh mesh of 0.010000000000000002 m."""
    from ffrf.pipeline import built_inputs
    from ffrf.variants import coarser, finer, variant
    scene = load_scene(ROOT / "scenes" / "flexible_pendulum.toml")       # h 0.01 m, the pin's 0.005 m
    fine = variant(scene, finer)
    back = variant(variant(fine, coarser), coarser)
    sizes = [(s.body("rod")["mesh"]["size"], s.body("rod")["interfaces"]["pin"]["mesh_size"]) for s in (fine, back)]
    assert sizes == [(0.005, 0.0025), (0.01, 0.005)]
    assert built_inputs(back, back.body("rod")) == built_inputs(scene, scene.body("rod"))


def test_a_companion_with_more_modes_than_the_mesh_has_leaves_the_body_built(tmp_path):
    """Siblings that cannot be reduced (more modes than free DOFs) do not take the body's own ROM
    down with them: it is built alone."""
    body = {"name": "bar", "geometry": {"box": [0.4, 0.03, 0.02]}, "material": {"E": 7e10, "nu": 0.3, "rho": 2700.0},
            "mesh": {"size": 0.05, "order": 1}, "reduction": {"method": "free-free", "modes": 2}}
    scene = scene_from_dict({"bodies": [body]})
    rom = body_roms(scene, tmp_path, siblings={"bar": [{**body["reduction"], "modes": 100000}]})["bar"]
    assert rom.n_modes == 2


def test_slider_crank_runs_planar(tmp_path):
    scene = tmp_path / "sc.toml"
    scene.write_text((ROOT / "scenes" / "slider_crank.toml").read_text()
                     .replace("t_end = 0.1", "t_end = 0.005") + "\n[accuracy]\nestimate = false\n")
    s = run_json("simulate", scene, "--out", tmp_path / "out", "--build-dir", tmp_path / "build", cwd=tmp_path)
    assert s["accuracy"] == {} and s["estimate_s"] == 0.0         # switched off: the integration alone
    assert s["steps"] == 500 and s["max_constraint_violation"] < 1e-10
    header = (tmp_path / "out" / "sensors.csv").read_text().splitlines()[0]
    assert header == "t,rod_mid.x,rod_mid.y,rod_mid.z,rod_mid.dx,rod_mid.dy,rod_mid.dz,slider.x,slider.y,slider.z"


def test_initial_state_projection_leaves_the_modes_alone(tmp_path):
    # The crank starts at full speed: the rod's velocities must be made consistent by its rigid
    # coordinates, not by striking its modes (modal rates stay exactly the given zero).
    import numpy as np

    from multibody.explicit import constraint_rate
    from multibody.initial_state import project_rigid
    from multibody.model import build_model
    text = (ROOT / "scenes" / "slider_crank.toml").read_text()
    scene_file = tmp_path / "sc.toml"
    scene_file.write_text(text)
    scene = load_scene(scene_file)
    model = build_model(scene, body_roms(scene, tmp_path / "build"))
    modal = np.array([".q." in n for n in model.coordinate_names])
    x, xd = project_rigid(model.system, model.x0, model.xd0, 0.0, np.flatnonzero(~modal))
    assert np.all(xd[modal] == 0.0) and np.all(x[modal] == 0.0)
    assert np.abs(model.system.constraints(x, 0.0)[0]).max() < 1e-12
    assert np.abs(constraint_rate(model.system, x, xd, 0.0)[0]).max() < 1e-9 * 150 * 0.15
