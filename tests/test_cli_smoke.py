from conftest import ROOT, run_json


def test_preprocess_default_scene_json(tmp_path):
    out = tmp_path / "rod.fe.h5"
    s = run_json("preprocess", ROOT / "scenes" / "flexible_pendulum.toml", "--body", "rod", "-o", out)
    for key in ("mass", "center_of_mass", "inertia", "volume", "nodes", "dofs", "cells", "wall_s"):
        assert key in s
    # 1.0 x 0.02 x 0.02 m aluminium bar: m = rho V exactly for a polyhedron (P2 integrates it exactly)
    assert abs(s["mass"] - 2700.0 * 1.0 * 0.02 * 0.02) < 1e-12 * s["mass"]
    assert out.is_file() and out.with_name("rod.mesh.vtu").is_file()


def test_the_bundled_cad_scene_preprocesses_as_the_readme_says(tmp_path):
    # README "Example scenes": scenes/crankshaft.toml is the STEP part to `ffrf preprocess`; its
    # mesh size must be one whose curved cells are all valid (at 2 mm four stay inverted).
    s = run_json("preprocess", ROOT / "scenes" / "crankshaft.toml", "--body", "crankshaft",
                 "--build-dir", tmp_path / "build")
    assert s["cells"] > 0 and abs(s["mass"] - 7850.0 * s["volume"]) < 1e-10 * s["mass"]
