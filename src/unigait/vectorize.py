"""Lane-vectorised C for CasADi SX functions: one call evaluates ``lanes`` columns at once.

CasADi generates straight-line scalar C for an SX function (``a0012=(a0007*a0010);``).  A node
core's Hessian is 145k such statements, about 1.5 MB of machine code: evaluated one node at a
time it runs at the speed the processor fetches its instructions (48 nodes on two threads, one
per core, were only 1.2x faster than on one: see docs/benchmarks.md).  Rewritten with
GCC's vector types (``typedef double vreal __attribute__((vector_size(8 * lanes)))``) the same
instructions evaluate ``lanes`` nodes each: the kid13 node Hessian 2.4 -> 1.2 ms for 48 nodes
with 4 lanes, to the same bits (the same operations in the same order, lane by lane).

Only the statement forms CasADi emits for arithmetic, sin/cos and the like, inputs, constants and
outputs are rewritten; a function with any other statement is evaluated column by column by its
scalar code behind the same interface (``lane_source``).

The batch function (named ``name``) takes each input as a (rows, lanes) matrix, columns in order,
and returns each output as ``lanes`` copies of the scalar output's sparsity side by side: the
interface of ``fn.map(lanes)``.  Its statements are split into functions of ``CHUNK``
statements that keep every register in the work vector, which compiles in under a third of the
time of one function (gcc's register allocation and alias walks grow faster than linearly).
"""

from __future__ import annotations

import inspect
import re
import tempfile

import casadi as ca

#: Columns evaluated per call.  4 (AVX2 width): the node Hessian 1.24 ms for 48 nodes, 8 lanes
#: 1.03-1.14 ms but a quarter of a call wasted on padding more often (14 and 3 evaluations).
LANES = 4
#: Statements per generated function (gcc -O1 on the node Hessian: 100 -> 14.6 s, 300 -> 15.3 s,
#: 1000 -> 19 s, 3000 -> 25 s, one function 52 s; the code runs as fast at 100 to 1000, 25 %
#: slower at 3000)
CHUNK = 300
#: Compiler flags of a lane library.  -O2, not -O1: GCC's -O2 also fuses a multiply and an add
#: into one instruction (FMA) and allocates the work vector's slots better; the node Hessian is
#: 1.41 MB of code instead of 1.60 MB and ran 7-13 % faster (48 columns, 1.58 -> 1.37 ms,
#: medians of 300 calls alternating; its Jacobian 6 %), compiling in 20-28 s instead of 18 s
#: (kid13's 20 libraries 57 -> 68 s on 2 cores; -O3 and -Os ran as fast as -O2).  The FMAs
#: round differently from -O1's code: the same values to about 1e-15 relative.  -O0 is 3x
#: slower to run and barely faster to compile.
LANE_FLAGS = ("-O2", "-fPIC", "-shared", "-march=native")

