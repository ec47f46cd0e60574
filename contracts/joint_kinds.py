"""The joint kinds a scene can name, one row each: the scene schema, the reference checks, the
row counts and the kernels (multibody/kernels/joints.py) all read this table.

A joint holds two markers together by scalar conditions (multibody/joints.py): the points
coincide, or with `slides` stay on the first marker's axis (the rows across it); in 3-D,
`pairs` perpendicularities of the markers' triads (a, b, c), the first `pairs` of a1⟂b2,
a1⟂c2, b1⟂c2; in a planar scene, with `planar_angle` the relative angle is held. A drive
prescribes the relative angle about the axis of a `drivable` kind.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class JointKind:
    slides: bool                  # the second point slides along the first marker's axis
    pairs: int                    # 3-D perpendicularities of the triads
    planar_angle: bool | None     # planar scenes: the relative angle is held; None: 3-D only
    drivable: bool = False        # a drive may prescribe its angle about the axis
    axis2: bool = False           # needs a second axis: b of the triads, perpendicular to `axis`


KINDS = {
    "spherical": JointKind(slides=False, pairs=0, planar_angle=None),
    "revolute": JointKind(slides=False, pairs=2, planar_angle=False, drivable=True),
    # Cardan joint: the points coincide and the cross keeps the first body's axis a1 (`axis`)
    # perpendicular to the second's b2 (`axis2`); Shabana, Dynamics of Multibody Systems, 3.4
    "universal": JointKind(slides=False, pairs=1, planar_angle=None, axis2=True),
    "prismatic": JointKind(slides=True, pairs=3, planar_angle=True),
    "fixed": JointKind(slides=False, pairs=3, planar_angle=True),
}
PLANAR = tuple(name for name, k in KINDS.items() if k.planar_angle is not None)
SCENE_TYPES = tuple(KINDS) + tuple(f"planar-{name}" for name in PLANAR if name != "fixed")


def conditions(kind: str, planar: bool) -> int:
    """The kernels' count of orientation conditions: 3-D perpendicular pairs, planar 0/1 angle row."""
    k = KINDS[kind]
    return int(k.planar_angle) if planar else k.pairs


def rows(kind: str, planar: bool, driven: bool) -> int:
    """Constraint rows of a joint of this kind (a drive adds one, or makes the planar angle row)."""
    k = KINDS[kind]
    if planar:
        return (1 if k.slides else 2) + (1 if k.planar_angle or driven else 0)
    return (2 if k.slides else 3) + k.pairs + (1 if driven else 0)
