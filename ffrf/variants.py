"""Scene variants: the same scene with one knob of every flexible body it reduces refined or
coarsened, for the error estimate's companion models (ffrf.pipeline.companions) and for
accuracy targets (ffrf/accuracy_target.py). Pure functions of the validated scene data."""
from __future__ import annotations

import copy

from contracts.scene import Scene, scene_from_dict

MODES_FACTOR = 2           # the modes estimate compares with MODES_FACTOR x the modes (multibody/accuracy.py)


def variant(scene: Scene, change) -> Scene | None:
    """The scene with `change(body)` applied to every flexible body it reduces, or None when it
    reduces none (ROM files given, rigid bodies only) or `change` changes nothing."""
    data = copy.deepcopy(scene.data)
    bodies = [b for b in data["bodies"] if b["type"] == "flexible" and "rom" not in b and "reduction" in b]
    changed = [change(b) for b in bodies]
    return scene_from_dict(data, scene.base_dir, scene.source) if any(changed) else None


def more_modes(body: dict, kept: dict | None = None) -> bool:
    """MODES_FACTOR x the modes; for "auto" modes MODES_FACTOR x the count it kept (`kept`: body
    name -> its ROM's modes), as a number: a tighter tolerance may keep the same modes once the
    modes it chooses from run out (reduce/mode_selection.py AUTO_MAX). False for an "auto" body
    whose ROM is not known yet."""
    red = body["reduction"]
    if red["modes"] == "auto":
        if not kept or body["name"] not in kept:
            return False
        red["modes"] = MODES_FACTOR * kept[body["name"]]
        red.pop("modes_tolerance", None)
    else:
        red["modes"] *= MODES_FACTOR
    return True


def fewer_modes(body: dict, kept: dict | None = None) -> bool:
    """The modes / MODES_FACTOR (an "auto" body: of the count its ROM kept, `kept`); False where
    that leaves none."""
    red = body["reduction"]
    m = (kept or {}).get(body["name"]) if red["modes"] == "auto" else red["modes"]
    if not m or m // MODES_FACTOR < 1:
        return False
    red["modes"] = m // MODES_FACTOR
    red.pop("modes_tolerance", None)
    return True


def stiffened(body: dict) -> bool:
    """Geometric stiffening on (an imported body whose elements give no stresses refuses it when
    reduced: the estimate then says it has no model to compare with)."""
    was = body["reduction"].get("geometric_stiffening", False)
    body["reduction"]["geometric_stiffening"] = True
    return not was


def mesh_scaled(body: dict, factor: float) -> bool:
    """Element size x factor (solid: the mesh and every interface's local size; beam: the element
    count / factor); False when a beam cannot be coarser."""
    if "fe_model" in body:                 # an imported mesh is what it is
        return False
    if body["model"] == "beam":
        n = round(body["elements"] / factor)
        if n < 1 or n == body["elements"]:
            return False
        body["elements"] = n
        return True
    body["mesh"]["size"] = scaled_size(body["mesh"]["size"], factor)
    for itf in body.get("interfaces", {}).values():
        if "mesh_size" in itf:
            itf["mesh_size"] = scaled_size(itf["mesh_size"], factor)
    return True


def scaled_size(size: float, factor: float) -> float:
    """size x factor to 12 significant digits: a size reached two ways (0.005 x √2 x √2 and 0.01,
    a refined model's coarser companion and the model before it) is one number, so one content
    hash (one FE model and ROM in the cache, one run in the memo), not a second gmsh mesh of it:
    gmsh meshes 0.02 and 0.020000000000000004 differently."""
    return float(f"{size * factor:.12g}")


MESH_RATIO = 2 ** 0.5       # the mesh estimate's coarser meshes: element size x this, and x its square


def coarser(body: dict) -> bool:
    return mesh_scaled(body, MESH_RATIO)


def finer(body: dict) -> bool:
    return mesh_scaled(body, 0.5)