_OPERAND = r"(?:a\d+|[0-9][0-9.e+-]*)"
_MATH = ("sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "exp", "log", "sqrt", "fabs")
_FORMS = [
    (re.compile(rf"^  (a\d+)=\(({_OPERAND})([*+/-])({_OPERAND})\);$"), "keep"),
    (re.compile(r"^  (a\d+)=\(-(a\d+)\);$"), "keep"),
    (re.compile(r"^  (a\d+)=casadi_sq\((a\d+)\);$"), "square"),  # a rate per real second: z / s^2
    (re.compile(rf"^  (a\d+)=({'|'.join(_MATH)})\((a\d+)\);$"), "math"),
    (re.compile(r"^  (a\d+)=arg\[(\d+)\]\? arg\[\d+\]\[(\d+)\] : 0;$"), "load"),
    (re.compile(r"^  (a\d+)=(-?[0-9][0-9.e+-]*);$"), "const"),
    (re.compile(r"^  if \(res\[(\d+)\]!=0\) res\[\d+\]\[(\d+)\]=(a\d+);$"), "store"),
]
_REG = re.compile(r"\ba(\d+)\b")


class NotVectorisable(ValueError):
    """A generated statement this module does not rewrite."""


def _scalar_source(fn: ca.Function) -> str:
    """CasADi's C for ``fn``, as ``unigait.codegen`` writes it for a scalar library."""
    from unigait.codegen import _generate

    with tempfile.TemporaryDirectory() as tmp:
        return _generate(fn, tmp).read_text()


def _body(src: str) -> list[str]:
    """The statements of the generated casadi_f0 (declarations and the return left out)."""
    start = src.index("static int casadi_f0(")
    lines = src[start: src.index("\n}\n", start)].splitlines()[1:]
    return [ln for ln in lines if not ln.startswith("  casadi_real ") and ln != "  return 0;"]


def _rewrite(stmt: str) -> str:
    for form, kind in _FORMS:
        m = form.match(stmt)
        if m:
            break
    else:
        raise NotVectorisable(stmt)
    if kind == "keep":
        out = stmt
    elif kind == "square":
        out = f"  {m[1]}=({m[2]}*{m[2]});"
    elif kind == "math":
        out = f"  {m[1]}=V_{m[2]}({m[3]});"
    elif kind == "load":
        out = f"  {m[1]}=LD({m[2]},{m[3]});"
    elif kind == "const":
        out = f"  {m[1]}=VZ+({m[2]});"
    else:
        out = f"  ST({m[1]},{m[2]},{m[3]});"
    return _REG.sub(lambda r: f"R[{int(r[1])}]", out)


def _vector_kernel(src: str) -> tuple[str, int]:
    """The kernel ``vk(arg, res, R)`` over lane-interleaved data, and its register count."""
    stmts = [_rewrite(s) for s in _body(src)]
    nreg = 1 + max((int(r) for r in _REG.findall(src[src.index("static int casadi_f0("):])), default=0)
    parts = [stmts[i: i + CHUNK] for i in range(0, len(stmts), CHUNK)]
    out = []
    for k, part in enumerate(parts):
        out.append(f"static __attribute__((noinline)) void vk{k}(const double** arg, double** res, vreal* R) {{")
        out.extend(part)
        out.append("}")
    out.append("static void vk(const double** arg, double** res, vreal* R) {")
    out.extend(f"  vk{k}(arg, res, R);" for k in range(len(parts)))
    out.append("}")
    return "\n".join(out), nreg


def _sparsity(sp: ca.Sparsity) -> str:
    return ", ".join(str(v) for v in (sp.size1(), sp.size2(), *sp.colind(), *sp.row()))


def identity() -> bytes:
    """What decides the generated code besides the function (for cache keys): this module's
    code and constants, not its prose."""
    parts = [inspect.getsource(f) for f in (_scalar_source, _body, _rewrite, _vector_kernel, _sparsity, lane_source)]
    return "\n".join([*parts, repr((CHUNK, LANE_FLAGS, _MATH, [f.pattern for f, _ in _FORMS]))]).encode()


def lane_source(fn: ca.Function, name: str, lanes: int = LANES) -> tuple[str, bool]:
    """C source of the batch function ``name`` of ``fn`` (see the module docstring) and whether
    it is vectorised (False: the scalar code called once per column)."""
    src = _scalar_source(fn)
    nin, nout = fn.n_in(), fn.n_out()
    nnz_in = [fn.nnz_in(i) for i in range(nin)]
    nnz_out = [fn.nnz_out(i) for i in range(nout)]
    io = sum(nnz_in) * lanes + sum(nnz_out) * lanes
    try:
        kernel, nreg = _vector_kernel(src)
        vector = True
    except NotVectorisable:
        kernel, nreg, vector = "", 0, False
    head = ["#include <math.h>", "#include <stdint.h>", "typedef long long int casadi_int;"]
    if vector:
        head += [f"#define L {lanes}",
                 "typedef double vreal __attribute__((vector_size(8 * L), aligned(8)));",
                 "static const vreal VZ = {0};",
                 "#define LD(i, j) (*(const vreal*)(arg[i] + (j) * L))",
                 "#define ST(i, j, v) (*(vreal*)(res[i] + (j) * L) = (v))"]
        head += [f"static inline vreal V_{f}(vreal x) {{ vreal r; for (int l = 0; l < L; ++l) r[l] = {f}(x[l]); "
                 "return r; }" for f in _MATH]
        head.append(kernel)
        n_w = io + nreg * lanes + 8
        call = f"""  const double* va[{nin}]; double* vr[{nout}]; double* p = w;
  for (int i = 0; i < {nin}; ++i) {{
    va[i] = p;
    for (int l = 0; l < {lanes}; ++l) for (casadi_int j = 0; j < nin[i]; ++j) p[j * {lanes} + l] = arg[i] ? arg[i][l * nin[i] + j] : 0;
    p += nin[i] * {lanes};
  }}
  for (int i = 0; i < {nout}; ++i) {{ vr[i] = p; p += nout[i] * {lanes}; }}
  p = (double*)(((uintptr_t)p + 63) & ~(uintptr_t)63);  /* the registers on cache lines */
  vk(va, vr, (vreal*)p);
  for (int i = 0; i < {nout}; ++i) if (res[i])
    for (int l = 0; l < {lanes}; ++l) for (casadi_int j = 0; j < nout[i]; ++j) res[i][l * nout[i] + j] = vr[i][j * {lanes} + l];"""
    else:
        # the scalar code as generated (its casadi_f0), called once per column
        head.append(src)
        n_w = fn.sz_w()
        call = f"""  const double* a[{max(nin, fn.sz_arg())}]; double* r[{max(nout, fn.sz_res())}];
  for (int l = 0; l < {lanes}; ++l) {{
    for (int i = 0; i < {nin}; ++i) a[i] = arg[i] ? arg[i] + l * nin[i] : 0;
    for (int i = 0; i < {nout}; ++i) r[i] = res[i] ? res[i] + l * nout[i] : 0;
    if (casadi_f0(a, r, iw, w, 0)) return 1;
  }}"""
    sps = [f"static const casadi_int lane_spi{i}[] = {{{_sparsity(ca.repmat(fn.sparsity_in(i), 1, lanes))}}};"
           for i in range(nin)]
    sps += [f"static const casadi_int lane_spo{i}[] = {{{_sparsity(ca.repmat(fn.sparsity_out(i), 1, lanes))}}};"
            for i in range(nout)]
    case_in = " ".join(f"case {i}: return lane_spi{i};" for i in range(nin))
    case_out = " ".join(f"case {i}: return lane_spo{i};" for i in range(nout))
    n_iw = 0 if vector else fn.sz_iw()
    tail = f"""
int {name}(const double** arg, double** res, casadi_int* iw, double* w, int mem) {{
  static const casadi_int nin[{nin}] = {{{', '.join(map(str, nnz_in))}}};
  static const casadi_int nout[{nout}] = {{{', '.join(map(str, nnz_out))}}};
{call}
  return 0;
}}
casadi_int {name}_n_in(void) {{ return {nin}; }}
casadi_int {name}_n_out(void) {{ return {nout}; }}
const casadi_int* {name}_sparsity_in(casadi_int i) {{ switch (i) {{ {case_in} default: return 0; }} }}
const casadi_int* {name}_sparsity_out(casadi_int i) {{ switch (i) {{ {case_out} default: return 0; }} }}
int {name}_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, casadi_int* sz_w) {{
  if (sz_arg) *sz_arg = {nin};
  if (sz_res) *sz_res = {nout};
  if (sz_iw) *sz_iw = {n_iw};
  if (sz_w) *sz_w = {n_w};
  return 0;
}}
"""
    return "\n".join([*head, *sps, tail]), vector
