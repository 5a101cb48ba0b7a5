"""Warm starts: re-plan after a parameter change from a previous plan directory.

The previous solution's joint and wrench splines are mapped onto the new problem phase by phase
(phases are matched by name; inside a phase time is scaled linearly, so a faster step starts from
the same motion played faster) and refitted on the new knots.  When the new NLP has exactly the
previous one's rows (same names in the same order, see :func:`structure_key`), IPOPT's constraint
multipliers from the previous solve are reused too and IPOPT starts from both (``WARM_IPOPT``).

    ws = WarmStart.from_dir("out/dynamic")
    x0, lam_g0 = ws.guess(problem)          # lam_g0 is None when the rows differ
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from unigait.errors import UnigaitError
from unigait.io import PlanFileError, read_plan
from unigait.spline import QuarticSpline, same_times, section_grid

#: IPOPT options of a primal-dual warm start (measured on the dynamic preset after a 10 % speed
#: change: 16-17 iterations against 43-48 cold; a primal-only start with the default barrier
#: parameter needs 18-26, and the monotone barrier strategy 30-34).
#: ``min_refinement_steps`` 0: IPOPT refines a search direction only where its residual ratio is
#: over ``residual_ratio_max`` (unigait.linsol's 1e-12) instead of at least once: on the ten
#: re-plans of ``benchmarks/solve.py --warm-grid`` 359 -> 353 iterations, none more, every plan
#: verified, the optima within 1e-7 relative (the static preset after +10 % speed 21 -> 19); not
#: for cold solves, where the cyclic grid (``--options``) took 471 iterations instead of 422.
#: ``watchdog_shortened_iter_trigger`` 2 (IPOPT's 10): near the optimum a warm start can be held
#: by the filter to steps of alpha ~ 1e-2 after 7 backtracks each, until the watchdog lets a full
#: step through (the static preset after +10 % speed on an AVX-512 machine: iterations 18-30 so,
#: 33 in all, 24 with this); on ``--warm-grid --options`` 383 -> 370 iterations (none more, every
#: plan verified; 3: 373, 1: 371; ``max_soc`` 8: 374).  On cold solves the cyclic grid took 427
#: iterations with it or without it.
#: ``quality_function_centrality`` "log": the mu oracle's quality function also weighs how far
#: the iterate is from the central path, which a warm start's slacks (pushed 1e-5 or 1e-2 off
#: their bounds) are not on: the static preset after +10 % speed 24 -> 16 iterations, the
#: dynamic one 14 either way; ``--warm-grid`` 370 -> 355 (five re-plans fewer, three more: the
#: paper walk's start gait after a step-height change 24 -> 35, the static preset re-planned
#: unchanged 2 -> 4); every plan verified.  Not for cold solves: the cyclic grid 427 -> 476 with
#: it in every solve; in warm starts only (a screened solve's later rounds are warm starts),
#: 427 -> 425.
WARM_IPOPT = {"warm_start_init_point": "yes", "mu_init": 1e-4, "warm_start_bound_push": 1e-5,
              "warm_start_mult_bound_push": 1e-5, "warm_start_slack_bound_push": 1e-5,
              "min_refinement_steps": 0, "watchdog_shortened_iter_trigger": 2,
              "quality_function_centrality": "log"}
#: What changes in ``WARM_IPOPT`` where the guess breaks a row (by more than
#: ``WARM_INFEASIBLE_TOL``, its own unit): a previous plan played 10 % faster breaks the joint
#: velocity limit it was at by up to 0.64 rad/s, one of another step height the apex-height row.
#: IPOPT starts the slack of a broken inequality on its bound, pushed in by this much: at 1e-5
#: the fraction-to-the-boundary rule cut the first steps to alpha ~ 1e-3 (dynamic preset: 7
#: iterations of almost no progress), and where only an equality was broken the old multipliers
#: held the inequalities' slacks as tight (the paper walk's cyclic step after a step-height
#: change: 47 iterations, 19 without the multipliers, 14 with this).  On the ten re-plans of
#: ``benchmarks/solve.py --warm-grid`` (presets and walks after speed, step-height and
#: step-length changes, and the same problems again): 514 -> 361 iterations in all, the same
#: optima, every plan verified, one case one iteration more; the dynamic walk after a step-length
#: change 144 -> 59.  Only where the guess breaks a row (so not for a problem re-planned as it
#: was): for every guess, 1e-2 made the static preset's re-plan of the same problem 7 iterations
#: instead of 2; 1e-1 was worse than 1e-2 on the walks.  A screening round after the first also
#: starts where left-out rows are broken (``unigait.solve``): on the GRID of
#: ``benchmarks/solve.py`` (three cases take two rounds) 440 iterations against 439.
WARM_INFEASIBLE_IPOPT = {"warm_start_slack_bound_push": 1e-2}
#: Violation of a row at the guess [its own unit] above which ``WARM_INFEASIBLE_IPOPT`` applies.
#: Not 1e-4: a walk re-planned unchanged re-solves its cyclic step to IPOPT's tolerance, which
#: moves the start and stop gaits' end states by 3.6e-4, and with the wider push the stop gait
#: then took 14 iterations instead of 7.  The changes of ``--warm-grid`` break rows by 5e-3 (a
#: step height, in m) to 0.64 (a speed, in rad/s).
WARM_INFEASIBLE_TOL = 1e-3
#: A warm start's first solve leaves out the two-sided inequality rows that are at least this
#: fraction of their width (ub - lb) inside both bounds at its guess (``unigait.solve.far_rows``):
#: rows that far from their bounds are not active at the new optimum, and each costs IPOPT about
#: 1.5 us per iteration.  If one of them is violated at the solution, it is taken in and the
#: solve repeated from there (constraint screening, ``unigait.solve.solve``).
WARM_SCREEN_SLACK = 0.1
#: ... and the one-sided inequality rows that are at least this fraction of their kind's spread
#: at the guess (the largest less the smallest value of the one-sided rows of one name) inside
#: their bound: on 24 guesses of each preset's re-plan after +10 % speed perturbed at rounding
#: level, interleaved (``benchmarks/solve.py``'s jitter), the dynamic re-plan left out 2923
#: rows instead of 2430 and took 127.6 -> 111.0 ms in all (17.00 -> 17.67 iterations of 7.31 ->
#: 5.62 ms), the static one 128.4 -> 104.2 ms (15.29 -> 15.04 iterations); every re-plan one
#: round.  0.03: 105.3 and 109.8 ms; 0.1 and 0.2 (16 guesses): the static re-plan 19.81 and
#: 20.31 iterations, and at 0.2 some dynamic ones took a second round (56 iterations)
WARM_SCREEN_SPREAD = 0.05
#: Iterations a primal-dual warm start may take before it is given up for a primal-only one from
#: the same guess (``unigait.solve``).  The previous multipliers can mislead: the dynamic walk's
#: stop gait after a step-length change (0.20 -> 0.18 m) took 355 iterations with them, 24
#: without them and 42 cold; after speed and step-height changes they save up to a third
#: (start gait 31 -> 23, 22 -> 17 iterations) and no warm start that converged took more than 33.
WARM_MAX_ITER = 60
#: Samples per section of the refit (a quartic per section: 13 samples determine it exactly).
FIT_SAMPLES = 12


class WarmStartError(UnigaitError):
    """A previous plan that cannot start this problem (another gait kind, a phase it lacks)."""


def structure_key(nlp) -> str:
    """Hash of the NLP's rows (name, equality or not) and size: equal keys mean the multipliers of
    one solve are meaningful, row by row, for the other.  Kept in ``nlp.shared`` by the blocks'
    name lists and the equality pattern, so re-plans on one NLP hash it once."""
    eqs = [b.lb == b.ub for b in nlp.blocks]
    memo = nlp.shared.setdefault("structure_keys", {})
    key = (nlp.x.shape[0], tuple(id(b.name) for b in nlp.blocks), np.concatenate(eqs).tobytes())
    if key not in memo:
        h = hashlib.sha256(f"{nlp.x.shape[0]}".encode())
        for b, eq in zip(nlp.blocks, eqs):
            h.update("\n".join(b.name).encode())
            h.update(eq.tobytes())
        memo[key] = (h.hexdigest()[:16], [b.name for b in nlp.blocks])  # the lists kept: their ids stay theirs
    return memo[key][0]


@dataclass
class WarmStart:
    """A previous solution: its kind, phases (name -> (t0, t1) [s]), joint spline, wrench splines
    per (phase, side), and (optionally) its multipliers with the structure key they belong to."""

    source: str
    kind: str
    phases: dict[str, tuple[float, float]]
    joints: tuple[QuarticSpline, np.ndarray]
    wrenches: dict[tuple[str, str], tuple[list[str], QuarticSpline, np.ndarray]]
    structure: str | None = None
    lam_g: np.ndarray | None = None

    @classmethod
    def from_dir(cls, directory: str | Path) -> WarmStart:
        """Read plan.json and solution.json of a plan directory of one problem (a cyclic step, a
        kick; PlanFileError names a bad file).  A walk's directory: ``pieces_from_dir``."""
        d = Path(directory)
        meta, sol = _read(d)
        if isinstance(sol, dict) and "pieces" in sol:
            raise WarmStartError(f"{d}: a {meta['gait'].get('kind')} plan of several pieces cannot "
                                 "warm-start one problem; use a cyclic or kick plan (a walk's plan "
                                 "warm-starts `plan walk`, `plan start` and `plan stop`)")
        return cls._from_solution(str(d), meta["gait"]["kind"], _phases(meta), sol, d / "solution.json")

    @classmethod
    def _from_solution(cls, source: str, kind: str, phases: dict[str, tuple[float, float]], sol: dict,
                       path: Path) -> WarmStart:
        try:
            joints = QuarticSpline.from_dict(sol["joints"])
            wrenches = {(w["phase"], w["side"]): (w["components"], *QuarticSpline.from_dict(w["spline"]))
                        for w in sol["wrenches"]}
            state = sol.get("solver_state") or {}
            lam = np.asarray(state["lam_g"], dtype=float) if "lam_g" in state else None
        except (KeyError, TypeError, ValueError) as exc:
            raise PlanFileError(f"{path}: not a unigait solution ({type(exc).__name__}: {exc})") from None
        return cls(source, kind, phases, joints, wrenches, state.get("structure"), lam)

    # ---------------------------------------------------------------- mapping
    def previous_time(self, schedule, t: np.ndarray) -> np.ndarray:
        """Times t [s] of the new schedule mapped into the previous plan, phase by phase."""
        out = np.empty(len(t))
        for i, x in enumerate(t):
            ph = schedule.phase_at(x)
            if ph.name not in self.phases:
                raise WarmStartError(f"{self.source}: has no phase {ph.name!r} (it has {sorted(self.phases)})")
            a, b = self.phases[ph.name]
            out[i] = a + (x - ph.t0) / ph.duration * (b - a)
        return out

    def _mapped(self, schedule, new: QuarticSpline, old: QuarticSpline, coeffs: np.ndarray) -> np.ndarray:
        """Coefficients (new.n_coeffs, dims) on ``new``'s knots of the previous spline ``old``
        (``coeffs``), mapped phase by phase (``previous_time``).  Where the new knots map onto the
        old ones (a schedule stretched in time: another speed), each section is the old one over
        the same normalised time, so its coefficients are the old ones; else a least-squares fit
        (2.4 ms of the dynamic step's guess, against 0.3 ms)."""
        if new.n_sections == old.n_sections and new.continuity == old.continuity:
            mapped = self.previous_time(schedule, new.knots)
            if same_times(mapped, old.knots, 1e-12 * old.duration):
                return np.array(coeffs, dtype=float)
        return fit_mapped(self, schedule, new, old, coeffs)

    def guess(self, problem) -> tuple[np.ndarray, np.ndarray | None]:
        """(x0 (nx,), lam_g0 (ng,) or None) for ``problem`` (same gait kind and robot)."""
        if getattr(problem, "kind", None) != self.kind:
            raise WarmStartError(f"{self.source}: is a {self.kind} plan; this problem is {problem.kind}")
        tr, s = problem.tr, problem.schedule
        spline, C = self.joints
        if C.shape[1] != tr.n:
            raise WarmStartError(f"{self.source}: has {C.shape[1]} joints; this robot has {tr.n}")

        parts = [self._mapped(s, tr.spline, spline, C)]
        names = ["fx", "fy", "fz", "mx", "my", "mz"]
        for iv, ws in zip(tr.intervals, tr.wsplines):
            key = (iv.phase, iv.side)
            if key not in self.wrenches:
                raise WarmStartError(f"{self.source}: has no wrench of the {iv.side} foot in {iv.phase}")
            comps, wspline, W = self.wrenches[key]
            want = [names[c] for c in iv.components]
            if comps != want:
                raise WarmStartError(f"{self.source}: the {iv.side} foot's wrench in {iv.phase} has components "
                                     f"{comps}, this problem's {want}")
            parts.append(self._mapped(s, ws, wspline, W))
        x0 = tr.pack(parts[0], parts[1:])
        lam = None
        if self.lam_g is not None and self.structure == structure_key(problem.nlp):
            lam = self.lam_g
        return x0, lam


