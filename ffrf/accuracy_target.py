"""Accuracy on demand: refine a scene's model until the estimated error of its sensors' elastic
deflections meets a target (`[accuracy] target`, `ffrf simulate --accuracy X`).

Start from the scene's own model with a longer step (cheap_start); run it with its error
estimate (multibody.accuracy) and, while some target sensor's estimated total exceeds
max(target x its deflection signal, floor_m), refine the knob that removes the most of that
sensor's estimated error per unit of added cost (_by_gain_per_cost; the step first where it
does not resolve the motion):

  time step   dt x (BUDGET · target / e_dt)^(1/p) within [1/8, 1/2] (p the method's order; 1/8
              where the step does not resolve the motion, whose total is then not counted as a
              stall either), rounded down to a power of 2 so that the model's runs at 2·dt and
              4·dt are earlier ones;
              with step-size control its tolerance x the square of that
  modes       x MODES_FACTOR on every flexible body (that model's ROM is the one the estimate
              already built)
  model form  geometric stiffening on every flexible body
  mesh        half the element size (beams: twice the elements)

Each model after the first estimates only the source whose knob was refined, the time step
too where that knob is the modes, and the mesh too where the knob is the modes or the step and
the mesh's estimate takes more than RESTATE_SHARE of what is allowed (_asked_next); the others
are carried over from the model that last estimated them (their knobs are unchanged; in the
effectivity grids of bench/RESULTS.md a source's estimate mostly moves by a few per cent with
the other knobs, the mesh's by up to 10x with the step). The modes, model-form and mesh
companions run at 2·dt or 4·dt where the time-step error there stays a small share of the
target (_companion_step), at half or a quarter of their cost, and not at all on a run whose
step does not resolve the motion: the step is refined first, and they are estimated with the
first model whose step does (until then the target is not met). Companions are built as the
estimate asks for them. Models are reused through the build cache, and runs through a memo
(multibody/runs.py): a refined model's companion that an earlier model ran is not run again.
It stops with a diagnosis naming the limiting source when the estimate stalls (the total not
STALL_RATIO smaller than two models before, the dominant source's knob among those refined
since: where cheaper knobs took those refinements, the dominant one is refined next instead) or
after `max_models`, or when a stiffened model's model form (the geometric nonlinearity FFRF
leaves out) dominates, which no knob of this model class refines, or when a refined model
cannot run (its run's own message inside). "Met" is met for the sources estimated, and the
report says which those were. Raises TargetNotMet (an InputError: exit 2) with the diagnosis.
"""
from __future__ import annotations

import copy
import math
import time

from contracts.errors import InputError, SimulationError
from contracts.progress import Progress
from contracts.scene import Scene, scene_from_dict
from multibody.accuracy import SKIPPED, SOURCES
from multibody.runs import Runs

from .pipeline import Run, run_scene
from .variants import finer, more_modes, stiffened, variant

BUDGET = 0.5                  # the share of the target a refined time step aims at
STALL_RATIO = 1.2             # the total must fall by this factor over two refinements
PROXY_SHARE = 1 / 8           # companions at k·dt while k^p e_dt is at most this share of what the target allows
START_COARSER = 8             # the first model's step: the scene's x up to this (a power of 2) ...
START_STEPS = 200             # ... keeping at least this many steps over the run
RESTATE_SHARE = 0.5           # a mesh estimate above this share of what is allowed is made again (_asked_next)


class TargetNotMet(InputError):
    """The model class cannot reach the target: the estimate stalls under refinement."""


def _worst(run: Run, sensors: list, target: float, floor: float) -> tuple:
    """(worst sensor, its total estimate over what it may be, the allowed metres, the estimate)."""
    rows = []
    for name in sensors:
        e = run.estimates[name]
        allowed = max(target * e.signal_m, floor)
        rows.append((e.total_m / allowed if allowed > 0 else float("inf"), name, e, allowed))
    ratio, name, e, allowed = max(rows, key=lambda r: r[0])
    return name, ratio, allowed, e


def _dominant(e) -> str | None:
    """The source with the largest estimate; None when none could be estimated."""
    return max((s for s, v in e.sources.items() if v is not None), key=lambda s: e.sources[s], default=None)


def _order(scene: Scene) -> int:
    return 4 if scene.data["solver"]["method"] == "explicit" else 2


def _dt_factor(scene: Scene, e, allowed: float) -> float:
    """The step's refinement: (BUDGET · allowed / e_dt)^(1/p) within [1/8, 1/2], down to a power of
    2; 1/8 where the step does not resolve the motion (its estimate says only that the error is
    at least the whole difference, not how much finer a step must be, whatever the target)."""
    if e.unresolved:
        return 1 / 8
    err = e.sources["time_step"]
    factor = min(0.5, max(1 / 8, (BUDGET * allowed / err) ** (1 / _order(scene)))) if err > 0 else 0.5
    return 2.0 ** math.floor(math.log2(factor))          # 1/2, 1/4, 1/8


