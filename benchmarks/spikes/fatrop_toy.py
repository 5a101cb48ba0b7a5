"""Spike (not part of the planner): fatrop against IPOPT on a random OCP of the start gait's shape.

    .venv/bin/python benchmarks/spikes/fatrop_toy.py terminal_x      # x_N fixed, no controls at N
    .venv/bin/python benchmarks/spikes/fatrop_toy.py last_overfull   # more equalities than controls at N

28 stages, 40 states and 30 controls each, 400 dense inequality rows per stage, mildly nonlinear
dynamics; both solvers from x = 0 with default options.  Measured: fatrop 7 iterations in 0.4 s,
IPOPT (MUMPS) 7 in 4.5 s, the same optimum.
"""
import casadi as ca, numpy as np, time, sys
N, nx, nu, ng = 28, 40, 30, 400
mode = sys.argv[1]
rng = np.random.default_rng(0)
A = rng.normal(size=(nx, nx)) * 0.1 + np.eye(nx); B = rng.normal(size=(nx, nu)) * 0.1
G = rng.normal(size=(ng, nx + nu))
X = [ca.MX.sym(f"x{k}", nx) for k in range(N + 1)]; U = [ca.MX.sym(f"u{k}", nu) for k in range(N + 1)]
w, g, lbg, ubg = [], [], [], []; f = 0
ngs = []
for k in range(N):
    w += [X[k], U[k]]
    g.append(X[k + 1] - (ca.mtimes(ca.DM(A), X[k]) + ca.mtimes(ca.DM(B), U[k]) + 0.01 * ca.sin(X[k]))); lbg += [0] * nx; ubg += [0] * nx
    g.append(ca.mtimes(ca.DM(G), ca.vertcat(X[k], U[k]))); lbg += [-50.0] * ng; ubg += [50.0] * ng
    if k == 0:
        g.append(X[0] - 0.3); lbg += [0] * nx; ubg += [0] * nx; ngs.append(ng + nx)
    else:
        ngs.append(ng)
    f += ca.sumsqr(X[k] - 1) + ca.sumsqr(U[k])
if mode == "terminal_x":  # x_N fixed, no controls at N
    w.append(X[N]); g.append(X[N] - 0.2); lbg += [0] * nx; ubg += [0] * nx; ngs.append(nx); nuN = 0
else:  # last stage with controls u_N and 46 equalities on (x_N, u_N) > nu
    w += [X[N], U[N]]; M = rng.normal(size=(nx + 6, nx + nu)); g.append(ca.mtimes(ca.DM(M), ca.vertcat(X[N], U[N]))); lbg += [0.1] * (nx + 6); ubg += [0.1] * (nx + 6); ngs.append(nx + 6); nuN = nu
    f += ca.sumsqr(U[N])
nlp = {"x": ca.vertcat(*w), "f": f, "g": ca.vertcat(*g)}
for solver, opts in [("fatrop", {"structure_detection": "manual", "N": N, "nx": [nx] * (N + 1), "nu": [nu] * N + [nuN], "ng": ngs, "fatrop": {"print_level": 0}}),
                     ("ipopt", {"ipopt": {"print_level": 0}})]:
    s = ca.nlpsol("s", solver, nlp, {**opts, "print_time": False})
    t = time.perf_counter(); r = s(x0=0, lbg=lbg, ubg=ubg); dt = time.perf_counter() - t
    st = s.stats(); print(mode, solver, "iters", st.get("iter_count"), "%.2f s" % dt, "f %.4f" % float(r["f"]), st.get("return_status"), flush=True)
