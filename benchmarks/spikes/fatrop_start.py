"""Spike (not part of the planner): a walk's start or stop gait solved by fatrop, against IPOPT.

    timeout 300 .venv/bin/python benchmarks/spikes/fatrop_start.py paper-walk start fatrop [PRINT_LEVEL]
    .venv/bin/python benchmarks/spikes/fatrop_start.py paper-walk start ipopt-power     # same NLP, IPOPT
    .venv/bin/python benchmarks/spikes/fatrop_start.py paper-walk start ipopt-bspline   # the planner's NLP
    .venv/bin/python benchmarks/spikes/fatrop_start.py paper-walk start fatrop 0 time   # time the oracle only

fatrop needs an optimal-control structure: stages whose variables are states x_k and controls
u_k, gap rows x_{k+1} - F(x_k, u_k) = 0 (coefficient exactly 1 on x_{k+1}) and every other row
in one stage.  The power basis (each section's own coefficients) has it, with one stage per
section, once two sets of rows are written on the side of the knot where they end (the feet-swap
wrench junction, ``add_wrench_junctions_left``, and nodes at a phase's end, ``sided``): the same
NLP, since q, dq and ddq are continuous at a knot.  The script finds the stages from the
Jacobian's sparsity, reorders and scales the rows, and hands the compiled oracle's derivatives to
fatrop through ``nlpsol``'s ``cache`` option.

Measured (README, Benchmarks): on the paper walk's start gait fatrop's first search direction had
not finished after 90 s (BLASFEO dsyrk in its AugSystemSolver; 500 to 820 path rows per stage
against 60 to 90 variables), where IPOPT takes 48 iterations, 6.9 s (81 and 16.4 s on the power
basis), also with IPOPT's gradient-based scaling applied first.  A random OCP of the same shape
(``fatrop_toy.py``) is 10 times faster with fatrop than with IPOPT; what this problem has and the
toy has not are equality rows on a stage's states alone (the boundary events at knots, printed
with ``pure``), but with them left out (``drop-pure``: a different problem, for the diagnosis
only) the first search direction did not finish either, nor with the Hessian convexified
(``convexify=eigen-clip``).  ``drop=NAME,...`` leaves path rows out by name prefix (diagnosis):
with only the gap rows and the wrench rows fatrop iterates; the contact rows together with the
lateral coordination, or the boundary events at knots together, make it hang, each group alone
does not (``max_iter=3`` and ``timeout 45`` make such a bisection quick).  Why it hangs (gdb on
the running solve): ``AugSystemSolver<OcpType>::solve`` returns INDEFINITE on every call and
``IpSearchDirImpl::compute_search_dir`` retries without a limit, with ever larger Hessian
regularisation.  ``fopt=linsol_lu_fact_tol:1e-2`` (the rank tolerance of each stage's equality
elimination, 1e-5 by default) stops the loop, but fatrop then does not converge (289 iterations,
dual infeasibility 1e8); 1e-3 and 1e-8 still loop.  It monkeypatches unigait internals, so it may need
updating as they change.

    timeout 200 .venv/bin/python benchmarks/spikes/fatrop_start.py paper-walk start fatrop 0 time pure
    timeout 200 .venv/bin/python benchmarks/spikes/fatrop_start.py paper-walk start fatrop 0 rank

``rank`` emulates fatrop's stage-wise elimination of the equality rows at x0 and prints, per stage,
the singular values of their control columns between 1e-12 and 1e-2 (relative, rows of unit
norm): at 10 of the 28 stages (the weight shift's, and the last section of each double-support
sub-phase and of each swing) they run from about 7e-3 down to 1e-4 .. 1e-10 in a continuum, so no
rank tolerance separates dependent rows from independent ones.
"""
import sys, time, json, numpy as np, scipy.sparse as sp, casadi as ca
import unigait
from unigait.robot import load_robot
from unigait.gait.params import WalkParams, make_params
from unigait.problem.cyclic import CyclicProblem
from unigait.problem.sequence import JointState, SequenceProblem, standing_posture
from unigait.gait.sequence import start_schedule, stop_schedule
from unigait.gait.schedule import Foothold
from unigait.walk import state_at
from unigait.solution import Solution
from unigait.oracle import Oracle
import unigait.problem.terms as terms
import unigait.problem.base as base