# One refinement of each knob: the share of its source it removes and the model's cost it adds
# (an order-of-magnitude model): the step by f removes 1 − f^p and costs 1/f − 1 more steps;
# twice the modes remove about half (a bending mode's static share goes with k⁻⁴, its dynamic
# one less) for ~30 % more per step (bench/RESULTS.md, chains: 27 → 46 µs/step per link from 4 to
# 16 modes); stiffening removes the first-order model-form error for ~30 % more reduce (K_G of
# the load cases: 2.3 s on a 7.5 s reduce at 97k DOFs); half the element size removes at least
# half (order ≥ 1 in h, multibody/accuracy.py MESH_MIN_ORDER) for 8x the DOFs of a solid (a beam:
# 2x its elements).
REFINED_SHARE = {"modes": 0.5, "model_form": 1.0, "mesh": 0.5}
ADDED_COST = {"modes": 0.3, "model_form": 0.3, "mesh_solid": 7.0, "mesh_beam": 1.0}
MIN_GAIN = 0.25               # of the excess over the target a refinement is expected to remove


def _by_gain_per_cost(scene: Scene, e, allowed: float) -> list:
    """The sources of estimate `e` in the order their knob's refinement removes the most error
    per unit of added cost (REFINED_SHARE, ADDED_COST), first those that remove at least
    MIN_GAIN of the excess over what is allowed (a cheap knob that barely moves the total is not
    progress); the step alone where it does not resolve the motion."""
    if e.unresolved:
        return ["time_step"]
    solids = any(b["type"] == "flexible" and b.get("model") != "beam" for b in scene.bodies)
    rows = []
    for s, v in e.sources.items():
        if not v:
            continue
        if s == "time_step":
            f = _dt_factor(scene, e, allowed)
            share, cost = 1 - f ** _order(scene), 1 / f - 1
        else:
            share = REFINED_SHARE[s]
            cost = ADDED_COST[f"mesh_{'solid' if solids else 'beam'}"] if s == "mesh" else ADDED_COST[s]
        rows.append((v * share >= MIN_GAIN * (e.total_m - allowed), v * share / cost, s))
    return [s for _, _, s in sorted(rows, reverse=True)]


def _stalled(totals: list, path: list) -> set | None:
    """None while the estimate keeps falling: the last total (over what is allowed) at least
    STALL_RATIO below the one two models before, or fewer than three totals; else the sources whose
    knobs were refined since that model (`totals`: (total ratio, its index in `path`) of the
    models whose step resolves the motion; `path`: the models tried, each with its "refined")."""
    if len(totals) < 3 or totals[-1][0] <= totals[-3][0] / STALL_RATIO:
        return None
    return {p["refined"] for p in path[totals[-3][1]:] if "refined" in p}


def _asked_next(refined: str, pending: set, e, allowed: float) -> tuple:
    """The sources the next model estimates: the refined knob's, those put off, the time step where
    the modes were refined (the added modes are higher: the step's error is theirs as much as the
    kept ones'), and the mesh where the modes or the step were refined and its estimate `e` is
    above RESTATE_SHARE of what is allowed: the mesh error is that of the modes kept as the step
    resolves them (in the pendulum's effectivity grid its estimate moves 2x with the modes and up
    to 10x with the step, bench/RESULTS.md), so carried over it would refine the dearest knob on
    another model's account."""
    again = {refined, *pending} | ({"time_step"} if refined == "modes" else set())
    if refined in ("modes", "time_step") and (e.sources["mesh"] or 0.0) > RESTATE_SHARE * allowed:
        again.add("mesh")
    return tuple(s for s in SOURCES if s in again)


def _refine_dt(scene: Scene, e, allowed: float) -> Scene:
    data = copy.deepcopy(scene.data)
    factor = _dt_factor(scene, e, allowed)
    if data["solver"]["adaptive"]:                  # its steps scale as √tolerance (multibody/step_control.py)
        data["solver"]["step_tolerance"] *= factor ** 2
    else:
        data["solver"]["dt"] *= factor
    return scene_from_dict(data, scene.base_dir, scene.source)


def _companion_step(scene: Scene, previous: dict, target: float, floor: float):
    """estimate_errors' companion_step: the largest k of 4, 2, 1 at which every sensor's time-step
    error, k^p e_dt (e_dt this model's estimate, or the one carried over: its step is unchanged),
    is at most PROXY_SHARE of what the target allows, so that a companion's difference, which
    carries two such errors, is off by at most a quarter of it; 1 where that error is not known;
    0 where the step does not resolve the motion: a companion's difference on such a run says
    little of the converged model's, so the other sources wait for a step that does."""
    p = 4 if scene.data["solver"]["method"] == "explicit" else 2

    def step(estimates: dict) -> int:
        k = 4
        for name, e in estimates.items():
            src = e if e.sources["time_step"] is not None else previous.get(name)
            if src is not None and src.unresolved:
                return 0
            if src is None or src.sources["time_step"] is None:
                return 1
            allowed = max(target * e.signal_m, floor)
            while k > 1 and k ** p * src.sources["time_step"] > PROXY_SHARE * allowed:
                k //= 2
        return k
    return step


