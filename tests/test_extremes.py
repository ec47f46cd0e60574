"""Every knob at its extremes either gives an answer within its stated accuracy or stops with a
diagnosis naming the knob (issue 6). The README's table "What happens at the extremes" lists
the measured values; these tests hold the claims."""
import tomllib
from pathlib import Path

import numpy as np
import pytest

from contracts.errors import InputError
from ffrf.pipeline import body_roms
from contracts.rom import read_rom
from contracts.scene import scene_from_dict
from contracts.errors import SimulationError
from multibody.simulate import simulate
from multibody.validity import MultiplierGuard
from reduce import reduce_body
from test_multibody import (ALU, EXACT_PERIOD, G, L, flexible_rod, pendulum_period, pendulum_scene,
                            rigid_pendulum, run)

H = 0.02                                   # the test rod's square section side
RHO_G_A = ALU["rho"] * G * H * H           # its weight per length
I_AREA = H ** 4 / 12


def e_for_static_tip_deflection(w):
    """E of the cantilever whose tip sags by w under its own weight: w = ρgA L⁴ / (8 E I)."""
    return RHO_G_A * L ** 4 / (8 * I_AREA * w)


def cantilever_scene(E, t_end, max_deflection=None):
    """The test rod clamped to the ground at its pin face, released undeformed under gravity."""
    s = pendulum_scene(flexible_rod(E), t_end=t_end, rho_inf=0.9)
    s["joints"] = [{"type": "fixed", "bodies": ["ground", "rod.pin"]}]
    if max_deflection is not None:
        s["solver"]["max_deflection"] = max_deflection
    return s


def rom_for(scene, path):
    return read_rom(reduce_body(scene_from_dict(scene), "rod", build_dir=path)["rom"])


def test_a_too_soft_body_stops_when_its_deflection_leaves_the_linear_range(tmp_path):
    # Suddenly loaded by its weight, the clamped rod's tip follows w_s (1 − cos ω1 t) (first
    # mode: 97 % of the static shape). With w_s = 0.25 L it passes 0.1 L (the default
    # solver.max_deflection) at ω1 t = acos(1 − 0.1/0.25) = 0.93; a 0.8–1.05 window covers the
    # higher modes and the guard's bound. With w_s = 0.02 L (at most ~0.04 L) it runs to the end,
    # and so does the soft rod when the user raises the limit.
    soft = e_for_static_tip_deflection(0.25 * L)
    scene = cantilever_scene(soft, t_end=0.4)
    rom = rom_for(scene, tmp_path / "soft")
    w1 = 1.8751 ** 2 * np.sqrt(soft * I_AREA / (ALU["rho"] * H * H * L ** 4))
    with pytest.raises(SimulationError, match=r"solver.max_deflection = 0.1.*bodies.rod.material.E") as e:
        run(scene, rom)
    t_stop = float(str(e.value).split(" at t = ")[1].split(" s")[0])
    assert 0.8 < w1 * t_stop < 1.05
    h = run(cantilever_scene(soft, t_end=0.4, max_deflection=1.0), rom)
    assert h.t[-1] == pytest.approx(0.4)
    stiff = e_for_static_tip_deflection(0.02 * L)
    scene = cantilever_scene(stiff, t_end=0.4)
    h = run(scene, rom_for(scene, tmp_path / "stiff"))
    assert h.t[-1] == pytest.approx(0.4)


@pytest.mark.slow          # a sweep to 1e5 steps; the default suite checks the order in tests/test_study.py
def test_time_step_from_1e_2_to_1e_5_converges_at_second_order():
    # Generalised-α is second order: the period error falls by 100 per decade of h (within
    # 10 %), down to 1e-9 relative at h = 1e-5, with the constraints held to round-off.
    errors = []
    for dt in (1e-2, 1e-3, 1e-4, 1e-5):
        scene, rom = rigid_pendulum(dt=dt)
        h = run(scene, rom)
        errors.append(abs(pendulum_period(h) / EXACT_PERIOD - 1))
        assert h.constraint_residual.max() < 1e-10
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all(np.abs(ratios / 100 - 1) < 0.1), ratios
    assert errors[-1] < 1e-9


