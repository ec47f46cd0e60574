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


def test_the_demo_meets_its_accuracy_target(tmp_path):
    """`ffrf demo` (README quick start) runs the default scene to --accuracy 0.1: it ends met, its
    final model's estimate within 10 % of the tip's deflection, and that deflection is what the
    closed form says. Released from horizontal, the bar pinned at one end turns at α = 3g/(2L),
    so in its frame it carries q(x) = ρAg(1 − 3x/(2L)), a cantilever's tip deflection
    |w| = ρAgL⁴/(6EI) |∫₀¹(1 − 3u/2)u²(3 − u) du| = ρAgL⁴/(80 EI); applied suddenly to a body at
    rest, one mode's response peaks at twice its static share (the undamped step response), and the
    lowest bending mode carries nearly all of it. Within the demo's own 10 %."""
    s = run_json("demo", "--out", tmp_path / "demo", "--build-dir", tmp_path / "build", cwd=tmp_path)
    t = s["accuracy_target"]
    assert t["met"] and t["target"] == 0.1 and t["models"][-1]["total_rel"] <= 0.1
    assert s["accuracy"]["tip"]["total_rel"] <= 0.1
    E, rho, b, L, g = 7.0e10, 2700.0, 0.02, 1.0, 9.81
    static = rho * b * b * g * L ** 4 / (80 * E * b ** 4 / 12)
    assert abs(s["accuracy"]["tip"]["signal_m"] - 2 * static) <= 0.1 * 2 * static
    assert (tmp_path / "demo" / "manifest.json").is_file() and (tmp_path / "demo" / "deflection.png").is_file()