def add_wrench_junctions_left(nlp, tr):
    for i, j in tr.junctions(same_side=False):
        t = tr.intervals[j].t0
        ph_i = tr.schedule.phases.index(next(p for p in tr.schedule.phases if p.name == tr.intervals[i].phase))
        orig = tr.joints
        tr.joints = lambda tt, d=0: ca.mtimes(ca.DM(ca.sparsify(ca.DM(tr.spline.basis(np.atleast_1d(tt), d, side="left")))), tr.C)
        try:
            out = tr.evaluate_nodes(np.array([t]), [ph_i])
        finally:
            tr.joints = orig
        sj = tr.intervals[j].side
        R = ca.reshape(out[f"sole_R_{sj}"][:, 0], 3, 3)
        yaw_e = tr.frame(j)
        Rz = ca.DM(Foothold(sj, 0.0, 0.0, float(yaw_e[0])).rotation())
        w = out[f"w_{sj}"][:, 0]
        f_loc = Rz.T @ w[:3]
        m_loc = Rz.T @ (w[3:] - ca.cross(R @ ca.DM(yaw_e[1:]), w[:3]))
        Wj = tr.wrench(j, t).T  # (6, 1) local frame
        nlp.equal("wrench continuity (feet swap)", (Wj - ca.vertcat(f_loc, m_loc)) / tr.weight,
                  t=t, phase=tr.intervals[i].phase, unit="m g")

from unigait.problem.transcription import Transcription
def _left_joints(tr):
    return lambda tt, d=0: ca.mtimes(ca.DM(ca.sparsify(ca.DM(tr.spline.basis(np.atleast_1d(tt), d, side="left")))), tr.C)
def sided(orig):
    def wrapped(self, times, phases, **kw):
        times = np.asarray(times, dtype=float)
        left = np.array([abs(t - self.phase(p).t1) < 1e-12 and abs(t - self.phase(p).t0) > 1e-12 for t, p in zip(times, phases)])
        if not left.any():
            return orig(self, times, phases, **kw)
        parts = {}
        for flag in (False, True):
            idx = np.nonzero(left == flag)[0]
            if not len(idx): continue
            if flag:
                self.joints = _left_joints(self)
            try:
                parts[flag] = (idx, orig(self, times[idx], [phases[j] for j in idx], **kw))
            finally:
                if flag: del self.joints
        def merge(get):
            cols = [None] * len(times)
            for idx, out in parts.values():
                v = get(out)
                for c, j in enumerate(idx): cols[j] = v[:, c]
            return ca.horzcat(*cols)
        any_out = next(iter(parts.values()))[1]
        if isinstance(any_out, dict):
            return {k: merge(lambda o, k=k: o[k]) for k in any_out}
        return merge(lambda o: o)
    return wrapped
mode = sys.argv[3] if len(sys.argv) > 3 else "fatrop"
robot = load_robot("kid13")
preset = sys.argv[1]; which = sys.argv[2]
p = make_params(preset, gait_file=None, overrides={}, model=WalkParams)
cyc = CyclicProblem(robot, p); cres = cyc.solve(verbose=False); csol = Solution(cyc.tr, cres.x)
q0 = standing_posture(robot, cyc.fns, p)
heights = {1: p.step_height, 2: p.step_height}
def build():
    if which == "start":
        return SequenceProblem(robot, p, start_schedule(robot, p), JointState.at_rest(q0), state_at(csol, 0.0), heights=heights, nodefns=cyc.fns, joins=(csol, "end"))
    return SequenceProblem(robot, p, stop_schedule(robot, p, stance="left", x=0.0), state_at(csol, 0.0), JointState.at_rest(q0), heights=heights, nodefns=cyc.fns, joins=(csol, "start"))
