"""Error estimates of a run's elastic deflections at its sensors, by source (docs/theory.md §10).

Each sensor on a flexible body gets, per source, max over t of |e(t)| in metres, and the same
relative to the run's own deflection signal max_t |d(t)| (d = Φ_t q, body axes):

  time step  Richardson extrapolation from the same run at 2·dt and 4·dt: D1 = max|d_h − d_2h|,
             D2 = max|d_2h − d_4h|. Where D1 is small against the signal (≤ LINEAR of it) the
             differences are linear in the error and e = D1 / (2^p − 1), p = 2 for generalised-α
             (Chung & Hulbert 1993), 4 for RK4; the 4·dt run is then not made. Above it a
             vibration's phase error may have grown past a radian, where differences saturate
             (|sin(ωt + φ) − sin ωt| ≤ 2), so the order is observed: ρ = D2/D1 (= 2^p when
             e ∝ h^p), e = D1 / (min(ρ, 2^p) − 1), and where ρ < 2 the step does not resolve the
             motion: e = D1. Without the 4·dt run (it failed): the assumed order.
  modes      max|d_m − d_M| against the same run with M = 2m modes per flexible body (its ROM
             built by the application layer, from the cache when it exists), plus what the M
             modes still miss quasi-statically: e(t) = Σ_c λ_c(t) r_c, with r_c the residual
             flexibility of unit load case c at the sensor (contracts.rom) and λ_c(t) the run's
             case factors (kernels/stiffening.py _stiffening_factors: frame acceleration minus gravity,
             angular acceleration, ω_iω_j, interface loads). That part is exact for loads slower
             than the first truncated mode; its note gives the share of e(t)'s power at or above
             half the highest kept frequency, where that stops holding. Without the M-mode run,
             the quasi-static part of this model alone.
  model form the difference to the same run with geometric stiffening (docs/theory.md §6): the
             first-order effect of the axial stress that linear FFRF leaves out. A stiffened
             model's own remainder is not estimated.
  mesh       Richardson over the element size from the same run on meshes r and r² coarser
             (r = √2; solid: mesh and interface sizes; beam: element count / r, / r²), with the
             order observed: e = D1 / (ρ − 1), ρ = D2/D1 clamped to [r^MESH_MIN_ORDER, r^MESH_ORDER].

Each source also gives its error as a signed series e_s(t) (body axes, m), as an estimate of
d_run(t) − d_converged(t): time step −(d_h − d_2h)·f, mesh −(d_h − d_rh)·f, modes
(d_m − d_M) − Σ_c λ_c r_c, model form d − d_stiffened. To first order in the knobs the errors
add as vectors, so the total is max_t |Σ_s e_s(t)|: it sees errors of several sources that
partly cancel, which the sum of the sources' maxima (`bound_m`, also reported) counts in full.
Where a source has no series whose phase can be trusted (a step that does not resolve the
motion, a stiffened model's S²/ℓ) its magnitude is added instead:
e(t) = |Σ_signed e_s(t)| + Σ_rest |e_s(t)|.
A source that cannot be estimated (no coarser mesh of a beam of one element, a ROM file given,
a stiffened model's model form) is listed as such, never counted as zero.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from contracts.errors import InputError, SimulationError
from contracts.scene import Scene

from .history import History
from .model import Model, build_model
from .runs import Runs

SOURCES = ("time_step", "modes", "mesh", "model_form")
SKIPPED = "not estimated on this run: its step does not resolve the motion"
NOT_ESTIMATED = {"mesh": "not estimated (no coarser meshes to compare with)",
                 "model_form": "not estimated (no model with geometric stiffening to compare with)"}
MESH_ORDER = 4               # the highest order a mesh estimate credits (P2 and cubic beam frequencies: h^4)
MESH_MIN_ORDER = 1           # the lowest order a mesh estimate credits: a conforming method's eigenvalues
                             # converge at h^(2α), α > 1/2 the eigenfunctions' regularity on a Lipschitz
                             # domain (Babuška & Osborn, Handbook of Numerical Analysis II, 1991): e <= 2.4 D1
LINEAR = 0.2                 # D1 / signal below which the differences are linear in the step's error
MAX_SAMPLES = 20000          # load-factor samples of the mode-truncation estimate (evenly spaced steps)
CUTOFF_SHARE = 0.5           # "above cutoff": at or above this fraction of the highest kept frequency


@dataclass
class SensorEstimate:
    """The error estimate of one sensor's elastic deflection (m)."""
    signal_m: float                               # max_t |d(t)| of the run
    sources: dict                                 # source -> max_t |e(t)| (m); None where not estimated
    notes: dict = field(default_factory=dict)     # source -> what limits or replaces its estimate
    t: np.ndarray = field(default_factory=lambda: np.zeros(0))      # times of the band
    band: np.ndarray = field(default_factory=lambda: np.zeros(0))   # max_{s<=t} e(s) (m), e of the module docstring
    unresolved: bool = False                      # the step does not resolve the motion (time-step differences
                                                  # saturate: the error is at least the whole difference)
    series: dict = field(default_factory=dict)    # source -> [(times, e (M, 3) signed, or |e| (M,) where its
                                                  # phase is not trusted)] (module docstring)
    carried_m: float = 0.0                        # magnitudes of sources estimated by another model (added)

    @property
    def bound_m(self) -> float:
        """The sum of the sources' maxima: a bound when they add in phase."""
        return float(sum(v for v in self.sources.values() if v is not None))

    @property
    def total_m(self) -> float:
        """max_t |e(t)| over the sources with a series (module docstring), plus those carried."""
        if not self.series:
            return self.bound_m
        parts = [p for s in self.series.values() for p in s]
        return float(combined(self.t, parts).max(initial=0.0)) + self.carried_m

    def relative(self, value: float | None) -> float | None:
        return None if value is None or self.signal_m == 0 else value / self.signal_m

    def summary(self) -> dict:
        """The JSON summary's entry: per source and total, in m and relative to the signal."""
        out = {"signal_m": self.signal_m, "total_m": self.total_m, "total_rel": self.relative(self.total_m),
               "bound_m": self.bound_m, "complete": all(self.sources.get(s) is not None for s in SOURCES)}
        for s in SOURCES:
            v = self.sources.get(s)
            out[s] = {"m": v, "rel": self.relative(v), **({"note": self.notes[s]} if s in self.notes else {})}
        return out


