"""Time one evaluation of unigait's symbolic inverse dynamics and its Jacobian (compiled CasADi)
against pinocchio.rnea and pinocchio.computeRNEADerivatives on the same states; and the floor of
a solve: one evaluation of the per-node core function the optimiser maps over its nodes (value,
Jacobian, Hessian of a weighted sum of its outputs), against the same Pinocchio calls.

    .venv/bin/python benchmarks/dynamics.py [--robot kid13] [--states 2000] [--repeats 7]

Pinocchio is called from Python one state at a time; the 'mapped' rows evaluate all states in
one CasADi call.  Medians of the repeats are printed with the ratio ours / Pinocchio.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import casadi as ca
import numpy as np
import pinocchio as pin

from unigait.codegen import compile_function
from unigait.constants import GRAVITY
from unigait.model.model import SymbolicModel
from unigait.robot import load_robot


def median_time(fn, states, repeats: int) -> float:
    """Median over repeats of the mean time per call [s]."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for s in states:
            fn(*s)
        times.append((time.perf_counter() - t0) / len(states))
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="kid13")
    ap.add_argument("--states", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()

    robot = load_robot(args.robot)
    sm = SymbolicModel(robot)
    n = robot.n
    qs, vs, as_ = ca.SX.sym("q", 7 + n), ca.SX.sym("v", 6 + n), ca.SX.sym("a", 6 + n)
    tau = sm.rnea_function(qs, vs, as_)
    x = ca.vertcat(qs, vs, as_)
    id_sym = ca.Function("bench_rnea", [qs, vs, as_], [tau])
    jac_sym = ca.Function("bench_rnea_jac", [qs, vs, as_], [tau, ca.jacobian(tau, x)])
    id_fn, jac_fn = compile_function(id_sym), compile_function(jac_sym)
    # the same functions mapped over all states in one call: what an optimiser pays per node
    id_map = compile_function(id_sym.map(args.states))
    jac_map = compile_function(jac_sym.map(args.states))

    model = pin.buildModelFromUrdf(str(robot.urdf.path), pin.JointModelFreeFlyer())
    model.gravity = pin.Motion(np.array([0, 0, -GRAVITY]), np.zeros(3))
    data = model.createData()
    rng = np.random.default_rng(0)
    states = []
    for _ in range(args.states):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        states.append((q, rng.normal(size=model.nv), rng.normal(size=model.nv)))
    # (kid13's joint order is Pinocchio's; the timings do not depend on the values anyway)
    Q, V, A = (np.stack([s[i] for s in states], axis=1) for i in range(3))
    batch = [(Q, V, A)]
    rows = [
        ("inverse dynamics", median_time(id_fn, states, args.repeats),
         median_time(lambda q, v, a: pin.rnea(model, data, q, v, a), states, args.repeats)),
        ("inverse dynamics + Jacobian", median_time(jac_fn, states, args.repeats),
         median_time(lambda q, v, a: pin.computeRNEADerivatives(model, data, q, v, a), states, args.repeats)),
    ]
    rows += [
        ("inverse dynamics, mapped", median_time(id_map, batch, args.repeats) / args.states, rows[0][2]),
        ("inverse dynamics + Jacobian, mapped", median_time(jac_map, batch, args.repeats) / args.states, rows[1][2]),
    ]
    # the node core: everything one node of the NLP needs (anchor-foot base motion, RNEA, contact
    # wrenches, CoM, sole frames), its Jacobian and its Hessian, as the oracle uses them
    from unigait.oracle import core_derivatives
    from unigait.problem.nodes import NodeFunctions

    core = NodeFunctions(sm).node_core("left", "right")
    d = core_derivatives([core])[0]
    Z = np.vstack([rng.uniform(-0.3, 0.3, size=(n, args.states)), rng.normal(size=(2 * n, args.states)),
                   rng.normal(size=(6, args.states)) * 0.1])
    P = np.zeros((core.size1_in(1), args.states))  # anchor at the origin, flat contact frame
    mu = rng.normal(size=(core.size1_out(0), args.states))
    # the derivatives take d.lanes states per call (unigait.vectorize): through CoreDerivatives.over,
    # as the oracle calls them (the states padded to whole calls)
    Zs, Ps, ms = (ca.MX.sym(s, A.shape[0], A.shape[1]) for s, A in (("Z", Z), ("P", P), ("mu", mu)))
    jac = ca.Function("node_jac", [Zs, Ps], [d.over("jac", args.states, Zs, Ps)])
    hess = ca.Function("node_hess", [Zs, Ps, ms], [d.over("hess", args.states, Zs, Ps, ms)])
    node_rows = [
        ("node core value, mapped", median_time(d.y.map(args.states), [(Z, P)], args.repeats) / args.states,
         rows[0][2]),
        ("node core Jacobian, mapped", median_time(jac, [(Z, P)], args.repeats) / args.states, rows[1][2]),
        ("node core Hessian, mapped", median_time(hess, [(Z, P, mu)], args.repeats) / args.states, rows[1][2]),
    ]
    print(f"robot {robot.name}: {n} joints; {args.states} states x {args.repeats} repeats (medians)")
    print(f"machine: {platform.machine()}, {platform.processor() or platform.platform()}")
    print(f"{'per state':<38s} {'unigait (compiled)':>20s} {'Pinocchio':>12s} {'ratio':>8s}")
    for name, ours, theirs in rows:
        print(f"{name:<38s} {ours * 1e6:17.2f} us {theirs * 1e6:9.2f} us {ours / theirs:8.2f}")
    print(f"{'per node (z: {0} inputs, y: {1} outputs)'.format(core.size1_in(0), core.size1_out(0)):<38s}")
    for name, ours, theirs in node_rows:
        print(f"{name:<38s} {ours * 1e6:17.2f} us {theirs * 1e6:9.2f} us {ours / theirs:8.2f}")
    print("The node rows compare against pin.rnea (value) and pin.computeRNEADerivatives (Jacobian and")
    print("Hessian: Pinocchio 4.1 has no second-order RNEA derivatives in Python).")
    print("Pinocchio is always called once per state from Python.  'mapped' rows evaluate all states in")
    print("one call of a CasADi map (the optimiser's use), so they carry no per-call Python overhead.")
    print("unigait's Jacobian is d tau / d(q_pin, v, a) (18 x 56); Pinocchio's is d tau/d(q, v) and M.")


if __name__ == "__main__":
    main()