@pytest.mark.slow
def test_time_step_1e_6_stays_within_round_off():
    # 2e6 steps: the period is exact to the discretisation (~4e-12), and the energy error stays
    # at the round-off level of a position-based index-3 step (x is known to ~1e-16 |x|, ẋ to
    # ~1e-16/h), below 1e-5 of the energy exchanged. (At ρ∞ = 1 that round-off random-walks the
    # undamped 2h mode of the multipliers to 5 % of their size within 850 steps: the run stops.)
    scene, rom = rigid_pendulum(dt=1e-6, rho_inf=0.99)
    h = run(scene, rom)
    assert abs(pendulum_period(h) / EXACT_PERIOD - 1) < 1e-9
    E = h.energy["total"]
    assert np.abs(E - E[0]).max() < 1e-5 * np.abs(h.energy["potential"]).max()


def test_rho_inf_1_and_099_run_100_s_without_losing_energy():
    # 100 s = 50 periods of the conservative pendulum at dt = 1e-3. ρ∞ = 0.99 damps the index-3
    # method's 2h mode by 1 % a step, and its dissipation of the pendulum motion (ωh ~ 4e-3) is
    # O((ωh)³) per cycle: the energy error stays at the O(h²) level of the first period. At
    # ρ∞ = 1 that mode is undamped and, fed by the alternating normal velocity of the
    # trapezoidal step, grew until Newton failed at 7.8 s; the mass-orthogonal velocity
    # projection after each step (kernels.ga_steps) keeps it at round-off, for an energy error
    # that grows by 1e-7 J/s (2.6e-8 of the energy exchanged per second, measured 1.3e-5 J over
    # 100 s against 4.5e-5 J in the first period): a bound of 1.5× the first period holds it.
    for rho, growth in ((0.99, 1.1), (1.0, 1.5)):
        scene, rom = rigid_pendulum(rho_inf=rho, t_end=100.0)
        h = run(scene, rom)
        E = h.energy["total"] - h.energy["total"][0]
        first = np.abs(E[h.t <= 2.0]).max()
        assert np.abs(E[h.t >= 90.0]).max() < growth * first, rho
        assert first < 1e-5 * np.abs(h.energy["potential"]).max()
        assert abs(pendulum_period(h) / EXACT_PERIOD - 1) < 1e-5
        d2 = np.abs(np.diff(h.multipliers, 2, axis=0)).max() / np.abs(h.multipliers).max()
        assert d2 < 1e-3                     # no 2h oscillation of the constraint forces


def test_a_growing_2h_oscillation_of_the_multipliers_stops_the_run():
    # The guard behind the projection: a smooth λ(t) passes at any size, an alternating
    # component that grows from 1e-4 to 10 % of λ stops the run at ρ∞ > 0.99 and names ρ∞.
    t = np.arange(2000) * 1e-3
    smooth = np.column_stack([np.cos(5 * t), 2 + np.sin(3 * t)])
    MultiplierGuard(1.0).check(t, smooth)
    bad = smooth + (1e-4 * np.exp(t * np.log(1e3) / t[-1]) * (-1) ** np.arange(len(t)))[:, None]
    guard = MultiplierGuard(1.0)
    with pytest.raises(SimulationError, match=r"solver.rho_inf <= 0.99"):
        guard.check(t, bad)
    MultiplierGuard(0.9).check(t, bad)       # damped by the method: not its business