def combined(t: np.ndarray, series: list) -> np.ndarray:
    """|e(t)| on times t of the sources' series [(times, e)]: the signed (M, 3) ones summed as
    vectors, the magnitudes (M,) added (module docstring); each interpolated onto t."""
    signed, rest = np.zeros((len(t), 3)), np.zeros(len(t))
    for ts, e in series:
        if e.ndim == 2:
            signed += np.column_stack([np.interp(t, ts, e[:, c]) for c in range(3)])
        else:
            rest += np.interp(t, ts, e)
    return np.linalg.norm(signed, axis=1) + rest


def deflection_signal(d: np.ndarray) -> float:
    """max over t of |d(t)| (m)."""
    return float(np.max(np.linalg.norm(d, axis=1))) if len(d) else 0.0


def difference(t: np.ndarray, d: np.ndarray, t2: np.ndarray, d2: np.ndarray) -> tuple:
    """(times, d − d2 (M, 3)) on t2's times within t's span (d interpolated linearly)."""
    t2 = t2[t2 <= t[-1] * (1 + 1e-12)]
    dh = np.column_stack([np.interp(t2, t, d[:, c]) for c in range(3)])
    return t2, dh - d2[:len(t2)]


def richardson_factor(D1: float, D2: float | None, order: int, signal: float) -> float:
    """e / D1 of the time-step estimate (module docstring) from D1 = max|d_h − d_2h|,
    D2 = max|d_2h − d_4h| (None: not known) and the deflection signal."""
    full = 2.0 ** order
    if D2 is None or D1 <= LINEAR * signal:
        return 1.0 / (full - 1.0)
    rho = D2 / D1
    return 1.0 / (min(rho, full) - 1.0) if rho >= 2.0 else 1.0


