/* The Lagrangian Hessian's and the rows' Jacobian's assembly for unigait's structured oracle
   (unigait.oracle).  The Hessian:

       H = triu( S^T K S ),   K = J_C^T H_YY J_C + H_C

   with J_C = blockdiag(J_e) and H_C = blockdiag(H_e) the compiled cores' Jacobians and
   Hessians, one block per core evaluation e (each a few dozen columns of Z = S x + c), H_YY the
   light Lagrangian's curvature in the core outputs (a few entries per evaluation, a few linking
   two evaluations) and S the constant spline map, a handful of entries per row of Z.

   K is kept as dense blocks: one per evaluation (K_ee, symmetric) and one per pair of
   evaluations that H_YY links (K_ef, e < f).  Each block is carried to x through the rows of S
   of its two evaluations: W = K_ef S_f, then X = S_e^T W, both dense over the few dozen columns
   of x those rows touch, and X's structural nonzeros are added into H's upper triangle by a
   precomputed scatter list (an off-diagonal block stands for K_ef and K_fe = K_ef^T: its X is
   added at (min, max) of its row and column, twice on H's diagonal).  Everything about the
   sparsity is worked out once, in Python (unigait.assembly.Plan); a call only multiplies and
   adds.  Against CasADi's sparse products on the same MX graph, the dynamic preset's assembly
   takes a fraction of the time (docs/benchmarks.md).

   Layouts (all offsets in doubles):
     Jd   the evaluations' Jacobians, dense, row-major: J_e at joff[e], (ny_e, nz_e);
     Kb   the blocks, dense: block b at koff[b] as M (nz_f, nz_e), M[j][i] = K_ef[i][j]
          (for a diagonal block M = K_ee);
     S    per evaluation, the rows of S_e as CSR over the local columns of x they touch: row
          pointers srow[ev_row[e] .. ev_row[e] + nz_e] into the entries scol / sval (local
          column, value). */

#include <stdlib.h>
#include <string.h>

#include "../spin.h"

/* ------------------------------------------------------------------ memory and the shared layout */

#define ARENA_SLOTS 48

/* Every array of a plan, kept so that one call frees them all (and one flag says whether any
   allocation failed). */
typedef struct {
    void *p[ARENA_SLOTS];
    int n, failed;
} Arena;

static void *keep(Arena *A, void *p) {
    if (!p || A->n == ARENA_SLOTS) {
        A->failed = 1;
        free(p);
        return NULL;
    }
    return A->p[A->n++] = p;
}

/* n ints copied from src */
static int *take_int(Arena *A, const int *src, long n) {
    int *p = (int *)keep(A, malloc(sizeof(int) * (size_t)(n > 0 ? n : 1)));
    if (p && n > 0) memcpy(p, src, sizeof(int) * (size_t)n);
    return p;
}

/* n doubles copied from src, or zeros where src is NULL */
static double *take_double(Arena *A, const double *src, long n) {
    double *p = (double *)keep(A, calloc((size_t)(n > 0 ? n : 1), sizeof(double)));
    if (p && src && n > 0) memcpy(p, src, sizeof(double) * (size_t)n);
    return p;
}

static void arena_free(Arena *A) {
    for (int i = 0; i < A->n; i++) free(A->p[i]);
    A->n = 0;
}

/* Free a plan (Plan or JPlan) and every array it took: each begins with its Arena. */
static void plan_free(void *plan) {
    if (!plan) return;
    arena_free((Arena *)plan);
    free(plan);
}

/* What both kernels know of the core evaluations: the scatter of each key's Jacobian input
   (those nonzeros in the rows a kernel reads: input index jsrc to Jd index jpos, by key jptr)
   into the dense Jacobians Jd, and each evaluation's rows of S (see the layouts above). */
typedef struct {
    int nkeys;
    int *jptr, *jsrc, *jpos, *ev_nz, *ev_ncol, *ev_row, *srow, *scol;
    double *sval, *Jd;
} Evals;

