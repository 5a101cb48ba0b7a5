"""Spike (not part of the planner): the core functions' inputs (the node states) as variables.

    .venv/bin/python benchmarks/spikes/lifted_states.py paper-walk start '{}' orig

v = S_u x (the distinct rows of the spline map S) become variables joined to x by linear rows,
so every dynamics row depends on one node's state instead of the 60 spline values around it
(torque rows: 69 nonzeros).  IPOPT's iterates are those of the original NLP where the linear rows
hold; the question is MUMPS's factorisation.  Measured (README, Benchmarks): the paper walk's
start gait, 6152 variables instead of 998, 22.9 s in its linear solves against 4.3 s for the
original, and then "Error in step computation".
"""
import sys, time, json, numpy as np, scipy.sparse as sp, casadi as ca
import unigait
from unigait.robot import load_robot
from unigait.gait.params import WalkParams, make_params
from unigait.problem.cyclic import CyclicProblem
from unigait.problem.sequence import JointState, SequenceProblem, standing_posture
from unigait.gait.sequence import start_schedule, stop_schedule
from unigait.walk import state_at
from unigait.solution import Solution
from unigait.problem.nlp import NLP, Block
from unigait.problem.lifting import Lifting, Group
from unigait.solve import solve

def lift_states(nlp):
    lay = nlp.lifting.layout(nlp.x)
    Sd = ca.DM(lay.S); r, c_ = map(np.array, Sd.sparsity().get_triplet()); vals = np.array(Sd.nonzeros())
    S = sp.csr_matrix((vals, (r, c_)), shape=Sd.shape)
    nZ, nx = S.shape
    keyof, E_col, rows_u = {}, np.full(nZ, -1), []
    for i in range(nZ):
        a, b = S.indptr[i], S.indptr[i + 1]
        if a == b: continue
        k = (tuple(S.indices[a:b]), tuple(np.round(S.data[a:b], 14)))
        if k not in keyof:
            keyof[k] = len(rows_u); rows_u.append(i)
        E_col[i] = keyof[k]
    nv = len(rows_u)
    Su = S[rows_u]
    x2 = ca.MX.sym("x", nx + nv); xo, v = x2[:nx], x2[nx:]
    # per group: its rows in Z_all
    L2 = Lifting(); L2.cores = dict(nlp.lifting.cores)
    cursor = dict(lay.z_offset)
    for g in nlp.lifting.groups:
        nz = nlp.lifting.cores[g.key].size1_in(0); m = nz * g.n
        idx = np.arange(cursor[g.key], cursor[g.key] + m); cursor[g.key] += m
        cols = E_col[idx]
        sel = sp.csr_matrix((np.ones((cols >= 0).sum()), (np.nonzero(cols >= 0)[0], cols[cols >= 0])), shape=(m, nv))
        Zg = ca.mtimes(ca.DM(sel), v) + ca.DM(lay.c[idx])
        L2.groups.append(Group(g.key, ca.reshape(Zg, nz, g.n), g.P, g.Y))
    out = NLP(x2, lifting=L2)
    sub = lambda e: ca.substitute(e, nlp.x, xo)
    out._f = sub(nlp._f)
    for b in nlp.blocks:
        out.blocks.append(Block(b.name, sub(b.expr), b.lb, b.ub, b.t, b.phase, b.unit))
    link = v - ca.mtimes(ca.DM(Su), xo)
    out.blocks.append(Block(["state lifting"] * nv, link, np.zeros(nv), np.zeros(nv), np.zeros(nv), ["lift"] * nv, [""] * nv))
    return out, Su

robot = load_robot("kid13")
preset, which = sys.argv[1], sys.argv[2]
p = make_params(preset, gait_file=None, overrides={}, model=WalkParams)
cyc = CyclicProblem(robot, p); cres = cyc.solve(verbose=False); csol = Solution(cyc.tr, cres.x)
q0 = standing_posture(robot, cyc.fns, p)
heights = {1: p.step_height, 2: p.step_height}
if which == "start":
    pr = SequenceProblem(robot, p, start_schedule(robot, p), JointState.at_rest(q0), state_at(csol, 0.0), heights=heights, nodefns=cyc.fns, joins=(csol, "end"))
elif which == "stop":
    pr = SequenceProblem(robot, p, stop_schedule(robot, p, stance="left", x=0.0), state_at(csol, 0.0), JointState.at_rest(q0), heights=heights, nodefns=cyc.fns, joins=(csol, "start"))
else:
    pr = cyc
x0 = pr.initial_guess()
extra = json.loads(sys.argv[3]) if len(sys.argv) > 3 else {}
opts = {**pr.ipopt(), "print_timing_statistics": "yes", **extra}
if "orig" in sys.argv:
    r = solve(pr.nlp, x0, verbose=True, ipopt=opts, screen=pr.screened_rows)
    print("ORIG", r.iterations, "%.2f" % r.wall_time, r.objective)
t = time.perf_counter(); nlp2, Su = lift_states(pr.nlp); print("lift build %.2f" % (time.perf_counter() - t), "nx", nlp2.x.shape[0], "ng", len(nlp2.lbg))
x20 = np.concatenate([x0, Su @ x0])
r2 = solve(nlp2, x20, verbose=True, ipopt=opts, screen=pr.screened_rows)
print("LIFTED", r2.iterations, "%.2f" % r2.wall_time, r2.objective)