def residual_deflection(residual: np.ndarray, factors: np.ndarray) -> np.ndarray:
    """e(t) = Σ_c λ_c(t) r_c (S, 3) from the residual flexibility rows r (3, ncases) and the case
    factors λ (S, ncases)."""
    return factors @ residual.T


def power_above(t: np.ndarray, signals: np.ndarray, f_cut: float) -> float:
    """The share of the power of `signals` (S, k; means removed) at frequencies >= f_cut, from
    their periodograms on the sample times t (resampled uniformly at the mean step where the steps
    vary); 0 when the sampling cannot resolve f_cut."""
    if len(t) < 4 or f_cut <= 0:
        return 0.0
    if np.ptp(np.diff(t)) > 1e-9 * (t[-1] - t[0]):
        tu = np.linspace(t[0], t[-1], len(t))
        signals, t = np.column_stack([np.interp(tu, t, c) for c in np.atleast_2d(signals.T)]), tu
    x = signals - signals.mean(axis=0)
    P = np.abs(np.fft.rfft(x, axis=0)) ** 2
    f = np.fft.rfftfreq(len(t), d=(t[-1] - t[0]) / (len(t) - 1))
    total = P.sum()
    return float(P[f >= f_cut].sum() / total) if total > 0 else 0.0


# ---------------------------------------------------------------- a run's estimate

def estimate_errors(scene: Scene, roms: dict, history: History, progress=None, companions: dict | None = None,
                    runs: Runs | None = None, sources=SOURCES, companion_step=None) -> dict:
    """{sensor: SensorEstimate} for every sensor of `history` with a deflection (a flexible body).
    `companions`: {"modes": (scene, roms) with more modes per flexible body, "model_form":
    (scene, roms) with geometric stiffening, "mesh": (ratio, [(scene, roms) x ratio, x ratio²]),
    "fewer_modes": a callable -> (scene, roms) with fewer modes, called where "modes" is None or
    its run fails}, each None where there is none (the application layer builds them:
    ffrf.pipeline.companions).
    `runs`: the runs already done (multibody/runs.py), reused where a companion run is one.
    `sources`: those to estimate (the others stay None, noted "not asked").
    `companion_step(estimates)` -> k: the step factor, 1, 2 or 4, at which the modes, model-form
    and mesh companions run, each compared with this model's run at the same k·dt (called after
    the time-step estimate; default 1). The difference of two models at one step carries both
    their time-step errors, ~k^p e_dt each: an accuracy target (ffrf/accuracy_target.py) takes
    k > 1 only where that is small against what it allows, and k = 0 where the step does not
    resolve the motion: those sources are then not estimated on this run (SKIPPED)."""
    if not history.deflections:
        return {}
    companions = companions or {}
    runs = runs or Runs()
    out = {name: SensorEstimate(deflection_signal(d), {s: None for s in SOURCES}, dict(NOT_ESTIMATED))
           for name, d in history.deflections.items()}
    bands = {name: {} for name in out}          # sensor -> source -> (times, e): SensorEstimate.series
    sources = set(sources or SOURCES)
    if "time_step" in sources:
        _time_step(scene, roms, history, out, bands, progress, runs)
    k = companion_step(out) if companion_step is not None and sources - {"time_step"} else 1
    later = set() if k == 0 else sources - {"time_step"}
    base = CompanionStep(k, history if k <= 1 else runs.simulate(scene, roms, _quiet(progress, f"run at {k}·dt"),
                                                                   step_factor=k))
    if "modes" in later:
        _modes(scene, roms, history, base, companions.get("modes"), out, bands, progress, runs,
               companions.get("fewer_modes"))
    if "model_form" in later:
        _model_form(scene, history, base, companions.get("model_form"), out, bands, progress, runs)
    if "mesh" in later:
        _mesh(base, companions.get("mesh"), out, bands, progress, runs)
    for est in out.values():
        est.notes.update({s: "not asked" for s in SOURCES if s not in sources})
        est.notes.update({s: SKIPPED for s in sources - later - {"time_step"}})
    for name, est in out.items():
        est.t = history.t
        est.series = bands[name]
        est.band = np.maximum.accumulate(combined(history.t, [p for parts in bands[name].values() for p in parts]))
    return out