/* ev: nz, local columns and first row pointer of each of the neval evaluations, side by side */
static void evals_take(Arena *A, Evals *V, int nkeys, int neval, int nJd, int nsrow, int nsnz,
                       const int *jptr, const int *jsrc, const int *jpos, const int *ev,
                       const int *srow, const int *scol, const double *sval) {
    V->nkeys = nkeys;
    V->jptr = take_int(A, jptr, nkeys + 1);
    V->jsrc = take_int(A, jsrc, jptr[nkeys]);
    V->jpos = take_int(A, jpos, jptr[nkeys]);
    V->ev_nz = take_int(A, ev, neval);
    V->ev_ncol = take_int(A, ev + neval, neval);
    V->ev_row = take_int(A, ev + 2 * neval, neval);
    V->srow = take_int(A, srow, nsrow);
    V->scol = take_int(A, scol, nsnz);
    V->sval = take_double(A, sval, nsnz);
    V->Jd = take_double(A, NULL, nJd);  /* entries outside the patterns, or in rows not read, stay 0 */
}

static void evals_scatter(Evals *V, const double *const *J) {
    for (int k = 0; k < V->nkeys; k++) {
        const double *src = J[k];
        for (int p = V->jptr[k]; p < V->jptr[k + 1]; p++) V->Jd[V->jpos[p]] = src[V->jsrc[p]];
    }
}

/* ------------------------------------------------------------------ the Hessian

   One call runs as tasks, on the calling thread alone or shared with unigait's batch worker
   (the pool runner Python hands over, unigait.assembly.batch), each task taken from a counter:
     0, 1    the Jacobians' scatter into Jd, in two halves;
     2 ..    one per block b (after both halves): its block of K (H_C's entries, then H_YY's,
             in ascending order), W, X, and X's entries into contrib, each where its entry of H
             sums it;
     last 2  H's entries in two halves of its pattern (after every block), each the sum of its
             contributions in ascending order, read from contrib in order (read through the
             scatter list instead, the dynamic step's Hessian took 2.0-3.9 ms against 2.0-2.6 ms
             in slower spells).
   Every sum is taken in the same order however the tasks are shared, so one thread or two give
   the same bits (tests/test_assembly.py).  A thread that takes a task waits only for tasks
   already taken, so the calling thread finishes alone where the worker never comes. */

typedef struct {
    Arena mem;
    Evals ev;
    int nblk, nhyy, nKb, nsc;
    /* per key: scatter of its Hessian input's nonzeros into Kb */
    int *hptr, *hpos;
    /* H_YY entries used (e <= f): nonzero index, row offsets in Jd, block offset in Kb, sizes */
    int *hy_nz, *hy_a, *hy_b, *hy_k, *hy_na, *hy_nb;
    /* blocks: evaluations e, f, offset in Kb, scatter list range */
    int *bk_e, *bk_f, *bk_k, *bk_ptr, *sc_local, *sc_out;
    /* each evaluation's rows of S by column (CSC over its local columns, rows ascending within
       a column): column pointers at cptr[ev_cptr[e]], entries (row, value) crow / cval */
    int *ev_cptr, *cptr, *crow;
    double *cval;
    /* per block: its H_YY entries (ascending) hb_t[hb_ptr[b] ..], its H_C nonzeros (key, index
       into Hc[key]) hc_k / hc_i[hc_ptr[b] ..] */
    int *hb_ptr, *hb_t, *hc_ptr, *hc_k, *hc_i;
    /* H's entries [0, out_split) are the first half's.  contrib holds the scatter entries by H's
       entry, each entry's in ascending order of p: entry o's at optr[o] .. optr[o + 1], entry
       p at qpos[p] (nopt: H's entries with any); the Jacobians' scatter splits at jd_split */
    int *qpos, *optr, nopt, out_split, jd_split;
    double *Kb, *contrib, *W[2], *X[2];
} Plan;