@pytest.mark.parametrize("nu, p2_tol", [(0.3, 0.005), (0.499, 0.015)])
def test_nearly_incompressible_slender_bar_p2_against_p1_locking(tmp_path, nu, p2_tol):
    # A 1:100 steel cantilever meshed with one element through the thickness: P2 gets the first
    # bending frequency within 0.5 % of Euler–Bernoulli at ν = 0.3, and within 1.5 % at ν = 0.499
    # (the clamp stops the Poisson contraction at the root, a stiffening that grows with ν);
    # P1 locks in bending (constant-strain tetrahedra through the depth): ≥ 30 % too stiff, worse
    # as ν → 0.5. The README's extremes table has the numbers (1:1000 too, a slow run).
    h, E, rho = 0.01, 2.1e11, 7850.0
    f_eb = 1.8751 ** 2 / (2 * np.pi * L ** 2) * np.sqrt(E * h ** 4 / 12 / (rho * h * h))
    errors = {}
    for order in (1, 2):
        body = {**flexible_rod(E), "geometry": {"box": [L, h, h]}, "material": {"E": E, "nu": nu, "rho": rho},
                "mesh": {"size": h, "order": order}}
        body["reduction"]["modes"] = 2
        rom = rom_for(pendulum_scene(body), tmp_path / f"p{order}")
        errors[order] = rom.frequencies_hz.min() / f_eb - 1
    assert abs(errors[2]) < p2_tol
    assert errors[1] > 0.3 and errors[1] > 20 * abs(errors[2])


def test_a_crank_far_too_fast_for_its_rod_stops_naming_the_drive(tmp_path):
    # The flexible slider-crank of docs/design.md section 4 at 10× its crank speed: inertia loads grow
    # as ω², the rod's midpoint deflection from ~2 mm to beyond 10 % of its length within a
    # few crank degrees, and the run stops naming the loads and drive speeds.
    scene_file = Path(__file__).parent.parent / "scenes" / "slider_crank.toml"
    data = tomllib.loads(scene_file.read_text())
    data["joints"][0]["drive"]["speed"] = 1500.0
    scene = scene_from_dict(data, base_dir=scene_file.parent)
    with pytest.raises(SimulationError, match=r"body 'rod'.*the drive speeds"):
        simulate(scene, body_roms(scene, build_dir=tmp_path))


def test_max_deflection_must_be_positive():
    scene, _ = rigid_pendulum(max_deflection=0.0)
    with pytest.raises(InputError, match=r"solver.max_deflection = 0.0"):
        scene_from_dict(scene)


@pytest.mark.slow
def test_a_1_to_1000_bar_p2_against_p1(tmp_path):
    # 1 m × 1 mm × 1 mm, one element through the thickness (1.3e5 P2 DOFs): P2 within 0.5 % of
    # Euler–Bernoulli (shear is negligible at 1:1000), P1 locked at ≥ 30 % too stiff.
    h, E, rho = 0.001, 2.1e11, 7850.0
    f_eb = 1.8751 ** 2 / (2 * np.pi * L ** 2) * np.sqrt(E * h ** 4 / 12 / (rho * h * h))
    errors = {}
    for order in (1, 2):
        body = {**flexible_rod(E), "geometry": {"box": [L, h, h]}, "material": {"E": E, "nu": 0.3, "rho": rho},
                "mesh": {"size": h, "order": order}}
        body["interfaces"]["pin"].pop("mesh_size", None)
        body["reduction"]["modes"] = 2
        rom = rom_for(pendulum_scene(body), tmp_path / f"p{order}")
        errors[order] = rom.frequencies_hz.min() / f_eb - 1
    assert abs(errors[2]) < 0.005
    assert errors[1] > 0.3


@pytest.mark.slow
def test_100_modes_run_and_agree_with_32(tmp_path):
    # The truncation error of the tip deflection falls fast with the number of modes (the load
    # is smooth): 32 and 100 modes agree to 1 % of the maximum deflection, and the 100-mode
    # run (highest mode far above 1/h, damped by ρ∞ = 0.9) converges in Newton like the other.
    tips = {}
    for m in (32, 100):
        scene = pendulum_scene(flexible_rod(modes=m), t_end=0.5, rho_inf=0.9)
        h = run(scene, rom_for(scene, tmp_path / str(m)))
        b = h.bodies[0]
        x_tip = np.array([0.5, 0.0, 0.0]) - b.rom.frame["origin_in_geometry"]
        rigid = b.R + np.einsum("nij,j->ni", b.A, x_tip)
        tips[m] = (h.sensors["tip"], np.linalg.norm(h.sensors["tip"] - rigid, axis=1).max())
    assert np.abs(tips[32][0] - tips[100][0]).max() < 0.01 * tips[100][1]
