"""Gaits as data: boundary instants, sub-phases with each foot's contact, footholds, support polygons.

A phase is a time interval with a contact state per foot (TOWR-style), the *anchor* (the flat foot
that fixes the floating base) and its support polygon: the convex hull of the contact points,
shrunk by the ZMP margin, as half-planes ``A @ zmp <= b``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from unigait.errors import ParameterError
from unigait.gait.params import CyclicParams
from unigait.robot import Robot


class Contact(str, Enum):
    NONE = "none"
    FLAT = "flat"
    HEEL = "heel"
    TOE = "toe"


@dataclass(frozen=True)
class Foothold:
    """A flat sole on the ground: centre (x, y) [m] and heading yaw [rad]."""

    side: str
    x: float
    y: float
    yaw: float = 0.0

    def rotation(self) -> np.ndarray:
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def to_world(self, points_sole: np.ndarray) -> np.ndarray:
        """(k, 3) points in the sole frame of this foothold -> world [m]."""
        return np.array([self.x, self.y, 0.0]) + np.asarray(points_sole) @ self.rotation().T

    def to_dict(self) -> dict:
        return {"side": self.side, "x": self.x, "y": self.y, "yaw": self.yaw}


@dataclass(frozen=True)
class Polygon:
    """Convex support polygon: vertices (k, 2) counter-clockwise [m]; half-planes A (k, 2), b (k,)."""

    vertices: np.ndarray
    A: np.ndarray
    b: np.ndarray

    def margin(self, point: np.ndarray) -> float:
        """Signed distance [m] of ``point`` (2,) inside the polygon (negative: outside)."""
        return float(np.min(self.b - self.A @ point))

    def contains(self, other: "Polygon", tol: float = 1e-9) -> bool:
        """True where every vertex of ``other`` lies inside this polygon (to ``tol`` [m])."""
        return bool(np.all(other.vertices @ self.A.T <= self.b + tol))

    def to_dict(self) -> dict:
        return {"vertices": self.vertices.tolist(), "A": self.A.tolist(), "b": self.b.tolist()}


#: Polygons made, by their points and margin (``support_polygon``): a re-plan's schedule has its
#: first plan's footholds (1.7 of the cyclic schedule's 2.2 ms)
_POLYGONS: dict[tuple, Polygon] = {}


def support_polygon(points: np.ndarray, margin: float) -> Polygon:
    """Convex hull of ground points (k, 2), each edge moved inward by ``margin`` [m]; made once
    for the same points and margin (its arrays read-only)."""
    points = np.asarray(points, dtype=float)
    key = (points.shape, points.tobytes(), float(margin))
    hit = _POLYGONS.get(key)
    if hit is None:
        hit = _support_polygon(points, margin)
        for a in (hit.vertices, hit.A, hit.b):
            a.setflags(write=False)
        if len(_POLYGONS) >= 1024:  # a long session of many footholds: start again
            _POLYGONS.clear()
        _POLYGONS[key] = hit
    return hit


def _support_polygon(points: np.ndarray, margin: float) -> Polygon:
    # qhull, here and not at the top: scipy.spatial takes 0.13-0.3 s to import.  Its vertices'
    # order (counter-clockwise from a vertex of qhull's choosing) orders the ZMP rows, and so the
    # solver's rounding: a monotone chain from the least x, y or greatest x or y took 323 to 330
    # iterations over nine gaits against its 325, and 404 against 359 over the warm re-plans of
    # ``benchmarks/solve.py --warm-grid`` (the dynamic walk's start gait 55 instead of 14)
    from scipy.spatial import ConvexHull

    v = points[ConvexHull(points).vertices]  # counter-clockwise
    edges = np.roll(v, -1, axis=0) - v
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    b = np.einsum("ij,ij->i", normals, v) - margin
    verts = []
    k = len(v)
    for i in range(k):
        A2 = np.stack([normals[i - 1], normals[i]])
        verts.append(np.linalg.solve(A2, np.array([b[i - 1], b[i]])))
    verts = np.array(verts)
    # each corner of the shrunk polygon must lie inside every other edge: a margin wider than the
    # polygon turns it inside out, and its corners then break the opposite edges
    if margin > 0 and (np.any(normals @ verts.T > b[:, None] + 1e-12) or _area(verts) <= 0):
        raise ParameterError(f"zmp_margin = {margin} m leaves no support polygon")
    return Polygon(verts, normals, b)


def _area(v: np.ndarray) -> float:
    """Signed area [m^2] of the polygon of vertices v (k, 2), positive counter-clockwise."""
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


@dataclass(frozen=True)
class Phase:
    name: str
    t0: float
    t1: float
    contact: dict[str, Contact]
    anchor: str
    footholds: dict[str, Foothold]
    polygon: Polygon

    @property
    def duration(self) -> float:
        return self.t1 - self.t0

    @property
    def kind(self) -> str:
        """The sub-phase type (``ssp_rise``, ``ds_heel``, ...): the name after its step prefix."""
        return self.name.rsplit(".", 1)[-1]

    def in_contact(self) -> list[str]:
        return [s for s, c in self.contact.items() if c is not Contact.NONE]

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "t0": self.t0,
            "t1": self.t1,
            "contact": {s: c.value for s, c in self.contact.items()},
            "anchor": self.anchor,
            "support_polygon": self.polygon.to_dict(),
        }


@dataclass(frozen=True)
class Schedule:
    """Events (name -> time [s]) in order, phases between them, footholds."""

    events: dict[str, float]
    phases: tuple[Phase, ...]
    footholds: tuple[Foothold, ...]
    stance: str
    swing: str
    extra: dict = field(default_factory=dict)

    @property
    def t0(self) -> float:
        return self.phases[0].t0

    @property
    def t1(self) -> float:
        return self.phases[-1].t1

    def phase_at(self, t: float) -> Phase:
        for ph in self.phases:
            if t < ph.t1:
                return ph
        return self.phases[-1]

    def to_dict(self) -> dict:
        return {
            "events": self.events,
            "phases": [p.to_dict() for p in self.phases],
            "footholds": [f.to_dict() for f in self.footholds],
            "stance": self.stance,
            "swing": self.swing,
            **self.extra,
        }


def contact_points(robot: Robot, foothold: Foothold, contact: Contact) -> np.ndarray:
    """Ground contact points (k, 2) of a foot at ``foothold`` in contact state ``contact``."""
    sole = robot.legs[foothold.side].sole
    c = sole.corners_local()  # heel_right, toe_right, toe_left, heel_left
    pick = {Contact.FLAT: [0, 1, 2, 3], Contact.HEEL: [0, 3], Contact.TOE: [1, 2]}[contact]
    return foothold.to_world(c[pick])[:, :2]


def cyclic_schedule(robot: Robot, p: CyclicParams, *, stance: str = "left") -> Schedule:
    """The six boundary instants of one cyclic step (paper Sect. 2.1) and its five sub-phases.

    The stance foot stands flat at x = 0; the swing foot starts on its toe one step behind and ends
    flat one step ahead: footholds x = -L, 0, +L, lateral +-foot_distance/2."""
    swing = "right" if stance == "left" else "left"
    T = p.period
    t_ssp = (1.0 - p.double_support) * T
    t_dsp = p.double_support * T
    ev = {
        "toe_off": 0.0,
        "swing_apex": p.apex_timing * t_ssp,
        "heel_strike": t_ssp,
        "front_flat": t_ssp + p.ds_heel * t_dsp,
        "rear_heel_off": t_ssp + (p.ds_heel + p.ds_flat) * t_dsp,
        "end": T,
    }
    side_y = {stance: 1.0, swing: -1.0} if stance == "left" else {stance: -1.0, swing: 1.0}
    half = p.foot_distance / 2
    stance_fh = Foothold(stance, 0.0, side_y[stance] * half)
    rear_fh = Foothold(swing, -p.step_length, side_y[swing] * half)
    front_fh = Foothold(swing, p.step_length, side_y[swing] * half)
    N, F, H, O = Contact.NONE, Contact.FLAT, Contact.HEEL, Contact.TOE
    spec = [
        ("ssp_rise", "toe_off", "swing_apex", {stance: F, swing: N}, stance),
        ("ssp_fall", "swing_apex", "heel_strike", {stance: F, swing: N}, stance),
        ("ds_heel", "heel_strike", "front_flat", {stance: F, swing: H}, stance),
        ("ds_flat", "front_flat", "rear_heel_off", {stance: F, swing: F}, stance),
        ("ds_toe", "rear_heel_off", "end", {stance: O, swing: F}, swing),
    ]
    phases = []
    for name, a, b, contact, anchor in spec:
        holds = {stance: stance_fh, swing: front_fh if contact[swing] is not N else rear_fh}
        pts = np.concatenate([contact_points(robot, holds[s], c) for s, c in contact.items() if c is not N])
        phases.append(Phase(name, ev[a], ev[b], contact, anchor, holds, support_polygon(pts, p.zmp_margin)))
    return Schedule(ev, tuple(phases), (rear_fh, stance_fh, front_fh), stance, swing)
