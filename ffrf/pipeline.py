"""The main job: scene -> (missing or stale) FE models and ROMs -> motion and its error estimate
(ffrf/simulation.py writes the results).

Only what a scene requires is built: rigid bodies with given mass properties never touch FE
code, and a ROM whose input hash matches the scene is reused from the build cache
(contracts/cache.py: files named by body and content hash, bounded after each build; a cached
file that fails its checks is rebuilt, with a warning). FE code (gmsh, dolfinx, SLEPc) is
imported only when a ROM must be built. A file the scene names (`rom = "…"`) that fails its
checks is refused (InputError naming the file and how to rebuild it).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from contracts.cache import bound, cache_path, cached
from contracts.errors import InputError
from contracts.hashing import beam_input_hash, body_input_hash, rom_input_hash
from contracts.progress import Progress
from contracts.rom import read_rom, rigid_rom
from contracts.scene import Scene

from .variants import MESH_RATIO, coarser, fewer_modes, more_modes, stiffened, variant


def body_roms(scene: Scene, build_dir="build", progress: Progress | None = None, build: bool = True,
              siblings: dict | None = None) -> dict:
    """A ROM for every body of the scene: read, reused from the cache, or built (with
    build=False a missing or stale one is an error: `ffrf study` builds them beforehand).
    `siblings`: body name -> more reduction tables of it to build with its own, where they share
    its factorisation (reduce.run.shares_factorisation; the error estimate's companions)."""
    progress = progress or Progress(enabled=False)
    build_dir = Path(build_dir)
    roms = {}
    for b in scene.bodies:
        name = b["name"]
        if "rom" in b:
            roms[name] = read_rom(scene.resolve(b["rom"]))
        elif b["type"] == "rigid" and "mass" in b:               # with center_of_mass and inertia (contracts.scene)
            roms[name] = rigid_rom(name, b["mass"], b["center_of_mass"], b["inertia"])
        elif b["type"] == "rigid":
            roms[name] = _rigid_from_geometry(scene, b, build_dir, progress, build)
        else:
            roms[name] = flexible_rom(scene, b, build_dir, progress, build, (siblings or {}).get(name, ()))
    return roms


def built_inputs(scene: Scene, b: dict) -> tuple:
    """(FE model hash, ROM hash) of what the pipeline builds for body `b`, None where it builds
    nothing: a flexible solid has both, a beam only a ROM, a rigid body from geometry only an FE
    model, a body with a ROM file or given mass properties neither."""
    if "rom" in b or (b["type"] == "rigid" and "mass" in b):
        return None, None
    if b["type"] == "rigid":
        return body_input_hash(scene, b), None
    if "reduction" not in b:
        raise InputError(f"bodies.{b['name']}.reduction", None, "a flexible body needs a reduction table, "
                         "e.g. reduction = { method = 'modes', modes = 4 }")
    if b["model"] == "beam":
        return None, rom_input_hash(beam_input_hash(scene, b), b["reduction"])
    fe_hash = body_input_hash(scene, b)
    return fe_hash, rom_input_hash(fe_hash, b["reduction"])


def _not_built(path: Path):
    return RuntimeError(f"{path} is missing or stale and building is off")


def flexible_rom(scene: Scene, b: dict, build_dir: Path, progress: Progress, build: bool = True, siblings=()):
    """The body's ROM from build_dir when its input hash matches, else built: the seed's beam
    route (numpy/scipy, no meshing) or the solid route (FE code imported only then), with those
    of `siblings` (reduction tables) not in the cache that share its factorisation; without
    them where they cannot be built (_siblings_field)."""
    name = b["name"]
    fe_hash, want = built_inputs(scene, b)
    beam = b["model"] == "beam"
    path = cache_path(build_dir, name, want, "rom")
    rom = cached(path, want, read_rom, progress)
    if rom is not None:
        progress.say(f"ROM {path} is up to date")
        return rom
    if not build:
        raise _not_built(path)
    if beam:
        from reduce.beam import reduce_beam
        reduce_beam(scene, name, path, build_dir, progress=progress)
    else:
        from reduce import reduce_body
        from reduce.run import shares_factorisation
        todo = [s for s in siblings if shares_factorisation(b["reduction"], s)
                and not cache_path(build_dir, name, rom_input_hash(fe_hash, s), "rom").is_file()]
        try:
            reduce_body(scene, name, path, build_dir, progress=progress, siblings=todo)
        except InputError as e:
            if not _siblings_field(e.field, b["reduction"], todo):
                raise
            reduce_body(scene, name, path, build_dir, progress=progress)
    rom = read_rom(path)
    bound(build_dir, name, progress)
    return rom


def _siblings_field(field: str, reduction: dict, siblings: list) -> bool:
    """Whether an error in `field` is the siblings' and not the body's own: it names a reduction
    key in which a sibling differs from the body's table (more modes than the mesh holds; geometric
    stiffening of a body without stress states). Each companion then says so when it is built alone."""
    key = field.rsplit(".reduction.", 1)[-1] if ".reduction." in field else None
    return key is not None and any(s.get(key) != reduction.get(key) for s in siblings)


def _rigid_from_geometry(scene: Scene, b: dict, build_dir: Path, progress: Progress, build: bool):
    from preprocess import cached_fe_body, preprocess_body, read_fe_body
    want, _ = built_inputs(scene, b)
    path = cache_path(build_dir, b["name"], want, "fe")
    fe = cached_fe_body(path, want, progress)
    if fe is not None:
        progress.say(f"FE model {path} is up to date")
    else:
        if not build:
            raise _not_built(path)
        preprocess_body(scene, b["name"], path, progress=progress)
        fe = read_fe_body(path)
        bound(build_dir, b["name"], progress)
    mp = fe.mass_properties()
    return rigid_rom(b["name"], mp["mass"], mp["center_of_mass"], mp["inertia"], input_hash=want,
                     interfaces={k: v.center for k, v in fe.interfaces.items()})


def companions(scene: Scene, build_dir, progress: Progress | None = None, sources=None,
               roms: dict | None = None) -> dict:
    """The models the error estimate compares with (multibody.accuracy.estimate_errors), as
    (scene, ROMs) built or from the cache (ffrf/variants.py): "modes" with MODES_FACTOR x the
    modes, "model_form" with geometric stiffening, "mesh" (MESH_RATIO, the two with MESH_RATIO
    and MESH_RATIO² x the element size). None where the scene has no such variant or a body
    cannot have it (said as a warning). With "modes" also "fewer_modes": a callable that builds
    the model with 1/MODES_FACTOR of the modes when the estimate needs it (_fewer_modes).
    `sources`: only those (default: all). `roms`: the scene's own, where known (an "auto" body's
    companion doubles the modes its ROM kept; else read)."""
    progress = progress or Progress(enabled=False)
    auto = any(b.get("reduction", {}).get("modes") == "auto" for b in scene.bodies if b["type"] == "flexible")
    if auto:
        kept = {k: r.n_modes for k, r in (roms or body_roms(scene, build_dir, progress)).items()}
    else:
        kept = None
    out = {}
    for source, variants in _estimate_variants(scene, sources, kept).items():
        said = progress.within(f"[{source.replace('_', ' ')} estimate's model]")
        try:
            built = [(v, body_roms(v, build_dir, said)) for v in variants] if all(variants) else None
        except InputError as e:
            progress.warn(f"the {source.replace('_', ' ')} estimate has no model to compare with: {e}")
            built = None
        out[source] = None if built is None else (MESH_RATIO, built) if source == "mesh" else built[0]
    if not sources or {"modes", "fewer_modes"} & set(sources):
        out["fewer_modes"] = lambda: _fewer_modes(scene, build_dir, progress, kept)
    return out


def _fewer_modes(scene: Scene, build_dir, progress: Progress, kept) -> tuple | None:
    """The modes estimate's fallback (multibody.accuracy: where the run with more modes fails or
    cannot be built): (scene, roms) with 1/MODES_FACTOR of the modes, built when called; None
    where a body cannot have fewer."""
    fewer = variant(scene, lambda b: fewer_modes(b, kept))
    if fewer is None:
        return None
    try:
        return fewer, body_roms(fewer, build_dir, progress.within("[modes estimate's fallback model]"))
    except InputError as e:
        progress.warn(f"the modes estimate has no model with fewer modes either: {e}")
        return None


class LazyCompanions:
    """companions() source by source, built when the estimate first asks for one (`get`): an
    accuracy target's estimate may skip sources (multibody.accuracy SKIPPED) or ask only one."""

    def __init__(self, scene: Scene, build_dir, progress: Progress, roms: dict):
        self.scene, self.build_dir, self.progress, self.roms, self._built = scene, build_dir, progress, roms, {}

    def __bool__(self) -> bool:
        return True

    def get(self, source: str, default=None):
        if source not in self._built:
            self._built[source] = companions(self.scene, self.build_dir, self.progress, [source], self.roms)[source]
        return self._built[source]


def _estimate_variants(scene: Scene, sources=None, kept: dict | None = None) -> dict:
    """source -> the variants of `scene` its estimate runs (None: the scene has no such variant),
    for `sources` (default: all); `kept`: body -> the modes of its ROM (that "auto" modes kept)."""
    sources = set(sources or ("modes", "model_form", "mesh"))
    out = {}
    if "modes" in sources:
        out["modes"] = [variant(scene, lambda b: more_modes(b, kept))]
    if "model_form" in sources:
        out["model_form"] = [variant(scene, stiffened)]
    if "mesh" in sources:
        coarse = variant(scene, coarser)
        out["mesh"] = [coarse, coarse and variant(coarse, coarser)]
    return out


@dataclass
class Run:
    """One model of a scene run: its motion, its error estimates and what it cost."""
    scene: Scene
    history: object                   # multibody.history.History
    estimates: dict                   # sensor -> multibody.accuracy.SensorEstimate ({} when off)
    simulate_s: float                 # building what was missing and integrating
    integrate_s: float                # the time integration alone
    estimate_s: float                 # the error estimate's runs (and its models, built once)
    roms: dict                        # body name -> the ROM it ran with


def run_scene(scene: Scene, build_dir="build", progress: Progress | None = None, runs=None, sources=None,
              check=None, companion_step=None) -> Run:
    """Build what is missing, integrate, and estimate the errors of the sensors' deflections
    (`sources`: only those, multibody.accuracy.SOURCES by default). `runs`
    (multibody.runs.Runs): the runs of earlier models, reused where one is asked again.
    `check(roms)`: called once the ROMs are known, before the integration (the output's size).
    `companion_step`: the step of the estimate's companion runs (multibody.accuracy.estimate_errors);
    with it the companions are built only as the estimate asks for them (LazyCompanions)."""
    from multibody import compile_ahead
    from multibody.accuracy import estimate_errors
    from multibody.runs import Runs

    progress = progress or Progress(enabled=False)
    runs = runs or Runs()
    t0 = time.perf_counter()
    estimate = _estimated(scene)
    models = None
    lazy = companion_step is not None
    prebuilt = estimate and not lazy               # the estimate's models, built while numba compiles
    variants = [v for vs in _estimate_variants(scene, sources).values() for v in vs] if prebuilt else []
    ahead = compile_ahead.start(scene, progress) if _fe_work([scene, *variants], build_dir) else None
    try:
        roms = body_roms(scene, build_dir, progress, siblings=_siblings(scene, sources) if estimate else None)
        if check is not None:
            check(roms)
        if ahead is not None and ahead.running() and prebuilt:
            models = companions(scene, build_dir, progress, sources, roms)
        if ahead is not None:
            ahead.wait(progress)
    finally:
        if ahead is not None:
            ahead.stop()
    t1 = time.perf_counter()
    with progress.stage("simulate", "time integration"):
        history = runs.simulate(scene, roms, progress)
    t_sim = time.perf_counter() - t0
    t_int = time.perf_counter() - t1
    estimates, t_est = {}, 0.0
    flexible = {b["name"] for b in scene.bodies if b["type"] == "flexible"}
    without = [s["name"] for s in scene.data["sensors"] if s["body"] in flexible and s["name"] not in history.deflections]
    if estimate and without:
        progress.warn(f"no error estimate at sensor(s) {', '.join(without)}: their bodies keep no elastic coordinates "
                      "(reduction.modes = 0 and no interface modes), so they deflect by nothing")
    if estimate and history.deflections:
        with progress.stage("estimate", "error estimates of the sensors' elastic deflections"):
            models = models or (LazyCompanions(scene, build_dir, progress, roms) if lazy else
                                companions(scene, build_dir, progress, sources, roms))
            estimates = estimate_errors(scene, roms, history, progress, models, runs, sources, companion_step)
        t_est = time.perf_counter() - t0 - t_sim
    return Run(scene, history, estimates, t_sim, t_int, t_est, roms)


def _siblings(scene: Scene, sources=None) -> dict:
    """body name -> the reduction tables of the modes and model-form companions of `scene` (for
    `sources`, default all), built with the body's own ROM from its factorisation (body_roms)."""
    wanted = {"modes", "model_form"} & set(sources or ("modes", "model_form"))
    out = {}
    for v in (vs[0] for vs in _estimate_variants(scene, wanted).values()):
        for b in v.bodies if v is not None else ():
            if b["type"] == "flexible" and b.get("model") != "beam" and "reduction" in b and "rom" not in b:
                if b["reduction"] != scene.body(b["name"])["reduction"]:
                    out.setdefault(b["name"], []).append(b["reduction"])
    return out


def _fe_work(scenes, build_dir) -> bool:
    """Whether running `scenes` meshes or reduces a solid (seconds to minutes, enough to compile
    the solver kernels meanwhile): a body's FE model or ROM is not in the cache under its hash."""
    for sc in filter(None, scenes):
        for b in sc.bodies:
            fe, rom = built_inputs(sc, b)
            if fe is not None and not cache_path(build_dir, b["name"], rom or fe, "rom" if rom else "fe").is_file():
                return True
    return False


def _estimated(scene: Scene) -> bool:
    """Whether a run of `scene` estimates its errors: the estimate is on and a sensor is on a
    flexible body (its deflection is what the estimate is of)."""
    flexible = {b["name"] for b in scene.bodies if b["type"] == "flexible"}
    return scene.data["accuracy"]["estimate"] and any(s["body"] in flexible for s in scene.data["sensors"])