def fit_mapped(ws: WarmStart, schedule, new: QuarticSpline, old: QuarticSpline, coeffs: np.ndarray) -> np.ndarray:
    """Least-squares coefficients on ``new``'s knots of ``old`` (``coeffs``) mapped into ``ws``'s
    time (``WarmStart.previous_time``), sampled ``FIT_SAMPLES`` times per section."""
    t = section_grid(new.knots, FIT_SAMPLES)
    return new.fit(t, old.evaluate(coeffs, ws.previous_time(schedule, t)))


#: The pieces of a walk's plan that were solved, by the name ``pieces_from_dir`` gives them, and
#: their problem kind.  The cyclic step is solved once and placed as every ``c<k>``: its first.
WALK_PIECES = {"start": ("start", "sequence"), "cyclic": ("c1", "cyclic"), "stop": ("stop", "sequence")}


def warm_record(stats: dict) -> dict:
    """What a warm-started solve did with the previous multipliers, for plan.json: used or not,
    the largest violation of a row at the guess (in that row's unit; above
    ``WARM_INFEASIBLE_TOL`` the slacks start ``WARM_INFEASIBLE_IPOPT`` inside their bounds), and
    what the primal-dual attempt did where it was given up (``unigait.solve``), and how many
    times IPOPT's Lagrangian Hessian was evaluated (``GaitProblem.warm_hessian_every``)."""
    out = {"multipliers": bool(stats.get("warm_start"))}
    if "warm_guess_violation" in stats:
        out["guess_violation"] = float(stats["warm_guess_violation"])
    if "warm_fallback" in stats:
        out["given_up"] = stats["warm_fallback"]
    if "n_hessian_evaluations" in stats:
        out["hessian_evaluations"] = int(stats["n_hessian_evaluations"])
    return out


