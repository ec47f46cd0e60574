"""Content hashes that decide whether a cached FE model or ROM is stale ("model only what a
scene requires"). Pure Python: the multibody side checks ROMs without touching FE code."""
from __future__ import annotations

import hashlib
import json

from .rom import ROM_VERSION
from .scene import FE_MODEL_FILES, Scene

FE_FORMAT_VERSION = 3             # 2: content checksum; 3: an import's elements and material
GEOMETRY_FILE_KINDS = ("step", "iges", "brep", "msh")


def body_input_hash(scene: Scene, body: dict) -> str:
    """Everything the FE model depends on: the body's geometry, material, mesh and interface
    keys, the geometry file's bytes, and the FE format version; for an imported FE model its
    settings and the bytes of each of its files (deck and matrices)."""
    keys = {k: body.get(k) for k in ("geometry", "material", "regions", "mesh", "interfaces")}
    if "fe_model" in body:                     # only then: meshed bodies keep their hashes
        keys["fe_model"] = body["fe_model"]
    h = hashlib.sha256(json.dumps([FE_FORMAT_VERSION, keys], sort_keys=True).encode())
    for role in FE_MODEL_FILES:
        if role in body.get("fe_model", {}):
            path = scene.resolve(body["fe_model"][role])
            if path.is_file():
                data = path.read_bytes()
                h.update(f"{role}:{len(data)}:".encode())     # lengths keep file boundaries apart
                h.update(data)
    geom = body.get("geometry", {})
    for kind in GEOMETRY_FILE_KINDS:
        if kind in geom:
            path = scene.resolve(geom[kind])
            if path.is_file():
                h.update(path.read_bytes())
    return h.hexdigest()


def rom_input_hash(fe_hash: str, reduction: dict) -> str:
    """The FE model's hash, the reduction settings and the ROM schema version."""
    return hashlib.sha256(json.dumps([ROM_VERSION, fe_hash, reduction], sort_keys=True).encode()).hexdigest()


BEAM_FORMAT_VERSION = 3                # 2: residual flexibility in the ROM; 3: section strains
BEAM_KEYS = ("centerline", "section", "elements", "material", "reference_conditions", "points")


def beam_input_hash(scene: Scene, body: dict) -> str:
    """Everything a beam body's element model depends on (seed's beam route, model = "beam"):
    centreline, section, element count, material, reference conditions, named points (they
    become ROM interfaces), the element kind (planar scenes use the planar element) and the beam
    format version. The ROM's hash is rom_input_hash(beam_input_hash(...), reduction)."""
    keys = {k: body.get(k) for k in BEAM_KEYS}
    kind = "planar" if scene.data["scene"]["planar"] else "spatial"
    return hashlib.sha256(json.dumps(["beam", BEAM_FORMAT_VERSION, kind, keys], sort_keys=True).encode()).hexdigest()