if mode == "ipopt-bspline":
    pr = build(); t = time.perf_counter(); r = pr.solve(verbose=False); print(mode, r.iterations, "%.2f s" % r.wall_time, "f %.6f" % r.objective, "setup %.2f" % r.stats["t_setup"]); sys.exit()
SequenceProblem.spline_basis = "power"
terms.add_wrench_junctions = add_wrench_junctions_left
Transcription.evaluate_nodes = sided(Transcription.evaluate_nodes)
Transcription.corner_heights = sided(Transcription.corner_heights)
t0 = time.perf_counter(); pr = build(); print("build %.2f" % (time.perf_counter() - t0))
if mode == "ipopt-power":
    r = pr.solve(verbose=False); print(mode, r.iterations, "%.2f s" % r.wall_time, "f %.6f" % r.objective); sys.exit()
tr, nlp = pr.tr, pr.nlp
nx, ng = nlp.x.shape[0], len(nlp.lbg)
t0 = time.perf_counter()
K = len(tr.knots) - 1
stage = np.empty(nx, dtype=int)
for s, d, a, b in zip(tr._splines, tr._dims, tr.offsets[:-1], tr.offsets[1:]):
    ks = np.searchsorted(tr.knots, s.knots[:-1] - 1e-9)
    idx = np.arange(int(a), int(b)) - int(a)
    stage[int(a):int(b)] = ks[(idx % s.n_coeffs) // 5]
orc = Oracle(nlp)
x0 = pr.initial_guess()
Jsp = orc.jac_g.sparsity_out(1)
r_, c_ = map(np.array, Jsp.get_triplet())
Jv = np.array(orc.jac_g(x0, [])[1].nonzeros())
J = sp.csr_matrix((Jv, (r_, c_)), shape=(ng, nx))
Jp = sp.csr_matrix((np.ones(len(r_)), (r_, c_)), shape=(ng, nx))
smin = np.full(ng, 10**9); smax = np.full(ng, -1)
np.minimum.at(smin, r_, stage[c_]); np.maximum.at(smax, r_, stage[c_])
lbg, ubg = np.array(nlp.lbg), np.array(nlp.ubg)
eq = lbg == ubg
names = np.array(nlp.names)
gap_var = {}
for i in np.nonzero(smax > smin)[0]:
    assert smax[i] - smin[i] == 1 and eq[i], (names[i], smin[i], smax[i])
    cols = Jp.indices[Jp.indptr[i]:Jp.indptr[i + 1]]
    nxt = cols[stage[cols] == smax[i]]
    assert len(nxt) == 1, (names[i], len(nxt))
    gap_var[i] = int(nxt[0])
assert len(set(gap_var.values())) == len(gap_var)
is_state = np.zeros(nx, bool); is_state[list(gap_var.values())] = True


def pure_state_equality(i: int) -> bool:
    """Row i is an equality on its stage's states alone (no control in it)."""
    return bool(eq[i] and is_state[Jp.indices[Jp.indptr[i]:Jp.indptr[i + 1]]].all())


drop = next((a.split("=", 1)[1].split(",") for a in sys.argv if a.startswith("drop=")), [])
diagnosis = bool(drop) or "drop-pure" in sys.argv  # rows left out: a different problem
xperm, rperm, nxs, nus, ngs = [], [], [], [], []
D = np.ones(ng)
gaps_into = {k: [] for k in range(K)}
for i, v in gap_var.items():
    gaps_into[stage[v]].append(i)
for k in range(K):
    gi = sorted(gaps_into[k], key=lambda i: gap_var[i])
    states = [gap_var[i] for i in gi]
    controls = [v for v in np.nonzero((stage == k) & ~is_state)[0]]
    xperm += states + controls
    nxs.append(len(states)); nus.append(len(controls))
    if k + 1 < K:
        gn = sorted(gaps_into[k + 1], key=lambda i: gap_var[i])
        rperm += gn
        for i in gn:
            D[i] = 1.0 / J[i, gap_var[i]]
    path = [i for i in np.nonzero((smax == k) & (smin == k))[0]]
    if drop:  # diagnosis only: without the path rows of these names
        path = [i for i in path if not any(names[i].startswith(d) for d in drop)]
    if "drop-pure" in sys.argv:  # diagnosis only
        path = [i for i in path if not pure_state_equality(i)]
    rperm += path; ngs.append(len(path))
assert len(rperm) == ng or diagnosis, (len(rperm), ng)  # every row in one stage
# IPOPT's gradient-based scaling at x0 (fatrop has none): rows whose largest derivative exceeds
# 100 scaled down to 100, the gap rows kept as they are (their x_{k+1} coefficient must stay 1)
gap_rows = np.zeros(ng, bool); gap_rows[list(gap_var)] = True
rowmax = np.asarray(abs(J).max(axis=1).todense()).ravel()
D = np.where(gap_rows, D, np.minimum(1.0, 100.0 / np.maximum(rowmax, 1e-300)))
gf0 = np.array(orc.grad_f(x0, [])[1]).ravel()
obj_scale = float(min(1.0, 100.0 / max(np.abs(gf0).max(), 1e-300)))
print("objective scale %.3g, rows scaled down %d" % (obj_scale, int(((D < 1) & ~gap_rows).sum())))
xperm, rperm = np.array(xperm), np.array(rperm)
assert len(np.unique(xperm)) == nx
inv_x = np.empty(nx, int); inv_x[xperm] = np.arange(nx)
ngf = len(rperm)  # rows handed to fatrop (all of them, unless diagnosis)
Psel = sp.csr_matrix((np.ones(ngf), (np.arange(ngf), rperm)), shape=(ngf, ng))
# fatrop's layout, once: each variable's stage and each stage's first variable; each row's stage
# and, for a gap row into stage k + 1, the position of its state there (-1: a path row)
col_stage = np.concatenate([[k] * (nxs[k] + nus[k]) for k in range(K)])
col_off = np.concatenate([[0], np.cumsum([nxs[k] + nus[k] for k in range(K)])])
row_stage = np.empty(ngf, int); row_pos = np.full(ngf, -1); o = 0
for k in range(K):
    if k + 1 < K:
        row_stage[o:o + nxs[k + 1]] = k; row_pos[o:o + nxs[k + 1]] = np.arange(nxs[k + 1]); o += nxs[k + 1]
    row_stage[o:o + ngs[k]] = k; o += ngs[k]


def on_identity(jr: np.ndarray, jc: np.ndarray) -> np.ndarray:
    """Jacobian entries (rows jr, columns jc, fatrop order) on a gap row's x_{k+1} diagonal."""
    nxt = np.minimum(row_stage[jr] + 1, K - 1)
    return (row_pos[jr] >= 0) & (col_stage[jc] == row_stage[jr] + 1) & (jc - col_off[nxt] == row_pos[jr])


print("stages", K, "nx", nxs, "\nnu", nus, "\nng", ngs, flush=True)
neq_stage = [int(sum(eq[i] for i in np.nonzero((smax == k) & (smin == k))[0])) for k in range(K)]
print("path equalities per stage", neq_stage)
pure = [[i for i in np.nonzero((smax == k) & (smin == k))[0] if pure_state_equality(i)] for k in range(K)]
print("pure-state path equalities per stage", [len(r) for r in pure])
if "pure" in sys.argv:
    for k, rows_k in enumerate(pure):
        if rows_k: print(k, sorted(set(names[rows_k])))
print("stages with more path equalities than controls:", [(k, neq_stage[k], nus[k]) for k in range(K) if neq_stage[k] > nus[k]])
Dp = ca.DM(D[rperm])
xf, pp = ca.MX.sym("x", nx), ca.MX.sym("p", 0)
lf, lgf = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ngf)
xo = xf[inv_x.tolist()]
Ff = ca.Function("F", [orc.x], [orc.f]); Fg = ca.Function("G", [orc.x], [orc.g])
fexpr = obj_scale * Ff(xo); gexpr = Dp * Fg(xo)[rperm.tolist()]
fgrad = obj_scale * orc.grad_f(xo, pp)[1][xperm.tolist()]
gj, Jo = orc.jac_g(xo, pp)
Jf = (ca.diag(Dp) @ Jo[rperm.tolist(), :])[:, xperm.tolist()]
# the gap rows' x_{k+1} entries exactly 1 (they are 1 up to rounding after the row scaling)
Js = ca.Function("tmp", [xf, pp], [Jf]).sparsity_out(0)
jr, jc = map(np.array, Js.get_triplet())
isI = on_identity(jr, jc)
print("identity entries", int(isI.sum()), "of", sum(nxs))
Jf = Jf * ca.DM(Js, (~isI).astype(float)) + ca.DM(Js, isI.astype(float))
lam_o = ca.mtimes(ca.DM(Psel.T), Dp * lgf)
Hu = orc.hess_lag(xo, pp, obj_scale * lf, lam_o)
Hfull = Hu + Hu.T - ca.diag(ca.diag(Hu))
Hf = Hfull[xperm.tolist(), xperm.tolist()]
gradL = (obj_scale * lf * orc.grad_f(xo, pp)[1] + ca.mtimes(Jo.T, lam_o))[xperm.tolist()]
cache = {"nlp_grad_f": ca.Function("nlp_grad_f", [xf, pp], [fgrad], ["x", "p"], ["grad_f_x"]),
         "nlp_jac_g": ca.Function("nlp_jac_g", [xf, pp], [gexpr, Jf], ["x", "p"], ["g", "jac_g_x"]),
         "nlp_grad": ca.Function("nlp_grad", [xf, pp, lf, lgf], [fexpr, gexpr, gradL, ca.MX(0, 1)], ["x", "p", "lam_f", "lam_g"], ["f", "g", "grad_gamma_x", "grad_gamma_p"]),
         "nlp_hess_l": ca.Function("nlp_hess_l", [xf, pp, lf, lgf], [gradL, Hf], ["x", "p", "lam_f", "lam_g"], ["grad_gamma_x", "hess_gamma_x_x"])}