/* The column form of each evaluation's rows of S (Plan.cptr, crow, cval).  0 if memory ran out. */
static int columns_take(Arena *A, Plan *P, int E) {
    Evals *V = &P->ev;
    long nc = 0, nnz = 0;
    for (int e = 0; e < E; e++) {
        const int *re = V->srow + V->ev_row[e];
        nc += V->ev_ncol[e] + 1;
        nnz += re[V->ev_nz[e]] - re[0];
    }
    P->ev_cptr = (int *)keep(A, malloc(sizeof(int) * (size_t)(E + 1)));
    P->cptr = (int *)keep(A, calloc((size_t)(nc > 0 ? nc : 1), sizeof(int)));
    P->crow = (int *)keep(A, malloc(sizeof(int) * (size_t)(nnz > 0 ? nnz : 1)));
    P->cval = (double *)keep(A, malloc(sizeof(double) * (size_t)(nnz > 0 ? nnz : 1)));
    if (A->failed) return 0;
    long c0 = 0, q0 = 0;
    for (int e = 0; e < E; e++) {
        int ne = V->ev_nz[e], ce = V->ev_ncol[e];
        const int *re = V->srow + V->ev_row[e];
        int *cp = P->cptr + c0;
        P->ev_cptr[e] = (int)c0;
        for (int p = re[0]; p < re[ne]; p++) cp[V->scol[p] + 1]++;
        cp[0] = (int)q0;
        for (int c = 0; c < ce; c++) cp[c + 1] += cp[c];
        /* rows in ascending order fill each column in ascending row order */
        for (int i = 0; i < ne; i++)
            for (int p = re[i]; p < re[i + 1]; p++) {
                int q = cp[V->scol[p]]++;
                P->crow[q] = i;
                P->cval[q] = V->sval[p];
            }
        for (int c = ce; c > 0; c--) cp[c] = cp[c - 1];
        cp[0] = (int)q0;
        c0 += ce + 1;
        q0 += re[ne] - re[0];
    }
    P->ev_cptr[E] = (int)c0;
    return 1;
}

/* counts (n + 1, counts[i + 1] on entry) into pointers, in place */
static void counts_to_ptr(int *ptr, int n) {
    for (int i = 0; i < n; i++) ptr[i + 1] += ptr[i];
}

/* The tasks' lists (Plan.hb_*, hc_*, qpos, optr and the splits).  0 if memory ran out or an entry
   lies outside every block. */
static int tasks_take(Arena *A, Plan *P, int nkeys) {
    int B = P->nblk, *of = (int *)malloc(sizeof(int) * (size_t)(P->nKb > 0 ? P->nKb : 1)), ok = 1;
    long nh = P->hptr[nkeys];
    P->hb_ptr = (int *)keep(A, calloc((size_t)B + 1, sizeof(int)));
    P->hb_t = (int *)keep(A, malloc(sizeof(int) * (size_t)(P->nhyy > 0 ? P->nhyy : 1)));
    P->hc_ptr = (int *)keep(A, calloc((size_t)B + 1, sizeof(int)));
    P->hc_k = (int *)keep(A, malloc(sizeof(int) * (size_t)(nh > 0 ? nh : 1)));
    P->hc_i = (int *)keep(A, malloc(sizeof(int) * (size_t)(nh > 0 ? nh : 1)));
    P->qpos = (int *)keep(A, malloc(sizeof(int) * (size_t)(P->nsc > 0 ? P->nsc : 1)));
    if (!of || A->failed) { free(of); return 0; }
    for (long i = 0; i < P->nKb; i++) of[i] = -1;
    for (int b = 0; b < B; b++) {  /* each block's region of Kb: M (nz_f, nz_e) */
        long size = (long)P->ev.ev_nz[P->bk_e[b]] * P->ev.ev_nz[P->bk_f[b]];
        for (long i = P->bk_k[b]; i < P->bk_k[b] + size; i++) of[i] = b;
    }
    for (int t = 0; t < P->nhyy && ok; t++) {
        if (of[P->hy_k[t]] < 0) ok = 0; else P->hb_ptr[of[P->hy_k[t]] + 1]++;
    }
    for (int k = 0; k < nkeys && ok; k++)
        for (int p = P->hptr[k]; p < P->hptr[k + 1]; p++) {
            if (of[P->hpos[p]] < 0) { ok = 0; break; }
            P->hc_ptr[of[P->hpos[p]] + 1]++;
        }
    if (ok) {
        counts_to_ptr(P->hb_ptr, B);
        counts_to_ptr(P->hc_ptr, B);
        int *fill = (int *)malloc(sizeof(int) * (size_t)B);
        if (!fill) ok = 0;
        else {
            for (int b = 0; b < B; b++) fill[b] = P->hb_ptr[b];
            for (int t = 0; t < P->nhyy; t++) P->hb_t[fill[of[P->hy_k[t]]]++] = t;
            for (int b = 0; b < B; b++) fill[b] = P->hc_ptr[b];
            for (int k = 0; k < nkeys; k++)
                for (int p = P->hptr[k]; p < P->hptr[k + 1]; p++) {
                    int q = fill[of[P->hpos[p]]]++;
                    P->hc_k[q] = k;
                    P->hc_i[q] = p;
                }
            free(fill);
        }
    }
    free(of);
    if (!ok) return 0;
    /* H's entries split where about half the scatter entries lie on each side */
    int maxo = 0;
    for (int p = 0; p < P->nsc; p++) if (P->sc_out[p] + 1 > maxo) maxo = P->sc_out[p] + 1;
    P->nopt = maxo;
    P->optr = (int *)keep(A, calloc((size_t)maxo + 1, sizeof(int)));
    if (A->failed) return 0;
    for (int p = 0; p < P->nsc; p++) P->optr[P->sc_out[p] + 1]++;
    counts_to_ptr(P->optr, maxo);
    P->out_split = maxo;
    for (int o = 0; o < maxo; o++)
        if (2L * P->optr[o + 1] >= P->nsc) { P->out_split = o + 1; break; }
    int *fill = (int *)malloc(sizeof(int) * (size_t)(maxo > 0 ? maxo : 1));
    if (!fill) return 0;
    for (int o = 0; o < maxo; o++) fill[o] = P->optr[o];
    for (int p = 0; p < P->nsc; p++) P->qpos[p] = fill[P->sc_out[p]]++;
    free(fill);
    P->jd_split = P->ev.jptr[nkeys] / 2;
    return 1;
}

