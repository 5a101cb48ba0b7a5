"""Boundary constraints at single instants (paper Eqs. 1-6, 21-31), shared by every gait.

Each method adds named equality rows to the NLP at time ``t``, evaluated with the node and motion
functions of phase ``ph`` (the phase whose anchor places the base at that instant).  A gait's
problem calls the ones its events need: the cyclic step, start, stop and kick all use the same.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from unigait.gait.schedule import Contact, Phase
from unigait.problem import terms
from unigait.problem.nlp import NLP
from unigait.problem.transcription import Transcription


def state_row_names(what: str) -> tuple[str, str, str]:
    """Names of ``Boundary.state``'s rows of the angles, rates and accelerations."""
    return tuple(f"{what} ({k})" for k in ("angles", "rates", "accelerations"))


def set_state(nlp: NLP, what: str, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> None:
    """Set the values (n,) each [rad, rad/s, rad/s^2] of ``Boundary.state``'s rows ``what`` in
    ``nlp``, kept or dropped (``NLP.drop_dependent_linear_equalities``): one block of n rows each."""
    found = []
    for name, v in zip(state_row_names(what), (q, dq, ddq)):
        blocks = [b for b in nlp.blocks + nlp.dropped_blocks if b.name and b.name[0] == name]
        if len(blocks) != 1 or len(blocks[0].lb) != len(v):
            raise ValueError(f"{name!r}: expected one block of {len(v)} rows, found "
                             f"{[len(b.lb) for b in blocks]} (rows of it dropped?)")
        found.append((blocks[0], np.asarray(v, dtype=float)))
    for b, v in found:  # all checked first: nothing half set
        b.lb[:] = b.ub[:] = v


class Boundary:
    """Rows at instants of one transcription; node values are evaluated once per (t, phase)."""

    def __init__(self, nlp: NLP, tr: Transcription):
        self.nlp, self.tr, self.robot = nlp, tr, tr.robot
        self._cache: dict[tuple[float, int], tuple[dict, dict]] = {}

    def at(self, t: float, ph: Phase) -> tuple[dict, dict]:
        """(node outputs, motion outputs) at t in phase ph: name -> MX column."""
        i = self.tr.schedule.phases.index(ph)
        key = (float(t), i)
        if key not in self._cache:
            no = self.tr.evaluate_nodes(np.array([t]), [i])
            mo = self.tr.evaluate_nodes(np.array([t]), [i], motion=True)
            self._cache[key] = ({k: v[:, 0] for k, v in no.items()}, {k: v[:, 0] for k, v in mo.items()})
        return self._cache[key]

    def _eq(self, name: str, expr, t: float, ph: Phase, unit: str) -> None:
        self.nlp.equal(name, expr, t=t, phase=ph.name, unit=unit)

    # ------------------------------------------------------------------ feet
    def apex(self, side: str, t: float, ph: Phase, height: float) -> None:
        """Eq. 2: the swing ankle at ``height`` [m] above the ground with zero vertical velocity."""
        _, mo = self.at(t, ph)
        # the height in the row's value, not its expression: a re-plan of another step height
        # solves the same NLP (``GaitProblem.with_params``)
        self.nlp.equal("apex height", mo[f"ankle_p_{side}"][2], height, t=t, phase=ph.name, unit="m")
        self._eq("apex vertical velocity", mo[f"ankle_v_{side}"][2], t, ph, "m/s")

    def heel_strike(self, side: str, t: float, ph: Phase, angle: float) -> None:
        """Eq. 3: the sole pitched by -``angle`` [rad], its heel edge at rest."""
        no, mo = self.at(t, ph)
        R = terms.sole_R(no, side)
        self._eq("heel strike angle", -R[2, 0] + np.sin(angle), t, ph, "-")
        self._eq("heel strike at rest", terms.rolling_velocity(self.robot, mo[f"twist_{side}"], R, side, Contact.HEEL),
                 t, ph, "m/s")

    def toe_off(self, side: str, t: float, ph: Phase, angle: float) -> None:
        """Eq. 1: the sole pitched by ``angle`` [rad] on its toe edge, the edge at rest."""
        no, mo = self.at(t, ph)
        R = terms.sole_R(no, side)
        self._eq("toe-off angle", -R[2, 0] - np.sin(angle), t, ph, "-")
        self._eq("toe-off at rest", terms.rolling_velocity(self.robot, mo[f"twist_{side}"], R, side, Contact.TOE),
                 t, ph, "m/s")

    def at_rest(self, side: str, t: float, ph: Phase, who: str, *, coordinated: bool = False) -> None:
        """Eqs. 4-5: the sole at rest with zero acceleration (``who``: "front", "rear", "lifting"...).
        coordinated (see ``terms.contact_residual``): the sole is flat where the lateral
        coordination holds; its roll rate and roll acceleration (about the foothold's x axis),
        which the coordination's rates repeat exactly, are left out."""
        _, mo = self.at(t, ph)
        tw, dtw = mo[f"twist_{side}"], mo[f"dtwist_{side}"]
        if coordinated:  # angular rows about the foothold's y and z axes only
            yz = ca.DM(ph.footholds[side].rotation()[:, 1:].T)  # (2, 3)
            tw, dtw = (ca.vertcat(v[:3], ca.mtimes(yz, v[3:])) for v in (tw, dtw))
        self._eq(f"{who} foot at rest", tw, t, ph, "m/s")
        self._eq(f"{who} foot no acceleration", dtw, t, ph, "m/s^2")

    def flat(self, side: str, t: float, ph: Phase, who: str) -> None:
        """The sole's pitch is zero (its other flat-contact rows are the phase's contact rows)."""
        no, _ = self.at(t, ph)
        self._eq(f"{who} foot flat", terms.sole_R(no, side)[2, 0], t, ph, "-")

    def unloaded(self, phase: str, t: float, who: str, ph: Phase) -> None:
        """The wrench variable of ``phase`` is zero at t (the foot lands or leaves unloaded)."""
        i = self.tr.interval_index(phase)
        if i is None:
            raise ValueError(f"phase {phase} has no wrench variable")
        self.tr.unloaded.add((i, float(t)))  # the wrench grid leaves this instant out
        # only the interval's own components: on an edge the moment about the edge line is zero by
        # construction, and a row 0 == 0 would make the constraint Jacobian rank-deficient
        w = self.tr.wrench(i, t).T / self.tr.weight
        self._eq(f"{who} foot unloaded", w[self.tr.intervals[i].components], t, ph, "m g")

    def contact(self, side: str, t: float, ph: Phase, *, coordinated: bool = False) -> None:
        """The foot's contact of phase ``ph`` (flat, heel or toe) holds at t: used where the foot
        leaves the ground, an instant no node of the next phase covers (``coordinated``: see
        ``terms.contact_residual``)."""
        no, _ = self.at(t, ph)
        c = ph.contact[side]
        self._eq(f"contact {c.value}", terms.contact_residual(self.robot, no, side, c, ph.footholds[side],
                                                              coordinated=coordinated), t, ph, "m")

    # ------------------------------------------------------------------ joint state
    def state(self, t: float, ph: Phase, q: np.ndarray | None, dq: np.ndarray | None, ddq: np.ndarray | None,
              what: str) -> None:
        """Joint angles, rates and accelerations equal given values (Eqs. 21-24, 25, 31): rows
        ``state_row_names(what)``, the values in their bounds (None: NaN, to be set later by
        ``set_state``; the rows' expressions do not depend on the values)."""
        n = self.robot.n
        for name, v, d, unit in zip(state_row_names(what), (q, dq, ddq), range(3), ("rad", "rad/s", "rad/s^2")):
            value = np.full(n, np.nan) if v is None else np.asarray(v, dtype=float)
            # rates per reference second, divided by s^d in the rows (Block.time_power): the values real
            self.nlp.equal(name, self.tr.joints(t, d).T, value, t=t, phase=ph.name, unit=unit, time_power=d)