def _phases(meta: dict, prefix: str = "", offset: float = 0.0) -> dict[str, tuple[float, float]]:
    """name -> (t0, t1) [s] of plan.json's phases named ``prefix<name>``, ``offset`` earlier."""
    return {p["name"][len(prefix):]: (float(p["t0"]) - offset, float(p["t1"]) - offset)
            for p in meta["phases"] if p["name"].startswith(prefix)}


def _read(d: Path) -> tuple[dict, dict]:
    """(plan.json, solution.json) of a plan directory."""
    meta = read_plan(d)
    path = d / "solution.json"
    try:
        sol = json.loads(path.read_text())
    except FileNotFoundError:
        raise PlanFileError(f"{path}: missing (a warm start needs the previous solution)") from None
    except json.JSONDecodeError as exc:
        raise PlanFileError(f"{path}: not a unigait solution (JSONDecodeError: {exc})") from None
    if not isinstance(sol, dict):
        raise PlanFileError(f"{path}: not a unigait solution (a JSON {type(sol).__name__})")
    return meta, sol


def pieces_from_dir(directory: str | Path) -> dict[str, WarmStart]:
    """The solved pieces of a walk's plan directory (``plan walk``, ``plan start`` or ``plan
    stop``), each a ``WarmStart`` in its own time: "start", "cyclic" and "stop", those present.
    Each piece's phases are the plan's phases named ``<piece>.<phase>``, shifted back by the
    piece's time offset.  A cyclic step's plan gives the "cyclic" piece alone."""
    d = Path(directory)
    meta, sol = _read(d)
    if "pieces" not in sol:
        kind = meta["gait"].get("kind")
        if kind != "cyclic":
            raise WarmStartError(f"{d}: a {kind} plan; a walk, start or stop gait warm-starts from a plan of "
                                 "`plan walk`, `plan start`, `plan stop` or `plan cyclic`")
        return {"cyclic": WarmStart._from_solution(str(d), kind, _phases(meta), sol, d / "solution.json")}
    pieces = {pc.get("name"): pc for pc in sol["pieces"] if isinstance(pc, dict)}
    out = {}
    for key, (name, kind) in WALK_PIECES.items():
        pc = pieces.get(name)
        if pc is None:
            continue
        try:
            off = float(pc["time_offset_s"])
        except (KeyError, TypeError, ValueError) as exc:
            raise PlanFileError(f"{d / 'solution.json'}: piece {name!r} has no time offset ({exc})") from None
        out[key] = WarmStart._from_solution(f"{d} ({name})", kind, _phases(meta, f"{name}.", off), pc,
                                            d / "solution.json")
    if not out:
        raise WarmStartError(f"{d}: has none of the pieces {[n for n, _ in WALK_PIECES.values()]}")
    return out