/* a fused multiply-add dot product of W with the entries q0 .. q1 - 1 of a column of S_e, in
   order (one entry of X^T = S_e^T W, see hess_block) */
static inline double column_dot(const double *W, const int *crow, const double *cval, int q0, int q1) {
    double acc = 0.0;
    for (int q = q0; q < q1; q++) acc = __builtin_fma(W[crow[q]], cval[q], acc);
    return acc;
}

void unigait_hess_plan_free(void *handle) { plan_free(handle); }

/* sizes: nkeys, neval, nblk, nhyy, nJd, nKb, maxw, maxx, nsrow, nsnz, nsc.  Returns NULL if
   memory runs out. */
void *unigait_hess_plan_new(const int *sizes, const int *jptr, const int *jsrc, const int *jpos, const int *hptr,
                            const int *hpos, const int *hyy, const int *ev, const int *srow,
                            const int *scol, const double *sval, const int *bk, const int *bk_ptr,
                            const int *sc_local, const int *sc_out) {
    Plan *P = (Plan *)calloc(1, sizeof(Plan));
    if (!P) return NULL;
    Arena *A = &P->mem;
    int nkeys = sizes[0], E = sizes[1], B = sizes[2], h = sizes[3], nsc = sizes[10];
    P->nblk = B; P->nhyy = h; P->nKb = sizes[5]; P->nsc = nsc;
    evals_take(A, &P->ev, nkeys, E, sizes[4], sizes[8], sizes[9], jptr, jsrc, jpos, ev, srow, scol, sval);
    P->hptr = take_int(A, hptr, nkeys + 1);
    P->hpos = take_int(A, hpos, hptr[nkeys]);
    /* hyy: six arrays of h side by side */
    P->hy_nz = take_int(A, hyy, h); P->hy_a = take_int(A, hyy + h, h); P->hy_b = take_int(A, hyy + 2 * h, h);
    P->hy_k = take_int(A, hyy + 3 * h, h); P->hy_na = take_int(A, hyy + 4 * h, h); P->hy_nb = take_int(A, hyy + 5 * h, h);
    P->bk_e = take_int(A, bk, B); P->bk_f = take_int(A, bk + B, B); P->bk_k = take_int(A, bk + 2 * B, B);
    P->bk_ptr = take_int(A, bk_ptr, B + 1);
    P->sc_local = take_int(A, sc_local, nsc);
    P->sc_out = take_int(A, sc_out, nsc);
    P->Kb = take_double(A, NULL, P->nKb);
    P->contrib = take_double(A, NULL, nsc);
    for (int t = 0; t < 2; t++) {
        P->W[t] = take_double(A, NULL, sizes[6]);
        P->X[t] = take_double(A, NULL, sizes[7]);
    }
    if (A->failed || !columns_take(A, P, E) || !tasks_take(A, P, nkeys)) {
        unigait_hess_plan_free(P);
        return NULL;
    }
    return P;
}

