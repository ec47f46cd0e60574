"""`reduction.modes = "auto"` (reduce/mode_selection.py): the fewest modes that carry the loads.

- On the demo's bar (Craig–Bampton, held at its pin: a cantilever), "auto" keeps the first
  bending pair at 5 % and the first two at 1 %; their static tip deflection under a uniform
  transverse body force is within the tolerance of Euler–Bernoulli's ρAL⁴/(8EI).
- Degenerate pairs are kept whole; a load the modes cannot carry ends at the modes computed.
- On the spin-up beam (beam elements clamped at the hub: a cantilever), "auto" meets the same
  closed form within its tolerance, and the residual flexibility the ROM stores completes it.
- A word that is not "auto" is a one-line error at load.
"""
import copy

import numpy as np
import pytest

from conftest import ROOT
from contracts.errors import InputError
from contracts.scene import read_scene_file, scene_from_dict
from ffrf.pipeline import body_roms, companions
from multibody.point_location import point_rows
from reduce.mode_selection import AUTO_MAX, excited_modes

PENDULUM = ROOT / "scenes" / "flexible_pendulum.toml"
E, RHO, B, L = 7.0e10, 2700.0, 0.02, 1.0          # the pendulum's bar


def _scene(path=PENDULUM, **reduction):
    raw = copy.deepcopy(read_scene_file(path))
    raw["bodies"][0]["reduction"].update(reduction)
    return scene_from_dict(raw, path.parent, str(path))


@pytest.mark.parametrize("tolerance,modes", [(0.05, 2), (0.01, 4)])
def test_auto_modes_meet_beam_theory(tmp_path, tolerance, modes):
    """The first bending pair at 5 %, the first two at 1 % (the pairs of the square section kept
    whole); the modal static tip deflection under a uniform transverse body force within the
    tolerance of Euler–Bernoulli's ρAL⁴/(8EI), plus 0.5 % for the FE model's shear and root."""
    rom = body_roms(_scene(modes="auto", modes_tolerance=tolerance), tmp_path)["rod"]
    f = rom.frequencies_hz
    assert rom.n_modes == modes and all(f[i + 1] == pytest.approx(f[i], rel=1e-3) for i in range(0, modes, 2))
    tip = point_rows(rom.nodes, rom.cells, rom.order, rom.modes, np.array([L, 0.0, 0.0]))[1]
    static = tip @ (-rom.invariants["I3"][1] / np.diag(rom.K))       # tip w under f = −M e_y
    w = -RHO * B * B * L**4 / (8 * E * B**4 / 12)
    assert abs(static - w) <= (tolerance + 0.005) * abs(w)


def test_pairs_whole_and_the_limit():
    """Two nodes (6 dofs), four modes on the first four dofs; K = diag(λ) there."""
    lam = np.array([1.0, 1.0 + 1e-6, 16.0, 81.0])
    K = np.diag(np.concatenate([lam, [1.0, 1.0]]))
    Phi = np.eye(6)[:, :4]                            # K-orthogonal: Φᵀ K Φ = Λ
    U = np.zeros((6, 2))
    U[0, 0], U[1, 1] = 1.0, 0.005                     # case 2 in mode 2 only, under the tolerance
    k, worst = excited_modes(K, lam, Phi, U, np.ones(2), 0.01)
    assert k == 2 and worst <= 1.0                    # mode 1 carries both; its pair comes along
    U[2, 1] = 0.2                                     # case 2 now needs mode 3 ...
    k, worst = excited_modes(K, lam[:2], Phi[:, :2], U, np.ones(2), 0.01)
    assert k == 2 and worst == pytest.approx(20.0)    # ... which was not computed: said, all kept


@pytest.mark.parametrize("tolerance", [0.05, 0.01, 0.001])
def test_auto_modes_of_a_beam(tmp_path, tolerance):
    """Cubic Euler–Bernoulli elements are exact at their nodes under a uniform load, so the kept
    modes' static tip deflection under a uniform transverse body force lies within the tolerance
    of ρAL⁴/(8EI); with the ROM's residual flexibility added it is the closed form to round-off
    (1e-9)."""
    beam = ROOT / "scenes" / "spin_up_beam_stiffened.toml"
    scene = _scene(beam, modes="auto", modes_tolerance=tolerance)
    rom = body_roms(scene, tmp_path)["beam"]
    body = scene.bodies[0]
    EI = body["material"]["E"] * body["section"]["Iz"]
    w = -body["material"]["rho"] * body["section"]["A"] * 10.0 ** 4 / (8 * EI)
    tip = rom.interfaces["end"]["Phi_t"][1]
    static = tip @ (-rom.invariants["I3"][1] / np.diag(rom.K))
    assert abs(static - w) <= tolerance * abs(w)
    rf = rom.residual_flexibility
    assert static + rf["interfaces"]["end"][1, rf["cases"].index("acc_y")] == pytest.approx(w, rel=1e-9)


@pytest.mark.parametrize("tolerance", [0.01, 1e-9])
def test_modes_estimate_of_auto_modes_compares_with_twice_the_modes_kept(tmp_path, tolerance):
    """The modes estimate's companion of an "auto" body has twice the modes auto kept, also where
    auto kept all the modes it chooses from (tolerance 1e-9 on the spin-up beam with 40 elements,
    120 free dofs: all 32), where a tighter tolerance would keep the same 32."""
    beam = ROOT / "scenes" / "spin_up_beam_stiffened.toml"
    raw = copy.deepcopy(read_scene_file(beam))
    raw["bodies"][0]["elements"] = 40
    raw["bodies"][0]["reduction"].update(modes="auto", modes_tolerance=tolerance)
    scene = scene_from_dict(raw, beam.parent, str(beam))
    kept = body_roms(scene, tmp_path)["beam"].n_modes
    richer = companions(scene, tmp_path, sources=("modes",))["modes"]
    assert (kept == AUTO_MAX) == (tolerance < 1e-6)
    assert richer[0].bodies[0]["reduction"]["modes"] == 2 * kept and richer[1]["beam"].n_modes == 2 * kept


def test_bad_modes():
    with pytest.raises(InputError, match='reduction.modes.*an integer or "auto"'):
        _scene(modes="many")
    with pytest.raises(InputError, match="modes_tolerance.*> 0 and < 1"):
        _scene(modes="auto", modes_tolerance=0.0)
