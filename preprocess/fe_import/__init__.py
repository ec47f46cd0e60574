"""FE models exported by other codes (Abaqus, CalculiX, ANSYS) as FE bodies: the preprocess stage's
route for a body with `fe_model` instead of geometry (contracts/scene.py FE_MODEL).

    body = import_body_model(scene, "block")      # an FEBody, as build_body_model returns

Files are read here (the edge); inp, abaqus, calculix and ansys parse their text, fe_body turns
the arrays into the FEBody's.
"""
from __future__ import annotations

import numpy as np

from contracts.errors import InputError
from contracts.hashing import body_input_hash
from contracts.progress import Progress
from contracts.scene import FE_UNIT_SYSTEMS, Scene

from ..body_model import FEBody
from ..interfaces import select_interfaces
from . import abaqus, ansys, calculix
from .fe_body import (body_cells, global_matrix, mass_rank_deficit, node_coordinates, node_set_indices,
                      oriented, scalar_mass, tet_volume)
from .inp import parse_deck

REGION = "fe_model"              # the one region of an imported body (no material per cell)


def _read(scene: Scene, fe: dict, key: str, where: str) -> tuple[str, str]:
    """(text, path) of the file `fe_model.<key>` names."""
    path = scene.resolve(fe[key])
    field = f"{where}.fe_model.{key}"
    if not path.is_file():
        raise InputError(field, str(path), "does not exist" if not path.exists() else "is not a file")
    try:
        return path.read_text(encoding="utf-8"), str(path)
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(field, str(path), f"cannot be read as text ({e})") from None


def import_body_model(scene: Scene, name: str, progress: Progress | None = None) -> FEBody:
    """The FEBody of body `name`'s exported FE model, in SI units."""
    progress = progress or Progress(enabled=False)
    body = scene.body(name)
    fe, where = body["fe_model"], f"bodies.{name}"
    with progress.stage("import", f"reading the {fe['format']} export of {name}"):
        if fe["format"] == "ansys":
            deck = ansys.deck(_read(scene, fe, "nodes", where)[0], _read(scene, fe, "elements", where)[0],
                              f"{where}.fe_model")
        else:
            deck = parse_deck(_read(scene, fe, "inp", where)[0], f"{where}.fe_model.inp")
        mesh_field = f"{where}.fe_model.{'elements' if fe['format'] == 'ansys' else 'inp'}"
        labels, cells, order = body_cells(deck, mesh_field)
        files = {key: _read(scene, fe, key, where) for key in ("stiffness", "mass")}
        if fe["format"] == "ansys":
            blocks = ansys.parse_dof_map(_read(scene, fe, "dof_map", where)[0], f"{where}.fe_model.dof_map")
            entries = {key: ansys.entries(ansys.parse_matrix_market(t, f"{where}.fe_model.{key}"), blocks,
                                          f"{where}.fe_model.{key}") for key, (t, _) in files.items()}
        elif fe["format"] == "abaqus":
            entries = {key: abaqus.parse_mtx(t, deck.labels, f"{where}.fe_model.{key}") for key, (t, _) in files.items()}
        else:
            dof = calculix.parse_dof(_read(scene, fe, "dof", where)[0], f"{where}.fe_model.dof")
            entries = {key: calculix.parse_matrix(t, dof, f"{where}.fe_model.{key}") for key, (t, _) in files.items()}
        K, M = (global_matrix(entries[k], labels, deck.labels, f"{where}.fe_model.{k}", files[k][1])
                for k in ("stiffness", "mass"))
    length, mass, force = FE_UNIT_SYSTEMS[fe["unit"]]
    nodes = node_coordinates(deck, labels) * length
    K = K * (force / length)
    M_s = scalar_mass(M, f"{where}.fe_model.mass", files["mass"][1]) * mass
    deficit = mass_rank_deficit(M_s)
    if deficit:
        progress.say(f"  note: {name}'s mass matrix is singular (about {3 * deficit} of {3 * len(nodes)} DOFs "
                     "without mass, e.g. a reduced mass quadrature): positive semi-definite, which the "
                     "eigensolve's negative shift allows; modes without mass are not kept")
    if order == 1:
        cells = oriented(nodes, cells)
    interfaces = select_interfaces(nodes, body.get("interfaces", {}), {}, where,
                                   node_sets=node_set_indices(deck, labels))
    return FEBody(name=name, order=order, nodes=nodes, cells=cells.astype(np.int64),
                  cell_regions=np.zeros(len(cells), dtype=np.int32), regions={REGION: 0}, materials={},
                  M_s=M_s, K=K.tocsr(), interfaces=interfaces, volume=tet_volume(nodes, cells), cad_volume=None,
                  quality={}, input_hash=body_input_hash(scene, body), timings=dict(progress.times))