/* Block b's task on thread t: its block M of K (H_C's entries, then K_ef += h J_e[r]^T J_f[s]
   over its H_YY entries, stored as M[b][a] += h J_f[s][b] J_e[r][a]), W = M S_f, X = S_e^T W,
   and X's entries into contrib where their entries of H sum them (Plan.qpos). */
static void hess_block(const Plan *P, int b, int t, const double *const *Hc, const double *hyy) {
    const double *Jd = P->ev.Jd;
    double *W = P->W[t], *X = P->X[t];
    int e = P->bk_e[b], f = P->bk_f[b];
    int ne = P->ev.ev_nz[e], nf = P->ev.ev_nz[f], ce = P->ev.ev_ncol[e], cf = P->ev.ev_ncol[f];
    double *M = P->Kb + P->bk_k[b];
    memset(M, 0, sizeof(double) * (size_t)ne * nf);
    for (int q = P->hc_ptr[b]; q < P->hc_ptr[b + 1]; q++) {
        int k = P->hc_k[q], p = P->hc_i[q];
        P->Kb[P->hpos[p]] = Hc[k][p - P->hptr[k]];
    }
    for (int q = P->hb_ptr[b]; q < P->hb_ptr[b + 1]; q++) {
        int s = P->hb_t[q];
        double hv = hyy[P->hy_nz[s]];
        if (hv == 0.0) continue;
        const double *Ja = Jd + P->hy_a[s], *Jb = Jd + P->hy_b[s];
        double *Ms = P->Kb + P->hy_k[s];
        int na = P->hy_na[s], nb = P->hy_nb[s];
        for (int j = 0; j < nb; j++) {
            double c = hv * Jb[j];
            if (c == 0.0) continue;
            double *Mj = Ms + (long)j * na;
            for (int a = 0; a < na; a++) Mj[a] += c * Ja[a];
        }
    }
    const int *rf = P->ev.srow + P->ev.ev_row[f];
    /* W^T (cf, ne): W^T[cl] += s M[j] over the entries (cl, s) of S_f's row j */
    memset(W, 0, sizeof(double) * (size_t)cf * ne);
    for (int j = 0; j < nf; j++) {
        const double *Mj = M + (long)j * ne;
        for (int p = rf[j]; p < rf[j + 1]; p++) {
            double s = P->ev.sval[p];
            double *Wc = W + (long)P->ev.scol[p] * ne;
            for (int i = 0; i < ne; i++) Wc[i] += s * Mj[i];
        }
    }
    /* X^T (cf, ce): X^T[cl][al] = sum_i W^T[cl][i] s over the entries (i, s) of S_e's column
       al, rows ascending (the terms of each sum in the order of S_e's rows, each a fused
       multiply-add; a term of w = 0 adds +-0 to a sum that starts at +0, the same bits as
       leaving it out, for finite S); of a diagonal block (X symmetric) only al <= cl, the
       upper triangle.  Every entry the scatter list reads is written, so X needs no clearing.
       (By rows, X^T[cl][al] += w s entry by entry, each sum waited on its last store.) */
    int diag = e == f;
    const int *cp = P->cptr + P->ev_cptr[e];
    int cl = 0;
    /* four columns of X^T's rows at a time: four independent sums per entry of S_e */
    for (; cl + 4 <= cf; cl += 4) {
        const double *W0 = W + (long)cl * ne, *W1 = W0 + ne, *W2 = W1 + ne, *W3 = W2 + ne;
        double *X0 = X + (long)cl * ce, *X1 = X0 + ce, *X2 = X1 + ce, *X3 = X2 + ce;
        int na = diag ? cl + 1 : ce;
        for (int al = 0; al < na; al++) {
            double a0 = 0.0, a1 = 0.0, a2 = 0.0, a3 = 0.0;
            for (int q = cp[al]; q < cp[al + 1]; q++) {
                int i = P->crow[q];
                double v = P->cval[q];
                a0 = __builtin_fma(W0[i], v, a0);
                a1 = __builtin_fma(W1[i], v, a1);
                a2 = __builtin_fma(W2[i], v, a2);
                a3 = __builtin_fma(W3[i], v, a3);
            }
            X0[al] = a0; X1[al] = a1; X2[al] = a2; X3[al] = a3;
        }
        if (diag)  /* the rest of the upper triangle of rows cl + 1 .. cl + 3 */
            for (int r = 1; r < 4; r++)
                for (int al = cl + 1; al <= cl + r; al++)
                    X0[(long)r * ce + al] = column_dot(W0 + (long)r * ne, P->crow, P->cval, cp[al], cp[al + 1]);
    }
    for (; cl < cf; cl++) {
        const double *Wc = W + (long)cl * ne;
        double *Xc = X + (long)cl * ce;
        int na = diag ? cl + 1 : ce;
        for (int al = 0; al < na; al++) Xc[al] = column_dot(Wc, P->crow, P->cval, cp[al], cp[al + 1]);
    }
    for (int p = P->bk_ptr[b]; p < P->bk_ptr[b + 1]; p++) P->contrib[P->qpos[p]] = X[P->sc_local[p]];
}