# check Hessian block structure
Hs = cache["nlp_hess_l"].sparsity_out(1); hr, hc = map(np.array, Hs.get_triplet())
cross = col_stage[hr] != col_stage[hc]
print("Hessian entries across stages:", int(cross.sum()))
blk = np.searchsorted(tr.offsets, np.arange(nx), side="right") - 1
xo_r, xo_c = xperm[hr[cross]], xperm[hc[cross]]
import collections
print(collections.Counter([(int(blk[a]), int(stage[a]), int(blk[b]), int(stage[b])) for a, b in zip(xo_r, xo_c)]).most_common(12))
convexify = next((a.split("=", 1)[1] for a in sys.argv if a.startswith("convexify=")), None)
opts = {**({"convexify_strategy": convexify} if convexify else {}), "structure_detection": "manual", "N": K - 1, "nx": nxs, "nu": nus, "ng": ngs, "equality": eq[rperm].tolist(),
        "print_time": False, "cache": cache, 
        "fatrop": {"print_level": int(sys.argv[4]) if len(sys.argv) > 4 else 0, "tol": 1e-6,
                   "max_iter": int(next((a.split("=", 1)[1] for a in sys.argv if a.startswith("max_iter=")), 1000)),
                   # fatrop options as NAME:VALUE (e.g. fopt=linsol_it_ref:false,linsol_perturbed_mode:true)
                   **{kv.split(":")[0]: json.loads(kv.split(":")[1]) for a in sys.argv if a.startswith("fopt=")
                      for kv in a.split("=", 1)[1].split(",")}}}