@dataclass
class CompanionStep:
    """The step factor k of the companions and this model's run at k·dt (estimate_errors)."""
    k: int
    run: History

    @property
    def label(self) -> str:
        return "" if self.k == 1 else f" at {self.k}·dt"


def _quiet(progress, what: str):
    """An estimate's run says no progress, and its warnings (once, with the model's) as its own."""
    return None if progress is None else progress.within(f"[{what}]").muted()


def _same_step(companion: tuple, base: CompanionStep, what: str, how: str, progress, runs: Runs):
    """The companion (scene, roms) run at the base's step (a variant: the same solver settings);
    `how` says what the variant changes ("with more modes")."""
    if progress is not None:
        progress.say(f"  {what}: the run again {how}{base.label}")
    return runs.simulate(companion[0], companion[1], _quiet(progress, f"{what.replace('_', ' ')} estimate's run"),
                         step_factor=base.k)


def body_sizes(scene: Scene, history: History) -> dict:
    """sensor -> the size ℓ of its body (the bounding-box diagonal of its ROM's nodes; 0 without)."""
    roms = {b.name: b.rom for b in history.bodies}
    out = {}
    for s in scene.data["sensors"]:
        rom = roms.get(s["body"])
        out[s["name"]] = float(np.linalg.norm(np.ptp(rom.nodes, axis=0))) if rom is not None and rom.n_nodes else 0.0
    return out


def _model_form(scene: Scene, history: History, base: CompanionStep, stiffened, out: dict, bands: dict, progress,
                runs: Runs):
    """First order in the axial stress: the difference to the same run with geometric stiffening.
    A stiffened model's remainder, the geometric nonlinearity of the deformation itself: Green's
    strain drops ½ ∇uᵀ∇u against ∇u, of relative size |∇u| ~ S/ℓ (S the deflection signal, ℓ the
    body's size), so e_mf ≈ S²/ℓ."""
    if stiffened is None:
        if all(b.get("reduction", {}).get("geometric_stiffening", False) for b in scene.bodies
               if b["type"] == "flexible"):
            sizes = body_sizes(scene, history)
            for name, est in out.items():
                if sizes.get(name, 0.0) > 0:
                    est.sources["model_form"] = est.signal_m ** 2 / sizes[name]
                    bands[name]["model_form"] = [(history.t, np.full(len(history.t), est.sources["model_form"]))]
                    est.notes["model_form"] = (f"the model is stiffened: the order of the geometric nonlinearity it "
                                               f"leaves out, S²/ℓ with ℓ = {sizes[name]:.3g} m the body's size")
                else:
                    est.notes["model_form"] = "not estimated: the model is stiffened and its body has no size"
        return
    try:
        run = _same_step(stiffened, base, "model form", "with geometric stiffening", progress, runs)
    except (SimulationError, InputError) as e:
        for est in out.values():
            est.notes["model_form"] = f"not estimated: the run with geometric stiffening failed ({e})"
        return
    for name, est in out.items():
        t2, e = difference(base.run.t, base.run.deflections[name], run.t, run.deflections[name])
        est.sources["model_form"] = float(np.max(np.linalg.norm(e, axis=1)))
        est.notes["model_form"] = (f"against the same run with geometric stiffening{base.label} (first order in the "
                                   "axial stress of inertia, gravity and joint loads)")
        bands[name]["model_form"] = [(t2, e)]


def mesh_factor(D1: float, D2: float, ratio: float, order: int) -> float:
    """e / D1 of the mesh estimate from D1 = max|d_h − d_rh| and D2 = max|d_rh − d_r²h| (r the
    coarsening ratio): the order is always observed (real parts converge below their elements'
    order: curved and thin features, re-entrant corners), ρ = D2/D1 (= r^p) clamped to
    [r^MESH_MIN_ORDER, r^order], e = D1 / (ρ − 1)."""
    rho = D2 / D1 if D1 > 0 else ratio ** order
    return 1.0 / (min(max(rho, ratio ** MESH_MIN_ORDER), ratio ** order) - 1.0)