typedef void (*pool_fn)(void *arg, int thread);
typedef void (*pool_run_fn)(pool_fn fn, void *arg, int threads);

/* one call's state: its inputs, the next task and the tasks done (see the section's comment) */
typedef struct {
    Plan *P;
    const double *const *J, *const *Hc;
    const double *hyy;
    double *out;
    int nout, ntask, next, jd_done, blocks_done;
} HessRun;

static void wait_for(const int *count, int n) {
    while (__atomic_load_n(count, __ATOMIC_ACQUIRE) < n) cpu_relax();
}

static void hess_tasks(void *arg, int t) {
    HessRun *R = (HessRun *)arg;
    Plan *P = R->P;
    int B = P->nblk;
    for (;;) {
        int task = __atomic_fetch_add(&R->next, 1, __ATOMIC_ACQ_REL);
        if (task >= R->ntask) return;
        if (task < 2) {  /* the Jacobians into Jd, half of the scatter */
            Evals *V = &P->ev;
            int lo = task ? P->jd_split : 0, hi = task ? V->jptr[V->nkeys] : P->jd_split;
            for (int k = 0; k < V->nkeys; k++) {
                const double *src = R->J[k];
                int p0 = V->jptr[k] > lo ? V->jptr[k] : lo, p1 = V->jptr[k + 1] < hi ? V->jptr[k + 1] : hi;
                for (int p = p0; p < p1; p++) V->Jd[V->jpos[p]] = src[V->jsrc[p]];
            }
            __atomic_add_fetch(&R->jd_done, 1, __ATOMIC_RELEASE);
        } else if (task < 2 + B) {
            wait_for(&R->jd_done, 2);
            hess_block(P, task - 2, t, R->Hc, R->hyy);
            __atomic_add_fetch(&R->blocks_done, 1, __ATOMIC_RELEASE);
        } else {  /* half of H's entries, each one's contributions in ascending order */
            wait_for(&R->blocks_done, B);
            int half = task - 2 - B;
            int o0 = half ? P->out_split : 0, o1 = half ? R->nout : P->out_split;
            for (int o = o0; o < o1; o++) {  /* (one sum per entry, read in order) */
                double sum = 0.0;
                if (o < P->nopt)
                    for (int q = P->optr[o]; q < P->optr[o + 1]; q++) sum += P->contrib[q];
                R->out[o] = sum;
            }
        }
    }
}

/* J[k], Hc[k]: the nonzeros of key k's Jacobian and Hessian inputs; hyy: H_YY's nonzeros;
   out: H's upper triangle's nonzeros (the plan's pattern); run: the pool runner (NULL: none),
   threads: 1 or 2. */
void unigait_hess_assemble(void *handle, const double *const *J, const double *const *Hc,
                           const double *hyy, double *out, int nout, void *run, int threads) {
    Plan *P = (Plan *)handle;
    HessRun R = {P, J, Hc, hyy, out, nout, P->nblk + 4, 0, 0, 0};
    if (run && threads > 1) ((pool_run_fn)run)(hess_tasks, &R, 2);
    else hess_tasks(&R, 0);
}

/* ------------------------------------------------------------------ the Jacobian

       J = G_x + G_Y J_C S   (ng, nx),   the rows' Jacobian (G_x: the light rows' own)

   A row of G_Y has a few entries in the outputs of one or two evaluations.  For each (row,
   evaluation) pair: v = sum_y G_Y[r][y] J_e[y] (dense over Z_e), then v S_e over the local
   columns, added into the row's nonzeros by a precomputed scatter list.  The Jacobian layout Jd
   and the rows of S are as above. */

