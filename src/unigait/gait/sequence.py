"""Schedules of several steps (start, stop, the pieces of a whole walk; paper Sect. 6.1).

A sequence is an optional double-support ``shift`` from standing, then steps, each a single
support (``ssp_rise``, ``ssp_fall``) and the double support after its landing (``ds_heel`` when it
lands on the heel, ``ds_flat``, and ``ds_toe`` when the next step rolls off its toe).  Phase and
event names carry the step number (``s1.ssp_rise``, ``s2.touchdown``); ``Phase.kind`` is the part
after the dot, so every sub-phase is treated like its namesake in the cyclic step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from unigait.errors import ParameterError
from unigait.gait.params import CyclicParams
from unigait.gait.schedule import Contact, Foothold, Phase, Schedule, contact_points, support_polygon
from unigait.robot import Robot


@dataclass(frozen=True)
class StepSpec:
    """One step: the ``swing`` foot moves to x = ``target_x`` [m] (its lateral place unchanged).

    lift: "toe" (it rolls off its toe, so the double support before ends with a toe roll) or "flat";
    land: "heel" (heel strike, then heel roll) or "flat"; ssp, ds: durations [s] of its single
    support and of the double support after it; height: swing apex rise of the ankle [m]."""

    swing: str
    target_x: float
    lift: str
    land: str
    ssp: float
    ds: float
    height: float


def other(side: str) -> str:
    return "right" if side == "left" else "left"


def sequence_schedule(robot: Robot, p: CyclicParams, steps: list[StepSpec], feet: dict[str, Foothold], *,
                      shift: float = 0.0, t0: float = 0.0, then: str | None = None) -> Schedule:
    """Phases, events and footholds of ``steps`` from footholds ``feet`` (both flat at t0), after an
    optional double-support weight shift of ``shift`` [s].  The double-support shares (heel roll,
    flat, toe roll) are the cyclic parameters', renormalised over the sub-phases a step has.
    ``then``: how the step after the sequence lifts ("toe": the last double support ends with a
    toe roll), None if nothing follows."""
    if not steps:
        raise ParameterError("a step sequence needs at least one step")
    N, F, H, O = Contact.NONE, Contact.FLAT, Contact.HEEL, Contact.TOE
    holds = dict(feet)
    trail: list[Foothold] = [feet["left"], feet["right"]]
    phases: list[Phase] = []
    events: dict[str, float] = {"start": t0}
    t = t0

    def add(name: str, dur: float, contact: dict, anchor: str, hold: dict) -> None:
        nonlocal t
        pts = np.concatenate([contact_points(robot, hold[s], c) for s, c in contact.items() if c is not N])
        phases.append(Phase(name, t, t + dur, dict(contact), anchor, dict(hold), support_polygon(pts, p.zmp_margin)))
        t += dur

    first = steps[0]
    if shift > 0:
        contact = {s: F for s in ("left", "right")}
        if first.lift == "toe":
            raise ParameterError("a sequence that starts with a weight shift lifts its first foot flat (lift='flat')")
        add("shift", shift, contact, other(first.swing), holds)
    for k, st in enumerate(steps, start=1):
        sw, sp = st.swing, other(st.swing)
        if st.lift not in ("toe", "flat") or st.land not in ("heel", "flat"):
            raise ParameterError(f"step {k}: lift must be 'toe' or 'flat', land 'heel' or 'flat'")
        nxt = steps[k] if k < len(steps) else None
        if nxt is not None and nxt.swing != sp:
            raise ParameterError(f"steps {k} and {k + 1} swing the same foot ({sw}): feet must alternate")
        events[f"s{k}.lift"] = t
        rise = p.apex_timing * st.ssp
        air = {sp: F, sw: N}
        add(f"s{k}.ssp_rise", rise, air, sp, holds)
        events[f"s{k}.apex"] = t
        add(f"s{k}.ssp_fall", st.ssp - rise, air, sp, holds)
        events[f"s{k}.touchdown"] = t
        holds[sw] = Foothold(sw, st.target_x, feet[sw].y, feet[sw].yaw)
        trail.append(holds[sw])
        shares = {"ds_heel": p.ds_heel if st.land == "heel" else 0.0, "ds_flat": p.ds_flat,
                  "ds_toe": p.ds_toe if (nxt.lift if nxt is not None else then) == "toe" else 0.0}
        total = sum(shares.values())
        if st.land == "heel":
            add(f"s{k}.ds_heel", st.ds * shares["ds_heel"] / total, {sp: F, sw: H}, sp, holds)
            events[f"s{k}.front_flat"] = t
        add(f"s{k}.ds_flat", st.ds * shares["ds_flat"] / total, {sp: F, sw: F}, sp, holds)
        if shares["ds_toe"] > 0:
            events[f"s{k}.rear_heel_off"] = t
            add(f"s{k}.ds_toe", st.ds * shares["ds_toe"] / total, {sp: O, sw: F}, sw, holds)
    events["end"] = t
    uniq = {(f.side, f.x, f.y): f for f in trail}
    return Schedule(events, tuple(phases), tuple(uniq.values()), other(first.swing), first.swing)


def start_schedule(robot: Robot, p, *, first: str = "right") -> Schedule:
    """Standing at x = 0, a weight shift, the start step (``first`` foot travels ``start_step``,
    lifting flat) and the transition step (the other foot to start_step + step_length), ending at
    the cyclic step's toe-off with the other foot the stance foot (paper Fig. 7)."""
    T = p.period
    half = p.foot_distance / 2
    y = {"left": half, "right": -half}
    feet = {s: Foothold(s, 0.0, y[s]) for s in ("left", "right")}
    ssp, ds = (1 - p.double_support) * T, p.double_support * T
    steps = [StepSpec(first, p.start_step, "flat", "heel", ssp, ds, p.step_height),
             StepSpec(other(first), p.start_step + p.step_length, "toe", "heel", ssp, ds, p.step_height)]
    return sequence_schedule(robot, p, steps, feet, shift=p.shift_time, then="toe")


def stop_schedule(robot: Robot, p, *, stance: str, x: float) -> Schedule:
    """From the cyclic toe-off with ``stance`` flat at x and the other foot on its toe one
    step_length behind: the transition step (rear foot to x + stop_step) and the stop step (the
    other foot beside it, landing flat), then ``settle_time`` of double support to standing."""
    T = p.period
    half = p.foot_distance / 2
    y = {"left": half, "right": -half}
    rear = other(stance)
    feet = {stance: Foothold(stance, x, y[stance]), rear: Foothold(rear, x - p.step_length, y[rear])}
    ssp, ds = (1 - p.double_support) * T, p.double_support * T
    steps = [StepSpec(rear, x + p.stop_step, "toe", "heel", ssp, ds, p.step_height),
             StepSpec(stance, x + p.stop_step, "toe", "flat", ssp, p.settle_time, p.step_height)]
    return sequence_schedule(robot, p, steps, feet)