def cheap_start(scene: Scene) -> Scene:
    """The first model: the scene's with its step x 2^j, the largest j with 2^j ≤ START_COARSER
    that keeps START_STEPS steps and (fixed steps) a step that divides t_end; with step-size
    control its tolerance x 4^j. A scene whose step is finer than the target needs is thus not
    paid for in full before the estimate says so; one whose step is too coarse costs a model of
    at most 1/START_COARSER of a step it refines to (by up to 8 at a time, _refine_dt)."""
    data = copy.deepcopy(scene.data)
    solver, t_end = data["solver"], data["scene"]["t_end"]
    n = round(t_end / solver["dt"])

    def allowed(k: int) -> bool:                   # a step k times longer
        return k <= START_COARSER and n / k >= START_STEPS and (solver["adaptive"] or n % k == 0)
    j = 0
    while allowed(2 ** (j + 1)):
        j += 1
    if j == 0:
        return scene
    if solver["adaptive"]:
        solver["step_tolerance"] *= 4 ** j
    else:
        solver["dt"] = t_end / (n // 2 ** j)
    return scene_from_dict(data, scene.base_dir, scene.source)


def _knobs(scene: Scene) -> dict:
    """What a path entry says of a model: dt, modes and stiffening of each flexible body."""
    flex = [b for b in scene.bodies if b["type"] == "flexible" and "reduction" in b and "rom" not in b]
    solver = scene.data["solver"]
    return {"dt": solver["dt"], "step_tolerance": solver["step_tolerance"] if solver["adaptive"] else None,
            "modes": {b["name"]: b["reduction"]["modes"] for b in flex},
            "geometric_stiffening": {b["name"]: b["reduction"].get("geometric_stiffening", False) for b in flex},
            "mesh": {b["name"]: f"{b['elements']} elements" if b["model"] == "beam" else b["mesh"]["size"]
                     for b in flex}}


def model_label(k: dict) -> str:
    modes = ",".join(str(v) for v in k["modes"].values())
    mesh = ",".join(f"{v:g} m" if isinstance(v, float) else v for v in k["mesh"].values())
    step = f"dt {k['dt']:.3g} s" if k["step_tolerance"] is None else f"step tolerance {k['step_tolerance']:.3g}"
    return (f"{step}, {modes} modes, mesh {mesh}"
            + (", stiffened" if any(k["geometric_stiffening"].values()) else ""))


def _tried(path: list) -> str:
    """The models of a diagnosis: each one's knobs and estimated total."""
    return "; ".join(f"{model_label(p)}: {100 * p['total_rel']:.3g} %" for p in path)


def _carry_over(estimates: dict, previous: dict, estimated, origin: dict):
    """Fill each sensor's sources this model did not estimate from the previous model's estimate
    (their magnitudes added to its total and band: their series belong to the other model's
    run); their notes name the model that estimated them."""
    for name, e in estimates.items():
        p = previous.get(name)
        if p is None:
            continue
        for s in SOURCES:
            if s in estimated or s not in origin:
                continue
            e.sources[s] = p.sources[s]
            if s == "time_step":
                e.unresolved = p.unresolved
            note = p.notes.get(s, "").split(" [model ")[0]
            e.notes[s] = f"{note} [model {origin[s]}'s estimate: its knob is unchanged since]"
            if p.sources[s] is not None:
                e.band = e.band + p.sources[s]
                e.carried_m += p.sources[s]


def meet_target(scene: Scene, build_dir="build", progress: Progress | None = None) -> tuple:
    """(the final Run, the report: target, met, sources estimated, path of models tried with their
    estimates and costs, total cost). Raises TargetNotMet when the estimate stalls."""
    progress = progress or Progress(enabled=False)
    acc = scene.data["accuracy"]
    target, floor, limit = acc["target"], acc["floor_m"], acc["max_models"]
    data = copy.deepcopy(scene.data)
    data["accuracy"]["estimate"] = True
    current = cheap_start(scene_from_dict(data, scene.base_dir, scene.source))
    path, totals, t0, runs = [], [], time.perf_counter(), Runs()
    asked, previous, origin, pending = SOURCES, {}, {}, set()
    while True:
        progress.say(f"accuracy target {target:g}: model {len(path) + 1}: {model_label(_knobs(current))}")
        reused = runs.reused
        try:
            run = run_scene(current, build_dir, progress, runs, asked,
                            companion_step=_companion_step(current, previous, target, floor))
        except SimulationError as err:                 # a refined model that cannot run: say which
            if not path:
                raise
            raise TargetNotMet("accuracy.target", target, f"not reached: model {len(path) + 1} "
                               f"({model_label(_knobs(current))}, refined in its {path[-1]['refined'].replace('_', ' ')}) "
                               f"cannot run: {err}; models tried: "
                               + _tried(path)) from None
        skipped = {s for s in asked if any(e.notes.get(s) == SKIPPED for e in run.estimates.values())}
        estimated = set(asked) - skipped
        origin.update({s: len(path) + 1 for s in estimated})
        pending = (pending | skipped) - estimated
        _carry_over(run.estimates, previous, estimated, origin)
        previous = run.estimates
        sensors = acc.get("sensors") or list(run.estimates)
        name, ratio, allowed, e = _worst(run, sensors, target, floor)
        dominant = _dominant(e)
        if dominant is None:
            raise TargetNotMet("accuracy.target", target, f"not reached: no error source of {name} could be "
                               f"estimated ({'; '.join(f'{k}: {v}' for k, v in e.notes.items())})")
        path.append({**_knobs(current), "worst_sensor": name, "total_rel": e.relative(e.total_m),
                     "sources_rel": {s: e.relative(v) for s, v in e.sources.items()}, "dominant": dominant,
                     "simulate_s": run.simulate_s, "estimate_s": run.estimate_s,
                     "runs_reused": runs.reused - reused, "estimated": [s for s in SOURCES if s in estimated]})
        progress.say(f"  estimated error {e.total_m:.3g} m = {100 * e.relative(e.total_m):.3g} % of the deflection "
                     f"of {name} (allowed {allowed:.3g} m); dominant: {dominant.replace('_', ' ')}")
        report = {"target": target, "floor_m": floor, "met": ratio <= 1.0 and not pending,
                  "estimated": [s for s, v in e.sources.items() if v is not None],
                  "not_estimated": [s for s, v in e.sources.items() if v is None],
                  "models": path, "cost_s": time.perf_counter() - t0}
        if ratio <= 1.0 and not pending:
            return run, report
        refine = {"time_step": lambda sc: _refine_dt(sc, e, allowed),
                  "modes": lambda sc: variant(sc, lambda b: more_modes(b, {k: r.n_modes for k, r in run.roms.items()})),
                  "model_form": lambda sc: variant(sc, stiffened), "mesh": lambda sc: variant(sc, finer)}
        if not e.unresolved:                   # an unresolved step's total is no estimate to stall on
            totals.append((ratio, len(path) - 1))
        window = _stalled(totals, path)
        untried = refine[dominant](current) if window is not None and dominant not in window \
            and len(path) < limit and not pending else None
        if untried is not None:                # cheaper knobs took the window: the dominant one first
            totals = totals[-1:]
        elif window is not None or len(path) >= limit:
            why = ("the estimate stalls" if len(path) < limit else f"{limit} models tried (accuracy.max_models)")
            raise TargetNotMet("accuracy.target", target,
                               f"not reached: {why} at {100 * e.relative(e.total_m):.3g} % of the deflection of "
                               f"{name}, limited by the {dominant.replace('_', ' ')} error "
                               f"({e.notes.get(dominant, '')}); models tried: "
                               + _tried(path))
        flexible = [b for b in current.bodies if b["type"] == "flexible"]
        if dominant == "model_form" and e.sources["model_form"] > allowed and \
                all(b.get("reduction", {}).get("geometric_stiffening") for b in flexible):
            raise TargetNotMet("accuracy.target", target, f"not reached: the stiffened model's model form dominates "
                               f"({100 * e.relative(e.sources['model_form']):.3g} % of the deflection of {name}, "
                               f"above the {100 * e.relative(allowed):.3g} % allowed, of an estimated total "
                               f"{100 * e.relative(e.total_m):.3g} %: {e.notes.get('model_form', '')}); the deformation "
                               "is too large for linear modes on a floating frame, even stiffened: a geometrically "
                               "nonlinear FE model")
        if untried is not None:
            chosen = (dominant, untried)
        else:
            order = ["time_step"] if pending else _by_gain_per_cost(current, e, allowed)
            chosen = next(((src, sc) for src in order if (sc := refine[src](current)) is not None), None)
        if chosen is None:
            raise TargetNotMet("accuracy.target", target, f"not reached: the {dominant.replace('_', ' ')} error "
                               f"dominates ({100 * e.relative(e.total_m):.3g} % of the deflection of {name}) and "
                               "no body of the scene can be refined in it (ROM files given)")
        path[-1]["refined"] = chosen[0]
        current, asked = chosen[1], _asked_next(chosen[0], pending, e, allowed)