# every Jacobian entry in its row's stage or on a gap row's identity (what fatrop asserts)
jr, jc = map(np.array, cache["nlp_jac_g"].sparsity_out(1).get_triplet())
bad = ~((col_stage[jc] == row_stage[jr]) | on_identity(jr, jc))
print("bad Jacobian entries", int(bad.sum()), [(int(a), int(b), int(row_stage[a]), int(col_stage[b])) for a, b in zip(jr[bad][:10], jc[bad][:10])])
if bad.any():
    print(collections.Counter([names[rperm[a]] for a in jr[bad]]))


def stage_ranks(J: np.ndarray) -> None:
    """fatrop's backward elimination of the equality rows, emulated on J (fatrop order, at x0):
    per stage, the singular values of its equality rows' control columns (rows of unit norm; with
    the rows carried from the next stage through the gap rows), and what is carried back."""
    H = None  # rows carried to x_{k+1}, in x_{k+1}'s columns
    for k in range(K - 1, -1, -1):
        xs = np.arange(col_off[k], col_off[k] + nxs[k])
        us = np.arange(col_off[k] + nxs[k], col_off[k] + nxs[k] + nus[k])
        rows = np.nonzero((row_stage == k) & (row_pos < 0) & eq[rperm])[0]
        Gu, Gx = J[np.ix_(rows, us)], J[np.ix_(rows, xs)]
        if H is not None:
            gaps = np.nonzero((row_stage == k) & (row_pos >= 0))[0]
            gaps = gaps[np.argsort(row_pos[gaps])]
            Gu = np.vstack([Gu, -H @ J[np.ix_(gaps, us)]])
            Gx = np.vstack([Gx, -H @ J[np.ix_(gaps, xs)]])
        H = None
        if not len(Gu):
            continue
        n = np.maximum(np.linalg.norm(np.hstack([Gu, Gx]), axis=1), 1e-300)
        U, S, _ = np.linalg.svd(Gu / n[:, None])
        S = np.concatenate([S, np.zeros(len(Gu) - len(S))]) / max(S.max(), 1e-300)
        grey = S[(S > 1e-12) & (S < 1e-2)]
        r = int((S > 1e-12).sum())
        print(f"stage {k:2d}: {len(Gu):3d} equality rows, {nus[k]:2d} controls, rank {r:3d}; singular values "
              f"between 1e-12 and 1e-2: {' '.join(f'{v:.1e}' for v in grey) or '-'}")
        if r < len(Gu):
            H = (U[:, r:].T @ (Gx / n[:, None]))


