"""A ROM from a modal body file another tool reads (MBDyn's FEM file, Simpack's SID): what the
readers of ffrf/export/mbdyn.py and sid.py share once they have the file's arrays."""
from __future__ import annotations

import hashlib
import re
from pathlib import Path

import numpy as np

from contracts.errors import InputError


def modal_rom(path: Path, raw: bytes, what: str, description: str, nodes: np.ndarray, modes: np.ndarray,
              K: np.ndarray, M: np.ndarray, D: np.ndarray, invariants: dict, interfaces: dict,
              mass_properties: dict, mass_field: str):
    """The checked ROM (contracts.rom) of a modal body file `path` (its bytes `raw`, named by
    `what` in errors): frequencies from (K, M), diagonal or not; named after the file. A modal
    mass that is not positive definite is refused, naming `mass_field`."""
    from contracts.rom import ROM, check_rom, check_rom_physics, generalized_eigenvalues

    where = str(path)
    try:
        lam = generalized_eigenvalues(K, M)
    except np.linalg.LinAlgError:
        raise InputError(f"{where} {mass_field}", "not positive definite", "allowed: a positive definite modal mass "
                         "(a static model, without modal mass, has no frequencies for ffrf)") from None
    diagonal = not (np.abs(K - np.diag(np.diag(K))).max() or np.abs(M - np.diag(np.diag(M))).max())
    freq = np.sqrt(np.clip(np.diag(K) / np.diag(M) if diagonal else lam, 0, None)) / (2 * np.pi)
    name = re.sub(r"[^A-Za-z0-9_-]", "_", path.name.split(".")[0]) or "body"
    rom = ROM(name=name, input_hash=hashlib.sha256(raw).hexdigest(), method="modes",
              frame={"origin_in_geometry": np.zeros(3), "axes": "geometry", "description": description,
                     "reference_conditions": {}},
              order=0, nodes=nodes, cells=np.zeros((0, 4), dtype=np.int64), modes=modes, frequencies_hz=freq,
              K=K, M=M, D=D, invariants=invariants, interfaces=interfaces, stress_modes=None,
              mass_properties=mass_properties)
    try:
        rom = check_rom(rom)
        check_rom_physics(rom)
    except InputError as e:
        raise InputError(what, where, f"does not make a ROM: {e}") from None
    return rom
