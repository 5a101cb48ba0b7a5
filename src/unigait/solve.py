"""Solve a built NLP with IPOPT (exact derivatives through CasADi).

A solve that does not converge raises ``SolveError`` carrying IPOPT's status and the worst violated
constraints by name, time and phase; nothing unconverged is returned as if it were a plan.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from unigait.errors import UnigaitError
from unigait.problem.nlp import NLP

#: Feasibility accepted for a converged solve (constraint rows, their own units).
FEAS_TOL = 1e-6

#: IPOPT's defaults here.  ``tol`` 1e-4 and ``constr_viol_tol`` 1e-6 (were 1e-6 and 1e-8): every
#: plan still passes the independent verifier, whose tightest tolerances on solved rows are 1e-4 m
#: (ZMP, centre of pressure) and 1e-6 rad (periodicity, a linear row IPOPT meets exactly), and
#: the costs agree to 1e-6 relative.  Dynamic preset 26 -> 24 iterations (static 41 either way),
#: the kick 61 -> 59, the paper walk's start gait 69 -> 58 in the +10 % speed re-plan; wall times
#: moved within the machine's noise (``benchmarks/solve.py``)
DEFAULT_IPOPT = {
    "tol": 1e-4,
    "constr_viol_tol": 1e-6,
    "acceptable_tol": 1e-4,
    "acceptable_constr_viol_tol": 1e-6,
    "max_iter": 1000,
    "mu_strategy": "adaptive",
    # unigait's KKT solver (``unigait.linsol``): the slacks and inequality rows eliminated before the
    # factorisation; the dynamic preset 1.12 -> 0.74 s, the paper walk's start gait 12.0 -> 3.6 s
    # against MUMPS, to the same optima
    "linear_solver": "condensed",
}


#: MUMPS with the AMD ordering and without its maximum-matching permutation (IPOPT options): about
#: half the factorisation flops on the cyclic step's KKT matrix (5e7 against 1.1e8, largest front
#: 258 against 356); the start and stop gaits' linear solves 17.0 -> 9.4 s and 5.3 -> 2.9 s (paper
#: walk, 92 -> 95 and 44 -> 44 iterations, same optima).  Not the default: the kick then takes 74
#: iterations instead of 61 and longer (17.3 s against 16.0 s).
MUMPS_AMD = {"mumps_permuting_scaling": 0, "mumps_pivot_order": 0}


class SolveError(UnigaitError):
    def __init__(self, status: str, worst: list[dict], iterations: int):
        self.status, self.worst, self.iterations = status, worst, iterations
        lines = [f"the solver did not converge: {status} after {iterations} iterations; worst violations:"]
        for w in worst[:5]:
            lines.append(f"  {w['name']:<28s} {w['phase']:<10s} t = {w['t']:.3f} s  "
                         f"violated by {w['violation']:.3g} {w['unit']}")
        super().__init__("\n".join(lines))

    def __reduce__(self):  # pickled by its fields (a solve in a child process raises it in the parent)
        return (SolveError, (self.status, self.worst, self.iterations))


@dataclass
class SolveResult:
    x: np.ndarray
    status: str
    iterations: int
    wall_time: float
    objective: float
    max_violation: float
    stats: dict = field(default_factory=dict)
    lam_g: np.ndarray | None = None  # IPOPT's constraint multipliers (ng,), for a warm start


def make_solver(nlp: NLP, ipopt_options: dict, *, oracle: bool = True, compiled: bool = True,
                hessian_every: int = 1) -> ca.Function:
    """The IPOPT solver of ``nlp``.  oracle (lifted NLPs only): exact derivatives from the
    structured oracle (``unigait.oracle``; compiled core functions unless ``compiled`` is False);
    else CasADi derives the whole NLP, expanded to one SX graph.  ``ipopt_options`` are IPOPT's own
    (unigait's ``linear_solver`` "condensed" already resolved: ``unigait.linsol.ipopt_options``).
    hessian_every > 1 (oracle only): the Lagrangian's Hessian evaluated once every that many
    iterations and the last one reused in between (``unigait.oracle.LaggedHessian``, the solver's
    ``lagged``; ``_solve_once`` restarts it for each solve)."""
    if oracle and has_oracle(nlp):
        orc = oracle_of(nlp, compiled=compiled)
        # kept with the oracle, by its options: a re-plan on the same NLP (``GaitProblem.with_params``)
        # solves with the same solver instead of setting up another (1.4 ms of the dynamic re-plan)
        key = (*sorted((k, repr(v)) for k, v in ipopt_options.items()), ("hessian_every", hessian_every))
        solvers = orc.solvers
        if key not in solvers:
            derivs = orc.nlpsol_options(hessian_every)
            lagged = derivs["hess_lag"] if hessian_every > 1 else None
            solver = ca.nlpsol("unigait", "ipopt", orc.nlpsol_input(),
                               {"ipopt": ipopt_options, "print_time": False, **derivs})
            solver.oracle = orc  # its Python callbacks (unigait.assembly) live as long as the solver
            solver.lagged = lagged
            solvers[key] = solver
        return solvers[key]
    # expand: the MX graph (mapped per-node functions) becomes one SX graph; its exact Hessian is
    # then ~4x faster to evaluate than the MX one (measured on the cyclic presets)
    return ca.nlpsol("unigait", "ipopt", {"x": nlp.x, "f": nlp.f, "g": nlp.g},
                     {"ipopt": ipopt_options, "print_time": False, "expand": True})


def has_oracle(nlp: NLP) -> bool:
    """Can ``nlp`` have a structured oracle (``oracle_of``): is it lifted, with core evaluations?"""
    return nlp.lifting is not None and bool(nlp.lifting.groups)


def oracle_of(nlp: NLP, *, compiled: bool = True):
    """The structured oracle (``unigait.oracle.Oracle``) of a lifted ``nlp``'s rows and cost,
    built once and kept on ``nlp`` while its rows stay the same (bounds may change: the oracle
    does not use them).  Building it is most of a solver's set-up (the paper walk's start gait:
    1.1 of 1.2 s), so a problem can be prepared before its bounds are known and solved later;
    a solve repeated on the same rows (a warm start given up, another linear solver) reuses it."""
    from unigait.oracle import Oracle, RowsView

    if nlp.view_of is not None:  # NLP.rows(keep, view=True): its parent's oracle, the rows selected
        key = ("view oracle", compiled)
        if key not in nlp.shared:
            parent, keep = nlp.view_of
            nlp.shared[key] = RowsView(oracle_of(parent, compiled=compiled), keep)
        return nlp.shared[key]
    rows = [b.expr for b in nlp.blocks] + [nlp.f_lifted]
    cache = nlp.shared.setdefault("oracles", {})
    hit = cache.get(compiled)
    if hit is None or len(hit[0]) != len(rows) or any(a is not b for a, b in zip(hit[0], rows)):
        hit = cache[compiled] = (rows, Oracle(nlp, compiled=compiled))
    return hit[1]


#: The worst rows a SolveError carries (and its message shows five of).
WORST = 20

#: Rounds of a screened solve (``solve``): each one adds the left-out rows the last one violated.
SCREEN_ROUNDS = 4
#: A left-out row is taken in when its violation exceeds this [its own unit] (IPOPT's constr_viol_tol).
SCREEN_TOL = 1e-8


def screened_rows(nlp: NLP, names: tuple[str, ...]) -> np.ndarray:
    """Mask (ng,) of the inequality rows named in ``names`` (kept by the NLP's rows for the next
    solve: ``NLP.per_rows``)."""
    named = nlp.per_rows(("screened", tuple(names)), lambda: np.array([n in names for n in nlp.names], dtype=bool))
    return named & ~(nlp.lbg == nlp.ubg)


def solve(nlp: NLP, x0: np.ndarray, *, verbose: bool = True, ipopt: dict | None = None,
          oracle: bool = True, lam_g0: np.ndarray | None = None, screen: tuple[str, ...] = (),
          warm_screen: bool = False, warm_hessian_every: int = 1) -> SolveResult:
    """Run IPOPT from x0 (nx,).  verbose: IPOPT's iteration table (iter, objective, inf_pr, ...)
    live.  oracle: derivatives from ``unigait.oracle`` (False: CasADi on the expanded NLP, slow to
    set up); ``stats["t_setup"]`` is the set-up wall time [s].  lam_g0 (ng,): constraint
    multipliers of a previous solve of the same rows: IPOPT warm-starts from (x0, lam_g0) with
    ``unigait.warm.WARM_IPOPT`` (and ``WARM_INFEASIBLE_IPOPT`` where x0 violates a row,
    ``stats["warm_guess_violation"]``; ``ipopt`` still overrides), for at most ``unigait.warm.WARM_MAX_ITER``
    iterations; past them (or where it fails) from x0 alone (``stats["warm_fallback"]``).

    screen: names of inequality rows left out of the first solve (constraint screening).  At its
    solution every row is evaluated; the left-out rows it violates are taken in and the solve is
    repeated from there, until none is violated (at most ``SCREEN_ROUNDS`` rounds, then all rows;
    after a screened round that fails, one of every row from the same start).
    A KKT point of the screened problem that satisfies the left-out rows is one of the whole
    problem, with zero multipliers on them: the result is for the whole NLP (its rows, violations
    and multipliers).  warm_screen (with lam_g0): the first solve leaves out the rows far from
    their bounds at x0 as well (``far_rows``: two-sided and one-sided), screened as those named;
    their oracle is a view of the named rows' (``NLP.rows(..., view=True)``); a named row it breaks
    brings its whole kind into that oracle, the kind's other rows left out through the view.
    ``stats["screen"]``: rows left out at the end (those through the view among them) and the
    rounds taken.  warm_hessian_every (with
    lam_g0, oracle): a warm start's IPOPT evaluates the Lagrangian's Hessian once every that
    many iterations and reuses the last one in between (``unigait.oracle.LaggedHessian``);
    ``stats["n_hessian_evaluations"]``."""
    lam_g0 = None if lam_g0 is None else np.asarray(lam_g0, dtype=float).ravel()
    if lam_g0 is not None and lam_g0.shape != (len(nlp.lbg),):
        raise ValueError(f"lam_g0 has {lam_g0.size} rows; the NLP has {len(nlp.lbg)}")
    ng = len(nlp.lbg)
    named = screened_rows(nlp, tuple(screen)) if screen else np.zeros(ng, dtype=bool)

    made = {}

    def named_out() -> NLP:  # the NLP without the named rows still left out (its oracle their own)
        key = named.tobytes()
        if key not in made:  # (once per set of named rows: 0.3 ms each)
            made.clear()
            made[key] = nlp.rows(~named) if named.any() else nlp
        return made[key]

    far, v0, t_far = np.zeros(ng, dtype=bool), None, 0.0
    if lam_g0 is not None and warm_screen:  # a warm start: the rows far from their bounds out too
        t_far = time.perf_counter()
        x0 = np.asarray(x0, dtype=float)
        g0 = oracle_of(named_out()).rows_of(nlp, x0, nlp.p_value) if oracle and has_oracle(nlp) else nlp.rows_at(x0)
        far = far_rows(nlp, g0) & ~named
        if (named | far).all():  # (a problem of inequality rows alone, all far: nothing to gain)
            far[:] = False
        v0 = float(nlp.row_violation(g0)[~(named | far)].max(initial=0.0))
        t_far = time.perf_counter() - t_far
        if verbose and far.any():
            from unigait.warm import WARM_SCREEN_SLACK, WARM_SCREEN_SPREAD

            print(f"warm start: {int(far.sum())} rows far from their bounds at the guess (two-sided rows "
                  f"{WARM_SCREEN_SLACK:g} of their width inside, one-sided {WARM_SCREEN_SPREAD:g} of their kind's "
                  "spread) left out of the first solve (checked at its solution)", flush=True)
    if not (named | far).any():
        return _solve_rows(nlp, x0, verbose=verbose, ipopt=ipopt, oracle=oracle, lam_g0=lam_g0, v0=v0,
                           hessian_every=warm_hessian_every)
    x, lam, total, failed = np.asarray(x0, dtype=float), lam_g0, None, 0
    for k in range(SCREEN_ROUNDS + 1):
        if k == SCREEN_ROUNDS:
            named[:] = far[:] = False  # the last round: every row
        out = named | far
        base = named_out()
        sub = base.rows(~far[~named], view=True) if far.any() else base
        try:
            res = _solve_rows(sub, x, verbose=verbose, ipopt=ipopt, oracle=oracle,
                              lam_g0=None if lam is None else lam[~out], v0=v0 if k == 0 else None,
                              hessian_every=warm_hessian_every if lam_g0 is not None else 1)
        except SolveError as exc:
            if not out.any():
                raise
            failed += exc.iterations
            if verbose:
                print(f"screening: the screened solve failed ({exc.status}); solving with every row", flush=True)
            named[:] = far[:] = False
            continue
        total = res if total is None else _add_round(total, res)
        x = res.x
        lam = np.zeros(ng)
        lam[~out] = res.lam_g
        g = oracle_of(sub).rows_of(nlp, x, nlp.p_value) if oracle and has_oracle(nlp) else nlp.rows_at(x)
        viol = nlp.row_violation(g)
        late = out & (viol > SCREEN_TOL)
        if not late.any():
            break
        if verbose:
            kinds = ", ".join(f"{n} {c}" for n, c in zip(*np.unique(np.array(nlp.names)[late], return_counts=True)))
            w = nlp.violations(np.where(late, g, np.clip(g, nlp.lbg, nlp.ubg)), limit=1)[0]  # of the late rows
            print(f"screening: {int(late.sum())} left-out rows violated ({kinds}; worst {w['name']} by "
                  f"{w['violation']:.3g} {w['unit']}); solving again with them", flush=True)
        if lam_g0 is not None and warm_screen and (late & named).any():
            # a warm start takes named rows into its rows' oracle a kind at a time, the kind's
            # rows not broken left out through the view as the far ones are (IPOPT's rows the
            # same): one oracle per set of kinds, kept on the NLP for the next re-plan, where one
            # per set of broken rows took 0.2-0.4 s to build at each re-plan that broke others
            # (nine re-plans from one dynamic plan at 0.5 m/s, to 0.45-0.58 m/s: 1.66-1.93 ->
            # 1.30 s in all; 2-5 % more per iteration in the rounds after)
            kind = row_kinds(nlp)
            whole = named & np.isin(kind, np.unique(kind[late & named]))
            named &= ~whole
            far |= whole
        named &= ~late
        far &= ~late
    worst = nlp.violations(g, limit=WORST)
    stats = {**total.stats, "screen": {"rows_left_out": int(out.sum()), "far_rows_left_out": int(far.sum()),
                                       "rounds": k + 1, "failed_round_iterations": failed}}
    stats["t_setup"] = stats.get("t_setup", 0.0) + t_far
    return SolveResult(x, res.status, total.iterations + failed, total.wall_time, res.objective,
                       worst[0]["violation"] if worst else 0.0, stats, lam)


def far_rows(nlp: NLP, g: np.ndarray) -> np.ndarray:
    """Mask (ng,) of the inequality rows far from their bounds at the rows g (ng,): the rows a warm
    start leaves out of its first solve (``solve``).  A two-sided row (finite lb < ub) is far at
    least ``unigait.warm.WARM_SCREEN_SLACK`` of its width (ub - lb) inside both bounds; a
    one-sided row at least ``unigait.warm.WARM_SCREEN_SPREAD`` of its kind's spread at g (the
    largest less the smallest value of the one-sided rows of its name) inside its bound.  A
    row that g breaks is never far, nor is a kind of one-sided rows without spread (one row)."""
    from unigait.warm import WARM_SCREEN_SLACK, WARM_SCREEN_SPREAD

    lb, ub = nlp.lbg, nlp.ubg
    width = ub - lb
    two = (width > 0) & np.isfinite(width)
    with np.errstate(invalid="ignore"):
        far = two & (np.minimum(g - lb, ub - g) >= WARM_SCREEN_SLACK * np.where(two, width, np.inf))
    one = np.isfinite(lb) ^ np.isfinite(ub)
    if one.any():
        kind = row_kinds(nlp)[one]
        v = np.asarray(g, dtype=float)[one]
        hi, lo = np.full(kind.max() + 1, -np.inf), np.full(kind.max() + 1, np.inf)
        np.maximum.at(hi, kind, v)
        np.minimum.at(lo, kind, v)
        spread = (hi - lo)[kind]
        inside = np.where(np.isfinite(lb[one]), v - lb[one], ub[one] - v)  # to the finite bound
        far[one] = (spread > 0) & (inside >= WARM_SCREEN_SPREAD * spread)
    return far


def row_kinds(nlp: NLP) -> np.ndarray:
    """Each row's kind (ng,): the index of its name among the NLP's row names (kept by the NLP's
    rows for the next call: ``NLP.per_rows``)."""
    return nlp.per_rows(("row kinds",), lambda: np.unique(np.array(nlp.names), return_inverse=True)[1].ravel())


def _add_round(a: SolveResult, b: SolveResult) -> SolveResult:
    """b's result with a's iterations, wall time and numeric timings added (screening rounds)."""
    stats = dict(b.stats)
    for key, v in a.stats.items():
        if key.startswith(("t_", "n_")) and isinstance(v, (int, float)) and key in stats:
            stats[key] = stats[key] + v
    return SolveResult(b.x, b.status, a.iterations + b.iterations, a.wall_time + b.wall_time, b.objective,
                       b.max_violation, stats, b.lam_g)


def row_violation(nlp: NLP, x: np.ndarray, *, oracle: bool = False) -> float:
    """The largest violation of a row of ``nlp`` (equality or inequality) at x (nx,) [the row's
    own unit]; 0 where every one holds.  oracle: the rows by the NLP's oracle (``oracle_of``,
    compiled cores: 3.9 -> 0.4 ms on the dynamic step), where it is lifted."""
    if oracle and has_oracle(nlp):
        g = oracle_of(nlp).rows(x, nlp.p_value)
    else:
        g = nlp.rows_at(x)
    return float(nlp.row_violation(g).max(initial=0.0))


def _solve_rows(nlp: NLP, x0: np.ndarray, *, verbose: bool, ipopt: dict | None, oracle: bool,
                lam_g0: np.ndarray | None, v0: float | None = None, hessian_every: int = 1) -> SolveResult:
    """One IPOPT solve of all of ``nlp``'s rows (see ``solve``).  With ``lam_g0``, a primal-dual
    warm start capped at ``WARM_MAX_ITER`` iterations, its Hessian evaluated once every
    ``hessian_every`` iterations (``make_solver``); where it fails or reaches the cap, the
    same x0 is solved again without the multipliers and with the Hessian at every iteration
    (``stats["warm_fallback"]``: what the primal-dual attempt did; its iterations and wall time
    are in the result's)."""
    from unigait.warm import WARM_INFEASIBLE_IPOPT, WARM_INFEASIBLE_TOL, WARM_IPOPT, WARM_MAX_ITER

    cold = {**DEFAULT_IPOPT, **(ipopt or {})}
    if lam_g0 is None:
        return _solve_once(nlp, x0, verbose=verbose, opts=cold, oracle=oracle)
    t_oracle = time.perf_counter()  # the row check below builds the oracle where it is new: set-up
    if v0 is None:  # (else the caller's: the largest violation of these rows at x0)
        v0 = row_violation(nlp, x0, oracle=oracle)
    t_oracle = time.perf_counter() - t_oracle
    opts = {**DEFAULT_IPOPT, **WARM_IPOPT, **(WARM_INFEASIBLE_IPOPT if v0 > WARM_INFEASIBLE_TOL else {}),
            **(ipopt or {})}
    opts["max_iter"] = min(int(opts["max_iter"]), WARM_MAX_ITER)
    if verbose and hessian_every > 1 and oracle and has_oracle(nlp):
        print(f"warm start: the Lagrangian's Hessian evaluated once every {hessian_every} iterations, "
              "the last one reused in between", flush=True)
    t0 = time.perf_counter()
    try:
        res = _solve_once(nlp, x0, verbose=verbose, opts=opts, oracle=oracle, lam_g0=lam_g0,
                          hessian_every=hessian_every)
        res.stats["warm_guess_violation"] = v0
        res.stats["t_setup"] += t_oracle
        return res
    except SolveError as exc:
        spent = time.perf_counter() - t0
        if verbose:
            print(f"warm start: {exc.status} after {exc.iterations} iterations with the previous multipliers; "
                  "solving again from the same guess without them", flush=True)
        res = _solve_once(nlp, x0, verbose=verbose, opts=cold, oracle=oracle)
        stats = {**res.stats, "warm_guess_violation": v0,
                 "warm_fallback": {"status": exc.status, "iterations": exc.iterations, "wall_time_s": spent},
                 "n_hessian_evaluations": res.stats["n_hessian_evaluations"]
                 + getattr(exc, "hessian_evaluations", exc.iterations)}
        return SolveResult(res.x, res.status, res.iterations + exc.iterations, res.wall_time + spent,
                           res.objective, res.max_violation, stats, res.lam_g)


def _solve_once(nlp: NLP, x0: np.ndarray, *, verbose: bool, opts: dict, oracle: bool,
                lam_g0: np.ndarray | None = None, hessian_every: int = 1) -> SolveResult:
    """IPOPT with the options ``opts`` from x0 (and the multipliers lam_g0); SolveError unless it
    converged to a feasible point.  hessian_every: ``make_solver``'s."""
    from unigait import linsol

    given = dict(opts)
    opts = linsol.ipopt_options(given, n_inequalities=int((nlp.lbg != nlp.ubg).sum()))
    kw = {} if lam_g0 is None else {"lam_g0": lam_g0}
    opts["print_level"] = 5 if verbose else 0
    opts["sb"] = "yes"
    t_setup = time.perf_counter()
    solver = make_solver(nlp, opts, oracle=oracle, hessian_every=hessian_every)
    t_setup = time.perf_counter() - t_setup
    lagged = getattr(solver, "lagged", None)
    if lagged is not None:
        lagged.restart()
        evaluated = lagged.evaluations
    condensed = opts.get("hsllib") if given.get("linear_solver") == linsol.NAME else None  # its library
    refused = linsol.refusals(condensed) if condensed else 0
    if condensed:  # its factorisation on both cores unless side-by-side solves have them
        from unigait.assembly.batch import threads

        linsol.set_threads(condensed, threads())
    if condensed and verbose:
        print("unigait: IPOPT's linear solver 'ma27' below is unigait's condensed KKT solver (unigait.linsol), "
              "loaded through IPOPT's HSL interface", flush=True)
    lbg, ubg = nlp.lbg, nlp.ubg
    t0 = time.perf_counter()
    if solver.size1_in(solver.index_in("p")):  # the oracle's NLP takes its parameters (the expanded one has them set)
        kw["p"] = nlp.p_value
    sol = solver(x0=x0, lbg=lbg, ubg=ubg, **kw)
    wall = time.perf_counter() - t0
    stats = solver.stats()
    x = np.array(sol["x"]).ravel()
    g = np.array(sol["g"]).ravel()
    worst = nlp.violations(g, limit=WORST)
    maxv = worst[0]["violation"] if worst else 0.0
    status = stats.get("return_status", "unknown")
    iters = int(stats.get("iter_count", -1))
    ok = status in ("Solve_Succeeded", "Solved_To_Acceptable_Level") and maxv <= FEAS_TOL * 100
    used = linsol.NAME if condensed else opts.get("linear_solver")
    if not ok and condensed and linsol.refusals(condensed) > refused:
        # a matrix the condensed solver refused (not of IPOPT's usual blocks): IPOPT's own solver
        warnings.warn(f"unigait's condensed KKT solver refused IPOPT's matrix ({status} after {iters} "
                      "iterations); solving again with MUMPS")
        res = _solve_once(nlp, x0, verbose=verbose, opts={**given, "linear_solver": "mumps"}, oracle=oracle,
                          lam_g0=lam_g0, hessian_every=hessian_every)
        res.stats["linear_solver_fallback"] = {"status": status, "iterations": iters, "wall_time_s": wall}
        return res
    hessians = (lagged.evaluations - evaluated) if lagged is not None else iters
    if not ok:
        err = SolveError(status, worst, iters)
        err.hessian_evaluations = hessians  # (for the result of the solve that follows: ``_solve_rows``)
        raise err
    return SolveResult(x, status, iters, wall, float(sol["f"]), maxv,
                       {"t_setup": t_setup, "warm_start": lam_g0 is not None, "linear_solver": used,
                        "n_hessian_evaluations": hessians,
                        **{k: v for k, v in stats.items() if isinstance(v, (int, float, str, bool))}},
                       np.array(sol["lam_g"]).ravel())