if "rank" in sys.argv:
    stage_ranks(np.array(ca.DM(cache["nlp_jac_g"](x0[xperm], [])[1])))
    sys.exit()
if "time" in sys.argv:
    lam0 = np.random.default_rng(0).normal(size=ngf)
    for nm, fn in cache.items():
        a = [x0[xperm], []] + ([1.0, lam0] if fn.n_in() == 4 else [])
        fn(*a); tt = time.perf_counter(); fn(*a); print(nm, "%.1f ms" % (1e3 * (time.perf_counter() - tt)), flush=True)
    sys.exit()
solver = ca.nlpsol("fat", "fatrop", {"x": xf, "f": fexpr, "g": gexpr}, opts)
print("setup %.2f" % (time.perf_counter() - t0), flush=True)
t1 = time.perf_counter()
lo, hi = (lbg * D)[rperm], (ubg * D)[rperm]  # a negative row scale swaps the bounds
sol = solver(x0=x0[xperm], lbg=np.where(D[rperm] > 0, lo, hi), ubg=np.where(D[rperm] > 0, hi, lo))
wall = time.perf_counter() - t1
st = solver.stats()
xs = np.array(sol["x"]).ravel()[inv_x]
g = np.array(Fg(xs)).ravel()
viol = np.maximum(np.maximum(lbg - g, g - ubg), 0)
print(mode, "success", st.get("success"), st.get("return_status"), "iters", st.get("iter_count"), "wall %.2f" % wall, "f %.6f" % (float(sol["f"]) / obj_scale), "max viol %.2e" % viol.max(), names[viol.argmax()])
print({k: v for k, v in st.items() if "time" in k or "t_wall" in k})