def _mesh(base: CompanionStep, coarse, out: dict, bands: dict, progress, runs: Runs):
    """Richardson over the element size: the same run on two coarser meshes, (ratio, [(scene,
    roms), (scene, roms)]) with element sizes x ratio and x ratio², at the base's step."""
    if not coarse:
        return
    ratio, coarse = coarse
    if progress is not None:
        progress.say(f"  mesh: the run again on meshes {ratio:.3g}x and {ratio * ratio:.3g}x coarser{base.label}")
    try:
        coarse_runs = [runs.simulate(c[0], c[1], _quiet(progress, "mesh estimate's run"), step_factor=base.k)
                       for c in coarse]
    except (SimulationError, InputError) as e:
        for est in out.values():
            est.notes["mesh"] = f"not estimated: a run on a coarser mesh failed ({e})"
        return
    for name, est in out.items():
        t2, e, D1, D2 = _ladder(base.run, coarse_runs, name)
        f = mesh_factor(D1, D2, ratio, MESH_ORDER)
        est.sources["mesh"] = f * D1
        est.notes["mesh"] = (f"max|d_h − d_rh| = {D1:.3g} m, max|d_rh − d_r²h| = {D2:.3g} m (h the element size, "
                             f"r = {ratio:.3g}{base.label}), observed order "
                             f"{np.log(max(D2 / D1, 1e-300)) / np.log(ratio) if D1 > 0 else float('nan'):.2g}")
        bands[name]["mesh"] = [(t2, -f * e)]


def _ladder(fine: History, coarse: list, name: str) -> tuple:
    """(times, d − d_1 (M, 3), D1 = max |d − d_1|, D2 = max|d_1 − d_2| or None) of a run and one or
    two coarser runs of the same scene, at sensor `name`."""
    t2, e, D1 = _first_difference(fine, coarse[0], name)
    return t2, e, D1, _second_difference(coarse, name)


def _first_difference(fine: History, coarse: History, name: str) -> tuple:
    """(times, d − d_1 (M, 3), D1 = max |d − d_1|) at sensor `name`."""
    t2, e = difference(fine.t, fine.deflections[name], coarse.t, coarse.deflections[name])
    return t2, e, float(np.linalg.norm(e, axis=1).max())


def _second_difference(coarse: list, name: str) -> float | None:
    """D2 = max |d_1 − d_2| of the two coarser runs, None with one."""
    if len(coarse) < 2:
        return None
    return float(np.linalg.norm(difference(coarse[0].t, coarse[0].deflections[name], coarse[1].t,
                                           coarse[1].deflections[name])[1], axis=1).max())


def _time_step(scene: Scene, roms: dict, history: History, out: dict, bands: dict, progress, runs: Runs):
    """Richardson from the runs at 2·dt and, where the differences are past the linear range,
    4·dt; or with the step-size control's steps 2× and 4× longer (its tolerance × 4 and × 16)
    (module docstring)."""
    solver = scene.data["solver"]
    order = 4 if solver["method"] == "explicit" else 2
    if solver["adaptive"]:
        tol = solver["step_tolerance"]
        runs_at = {k: f"step_tolerance {k * k * tol:g}" for k in (2, 4)}
    else:
        runs_at = {k: f"{k}·dt = {k * solver['dt']:g} s" for k in (2, 4)}
    longer, first, why = [], {}, ""
    for k in (2, 4):
        if k == 4:          # the 4·dt run only where some D1 is past the linear range (richardson_factor)
            first = {name: _first_difference(history, longer[0], name) for name in out}
            if not any(first[name][2] > LINEAR * est.signal_m for name, est in out.items()):
                why = f"no run at {runs_at[4]}: the differences are linear in the error"
                break
        if progress is not None:
            progress.say(f"  time step: the run again at {runs_at[k]}")
        try:
            longer.append(runs.simulate(scene, roms, _quiet(progress, f"time step estimate's run at {k}·dt"),
                                        step_factor=k))
        except (SimulationError, InputError) as e:
            why = f"the run at {runs_at[k]} failed ({e})"
            break
    for name, est in out.items():
        if not longer:
            est.notes["time_step"] = f"{why}: dt is too large to estimate"
            continue
        t2, e, D1 = first.get(name) or _first_difference(history, longer[0], name)
        D2 = _second_difference(longer, name)
        f = richardson_factor(D1, D2, order, est.signal_m)
        est.unresolved = f == 1.0
        est.sources["time_step"] = f * D1
        est.notes["time_step"] = (f"max|d_h − d_2h| = {D1:.3g} m" + (f", max|d_2h − d_4h| = {D2:.3g} m" if D2
                                  is not None else f" ({why}; order {order} assumed)") +
                                  ("; the step does not resolve the motion" if est.unresolved else ""))
        bands[name]["time_step"] = [(t2, f * np.linalg.norm(e, axis=1) if est.unresolved else -f * e)]