typedef struct {
    Arena mem;
    Evals ev;
    int npair, ngx;
    int *gx_in, *gx_out, *pr_e, *pr_gptr, *gy_nz, *gy_joff, *pr_sptr, *sc_local, *sc_out;
    double *v, *acc;
} JPlan;

void unigait_jac_plan_free(void *handle) { plan_free(handle); }

/* sizes: nkeys, npair, nJd, maxz, maxc, neval, nsrow, nsnz, ngy, nsc, ngx.  pairs: pr_e (npair),
   pr_gptr (npair + 1), pr_sptr (npair + 1) side by side; gy: gy_nz, gy_joff (ngy each); gx: gx_in,
   gx_out (ngx each): the G_x nonzeros copied and where each goes in the output (a plan of some
   of the rows, ``JacobianPlan.of_rows``, copies those in its rows). */
void *unigait_jac_plan_new(const int *sizes, const int *jptr, const int *jsrc, const int *jpos,
                           const int *gx, const int *pairs,
                           const int *gy, const int *ev, const int *srow, const int *scol,
                           const double *sval, const int *sc_local, const int *sc_out) {
    JPlan *P = (JPlan *)calloc(1, sizeof(JPlan));
    if (!P) return NULL;
    Arena *A = &P->mem;
    int n = sizes[1], ngy = sizes[8], nsc = sizes[9];
    P->npair = n; P->ngx = sizes[10];
    evals_take(A, &P->ev, sizes[0], sizes[5], sizes[2], sizes[6], sizes[7], jptr, jsrc, jpos, ev, srow, scol, sval);
    P->gx_in = take_int(A, gx, P->ngx);
    P->gx_out = take_int(A, gx + P->ngx, P->ngx);
    P->pr_e = take_int(A, pairs, n); P->pr_gptr = take_int(A, pairs + n, n + 1);
    P->pr_sptr = take_int(A, pairs + 2 * n + 1, n + 1);
    P->gy_nz = take_int(A, gy, ngy); P->gy_joff = take_int(A, gy + ngy, ngy);
    P->sc_local = take_int(A, sc_local, nsc);
    P->sc_out = take_int(A, sc_out, nsc);
    P->v = take_double(A, NULL, sizes[3]);
    P->acc = take_double(A, NULL, sizes[4]);
    if (A->failed) {
        unigait_jac_plan_free(P);
        return NULL;
    }
    return P;
}

/* J[k]: key k's Jacobian input's nonzeros; gx, gy: G_x's and G_Y's; out: J's (the plan's pattern) */
void unigait_jac_assemble(void *handle, const double *const *J, const double *gx, const double *gy,
                          double *out, int nout) {
    JPlan *P = (JPlan *)handle;
    double *Jd = P->ev.Jd, *v = P->v, *acc = P->acc;
    evals_scatter(&P->ev, J);
    memset(out, 0, sizeof(double) * (size_t)nout);
    for (int p = 0; p < P->ngx; p++) out[P->gx_out[p]] = gx[P->gx_in[p]];
    for (int q = 0; q < P->npair; q++) {
        int e = P->pr_e[q], ne = P->ev.ev_nz[e], ce = P->ev.ev_ncol[e];
        const int *re = P->ev.srow + P->ev.ev_row[e];
        memset(v, 0, sizeof(double) * (size_t)ne);
        for (int t = P->pr_gptr[q]; t < P->pr_gptr[q + 1]; t++) {
            double g = gy[P->gy_nz[t]];
            const double *Jr = Jd + P->gy_joff[t];
            for (int i = 0; i < ne; i++) v[i] += g * Jr[i];
        }
        memset(acc, 0, sizeof(double) * (size_t)ce);
        for (int i = 0; i < ne; i++) {
            if (v[i] == 0.0) continue;
            for (int p = re[i]; p < re[i + 1]; p++) acc[P->ev.scol[p]] += v[i] * P->ev.sval[p];
        }
        for (int p = P->pr_sptr[q]; p < P->pr_sptr[q + 1]; p++) out[P->sc_out[p]] += acc[P->sc_local[p]];
    }
}