def _modes(scene: Scene, roms: dict, history: History, step: CompanionStep, richer, out: dict, bands: dict, progress,
           runs: Runs, fewer=None):
    """The difference to the run with more modes (`richer`, at the step's k·dt), plus the
    quasi-static part that the richer model still misses. Where there is none, or its run fails
    (more stiffened modes may flutter: bench/RESULTS.md), `fewer()` -> (scene, roms) with fewer
    modes, built on demand: the difference to its run is that model's error, an upper estimate
    of this one's, plus this model's quasi-static part; without either, that part alone."""
    base, against, why = (scene, roms, history), None, "no run with more modes"
    if richer is not None:
        try:
            base = (richer[0], richer[1], _same_step(richer, step, "modes", "with more modes", progress, runs))
            against = base
        except (SimulationError, InputError) as e:
            why = f"the run with more modes failed ({e})"
    if against is None and fewer is not None and (poorer := fewer()) is not None:
        try:
            against = (poorer[0], poorer[1], _same_step(poorer, step, "modes", f"with fewer modes ({why})", progress,
                                                        runs))
        except (SimulationError, InputError) as e:
            why += f"; so did the run with fewer modes ({e})"
    model = build_model(base[0], base[1])
    against_model = model if against is base else build_model(against[0], against[1]) if against is not None else None
    factors = {}
    for name, est in out.items():
        parts = []
        if against is not None:
            t2, e = difference(step.run.t, step.run.deflections[name], against[2].t, against[2].deflections[name])
            parts.append((t2, e))
            m_run = against_model.roms[against_model.sensors[name].body].n_modes
            note = (f"against the run with {m_run} modes{step.label}" if against is base else
                    f"{why}; against the run with {m_run} modes{step.label}: that model's error, an upper estimate")
        else:
            note = f"{why}; quasi-static part only"
        mk, r = model.sensors[name], model.sensor_residuals.get(name)
        if r is not None:
            if mk.body not in factors:
                factors[mk.body] = _factor_history(model, base[2], mk.body, r.shape[1])
            ts, lc = factors[mk.body]
            e = residual_deflection(r, lc)
            parts.append((ts, -e))
            f_top = float(model.roms[mk.body].frequencies_hz.max(initial=0.0))
            share = power_above(ts, e, CUTOFF_SHARE * f_top)
            note += (f"; residual flexibility (quasi-static) {np.linalg.norm(e, axis=1).max():.3g} m, "
                     f"{100 * share:.2g} % of its power at or above {CUTOFF_SHARE:g} x the highest "
                     f"kept frequency ({f_top:.4g} Hz)")
        elif richer is None:
            note += "; the ROM holds no residual flexibility (a ROM file written without it)"
        est.notes["modes"] = note
        if parts:
            est.sources["modes"] = float(combined(parts[0][0], parts).max())
            bands[name]["modes"] = parts


def _factor_history(model: Model, history: History, body: int, n_cases: int) -> tuple:
    """(times (S,), λ (S, n_cases)) of body's load cases on at most MAX_SAMPLES evenly spaced steps;
    ẍ from the recorded velocities (central differences)."""
    sys_ = model.system
    t, X, V, L = history.t, history.coordinates, history.velocities, history.multipliers
    A = np.gradient(V, t, axis=0) if len(t) > 1 else np.zeros_like(V)
    idx = np.unique(np.linspace(0, len(t) - 1, min(len(t), MAX_SAMPLES)).round().astype(int))
    lc = np.array([sys_.load_factors(body, X[k], V[k], A[k], L[k], t[k], n_cases) for k in idx])
    return t[idx], lc
