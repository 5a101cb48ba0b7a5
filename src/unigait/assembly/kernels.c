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
   takes a fraction of the time (README, Benchmarks).

   Layouts (all offsets in doubles):
     Jd   the evaluations' Jacobians, dense, row-major: J_e at joff[e], (ny_e, nz_e);
     Kb   the blocks, dense: block b at koff[b] as M (nz_f, nz_e), M[j][i] = K_ef[i][j]
          (for a diagonal block M = K_ee);
     S    per evaluation, the rows of S_e as CSR over the local columns of x they touch: row
          pointers srow[ev_row[e] .. ev_row[e] + nz_e] into the entries scol / sval (local
          column, value). */

#include <stdlib.h>
#include <string.h>

typedef struct {
    int nkeys, neval, nblk, nhyy, nJd, nKb, maxw, maxx;
    /* per key: scatter of its Jacobian input's nonzeros (those of the rows used, jsrc) into Jd,
       and of its Hessian input's into Kb */
    int *jptr, *jsrc, *jpos, *hptr, *hpos;
    /* H_YY entries used (e <= f): nonzero index, row offsets in Jd, block offset in Kb, sizes */
    int *hy_nz, *hy_a, *hy_b, *hy_k, *hy_na, *hy_nb;
    /* evaluations: nz, local columns, first row in srow */
    int *ev_nz, *ev_ncol, *ev_row;
    int *srow, *scol;
    double *sval;
    /* blocks: evaluations e, f, offset in Kb, scatter list range */
    int *bk_e, *bk_f, *bk_k, *bk_ptr, *sc_local, *sc_out;
    double *Jd, *Kb, *W, *X;
} Plan;

static int *copy_int(const int *src, long n) {
    int *p = (int *)malloc(sizeof(int) * (size_t)(n > 0 ? n : 1));
    if (p && n > 0) memcpy(p, src, sizeof(int) * (size_t)n);
    return p;
}

static double *copy_double(const double *src, long n) {
    double *p = (double *)malloc(sizeof(double) * (size_t)(n > 0 ? n : 1));
    if (p && n > 0) memcpy(p, src, sizeof(double) * (size_t)n);
    return p;
}

/* sizes: nkeys, neval, nblk, nhyy, nJd, nKb, maxw, maxx, nsrow, nsnz, nsc.  Returns NULL if
   memory runs out. */
void *unigait_hess_plan_new(const int *sizes, const int *jptr, const int *jsrc, const int *jpos, const int *hptr,
                            const int *hpos, const int *hyy, const int *ev, const int *srow,
                            const int *scol, const double *sval, const int *bk, const int *bk_ptr,
                            const int *sc_local, const int *sc_out) {
    Plan *P = (Plan *)calloc(1, sizeof(Plan));
    if (!P) return NULL;
    P->nkeys = sizes[0]; P->neval = sizes[1]; P->nblk = sizes[2]; P->nhyy = sizes[3];
    P->nJd = sizes[4]; P->nKb = sizes[5]; P->maxw = sizes[6]; P->maxx = sizes[7];
    int nsrow = sizes[8], nsnz = sizes[9], nsc = sizes[10], h = P->nhyy, E = P->neval, B = P->nblk;
    P->jptr = copy_int(jptr, P->nkeys + 1);
    P->jsrc = copy_int(jsrc, jptr[P->nkeys]);
    P->jpos = copy_int(jpos, jptr[P->nkeys]);
    P->hptr = copy_int(hptr, P->nkeys + 1);
    P->hpos = copy_int(hpos, hptr[P->nkeys]);
    /* hyy: six arrays of h side by side */
    P->hy_nz = copy_int(hyy, h); P->hy_a = copy_int(hyy + h, h); P->hy_b = copy_int(hyy + 2 * h, h);
    P->hy_k = copy_int(hyy + 3 * h, h); P->hy_na = copy_int(hyy + 4 * h, h); P->hy_nb = copy_int(hyy + 5 * h, h);
    P->ev_nz = copy_int(ev, E); P->ev_ncol = copy_int(ev + E, E); P->ev_row = copy_int(ev + 2 * E, E);
    P->srow = copy_int(srow, nsrow);
    P->scol = copy_int(scol, nsnz);
    P->sval = copy_double(sval, nsnz);
    P->bk_e = copy_int(bk, B); P->bk_f = copy_int(bk + B, B); P->bk_k = copy_int(bk + 2 * B, B);
    P->bk_ptr = copy_int(bk_ptr, B + 1);
    P->sc_local = copy_int(sc_local, nsc);
    P->sc_out = copy_int(sc_out, nsc);
    P->Jd = (double *)calloc((size_t)(P->nJd > 0 ? P->nJd : 1), sizeof(double));
    P->Kb = (double *)calloc((size_t)(P->nKb > 0 ? P->nKb : 1), sizeof(double));
    P->W = (double *)calloc((size_t)(P->maxw > 0 ? P->maxw : 1), sizeof(double));
    P->X = (double *)calloc((size_t)(P->maxx > 0 ? P->maxx : 1), sizeof(double));
    if (!P->jptr || !P->jsrc || !P->jpos || !P->hptr || !P->hpos || !P->hy_nz || !P->hy_a || !P->hy_b || !P->hy_k
        || !P->hy_na || !P->hy_nb || !P->ev_nz || !P->ev_ncol || !P->ev_row || !P->srow || !P->scol
        || !P->sval || !P->bk_e || !P->bk_f || !P->bk_k || !P->bk_ptr || !P->sc_local || !P->sc_out
        || !P->Jd || !P->Kb || !P->W || !P->X) {
        extern void unigait_hess_plan_free(void *);
        unigait_hess_plan_free(P);
        return NULL;
    }
    return P;
}

void unigait_hess_plan_free(void *handle) {
    Plan *P = (Plan *)handle;
    if (!P) return;
    int *ints[] = {P->jptr, P->jsrc, P->jpos, P->hptr, P->hpos, P->hy_nz, P->hy_a, P->hy_b, P->hy_k, P->hy_na,
                   P->hy_nb, P->ev_nz, P->ev_ncol, P->ev_row, P->srow, P->scol, P->bk_e, P->bk_f,
                   P->bk_k, P->bk_ptr, P->sc_local, P->sc_out};
    for (size_t i = 0; i < sizeof(ints) / sizeof(ints[0]); i++) free(ints[i]);
    free(P->sval); free(P->Jd); free(P->Kb); free(P->W); free(P->X);
    free(P);
}

/* J[k], Hc[k]: the nonzeros of key k's Jacobian and Hessian inputs; hyy: H_YY's nonzeros;
   out: H's upper triangle's nonzeros (the plan's pattern). */
void unigait_hess_assemble(void *handle, const double *const *J, const double *const *Hc,
                           const double *hyy, double *out, int nout) {
    Plan *P = (Plan *)handle;
    double *Jd = P->Jd, *Kb = P->Kb, *W = P->W, *X = P->X;
    /* Jd's entries outside the Jacobians' patterns, or in rows not used, stay zero from the
       plan's calloc */
    for (int k = 0; k < P->nkeys; k++) {
        const double *src = J[k];
        for (int p = P->jptr[k]; p < P->jptr[k + 1]; p++) Jd[P->jpos[p]] = src[P->jsrc[p]];
    }
    memset(Kb, 0, sizeof(double) * (size_t)P->nKb);
    for (int k = 0; k < P->nkeys; k++) {
        const double *src = Hc[k];
        for (int p = P->hptr[k]; p < P->hptr[k + 1]; p++) Kb[P->hpos[p]] = src[p - P->hptr[k]];
    }
    /* K_ef += h J_e[r]^T J_f[s], stored as M[b][a] += h J_f[s][b] J_e[r][a] */
    for (int t = 0; t < P->nhyy; t++) {
        double h = hyy[P->hy_nz[t]];
        if (h == 0.0) continue;
        const double *Ja = Jd + P->hy_a[t], *Jb = Jd + P->hy_b[t];
        double *M = Kb + P->hy_k[t];
        int na = P->hy_na[t], nb = P->hy_nb[t];
        for (int b = 0; b < nb; b++) {
            double c = h * Jb[b];
            if (c == 0.0) continue;
            double *Mb = M + (long)b * na;
            for (int a = 0; a < na; a++) Mb[a] += c * Ja[a];
        }
    }
    memset(out, 0, sizeof(double) * (size_t)nout);
    for (int b = 0; b < P->nblk; b++) {
        int e = P->bk_e[b], f = P->bk_f[b];
        int ne = P->ev_nz[e], nf = P->ev_nz[f], ce = P->ev_ncol[e], cf = P->ev_ncol[f];
        const double *M = Kb + P->bk_k[b];
        const int *rf = P->srow + P->ev_row[f], *re = P->srow + P->ev_row[e];
        /* W^T (cf, ne): W^T[cl] += s M[j] over the entries (cl, s) of S_f's row j */
        memset(W, 0, sizeof(double) * (size_t)cf * ne);
        for (int j = 0; j < nf; j++) {
            const double *Mj = M + (long)j * ne;
            for (int p = rf[j]; p < rf[j + 1]; p++) {
                double s = P->sval[p];
                double *Wc = W + (long)P->scol[p] * ne;
                for (int i = 0; i < ne; i++) Wc[i] += s * Mj[i];
            }
        }
        /* X^T (cf, ce): X^T[cl][al] += W^T[cl][i] s over the entries (al, s) of S_e's row i; of a
           diagonal block (X symmetric) only al <= cl, the upper triangle (a row's local columns
           ascend, as x's do) */
        memset(X, 0, sizeof(double) * (size_t)cf * ce);
        int diag = e == f;
        for (int cl = 0; cl < cf; cl++) {
            const double *Wc = W + (long)cl * ne;
            double *Xc = X + (long)cl * ce;
            for (int i = 0; i < ne; i++) {
                double w = Wc[i];
                if (w == 0.0) continue;
                for (int p = re[i]; p < re[i + 1]; p++) {
                    if (diag && P->scol[p] > cl) break;
                    Xc[P->scol[p]] += w * P->sval[p];
                }
            }
        }
        for (int p = P->bk_ptr[b]; p < P->bk_ptr[b + 1]; p++) out[P->sc_out[p]] += X[P->sc_local[p]];
    }
}

/* ------------------------------------------------------------------ the Jacobian

       J = G_x + G_Y J_C S   (ng, nx),   the rows' Jacobian (G_x: the light rows' own)

   A row of G_Y has a few entries in the outputs of one or two evaluations.  For each (row,
   evaluation) pair: v = sum_y G_Y[r][y] J_e[y] (dense over Z_e), then v S_e over the local
   columns, added into the row's nonzeros by a precomputed scatter list.  The Jacobian layout Jd
   and the rows of S are as above. */

typedef struct {
    int nkeys, npair, nJd, maxz, maxc, ngx;
    int *jptr, *jsrc, *jpos, *gx_out;
    int *pr_e, *pr_gptr, *gy_nz, *gy_joff, *pr_sptr, *sc_local, *sc_out;
    int *ev_nz, *ev_ncol, *ev_row, *srow, *scol;
    double *sval, *Jd, *v, *acc;
} JPlan;

void unigait_jac_plan_free(void *handle) {
    JPlan *P = (JPlan *)handle;
    if (!P) return;
    int *ints[] = {P->jptr, P->jsrc, P->jpos, P->gx_out, P->pr_e, P->pr_gptr, P->gy_nz, P->gy_joff, P->pr_sptr, P->sc_local,
                   P->sc_out, P->ev_nz, P->ev_ncol, P->ev_row, P->srow, P->scol};
    for (size_t i = 0; i < sizeof(ints) / sizeof(ints[0]); i++) free(ints[i]);
    free(P->sval); free(P->Jd); free(P->v); free(P->acc);
    free(P);
}

/* sizes: nkeys, npair, nJd, maxz, maxc, neval, nsrow, nsnz, ngy, nsc, ngx.  pairs: pr_e (npair),
   pr_gptr (npair + 1), pr_sptr (npair + 1) side by side; gy: gy_nz, gy_joff (ngy each); gx_out:
   where G_x's nonzeros go in the output. */
void *unigait_jac_plan_new(const int *sizes, const int *jptr, const int *jsrc, const int *jpos,
                           const int *gx_out, const int *pairs,
                           const int *gy, const int *ev, const int *srow, const int *scol,
                           const double *sval, const int *sc_local, const int *sc_out) {
    JPlan *P = (JPlan *)calloc(1, sizeof(JPlan));
    if (!P) return NULL;
    P->nkeys = sizes[0]; P->npair = sizes[1]; P->nJd = sizes[2]; P->maxz = sizes[3]; P->maxc = sizes[4];
    int E = sizes[5], nsrow = sizes[6], nsnz = sizes[7], ngy = sizes[8], nsc = sizes[9], n = P->npair;
    P->ngx = sizes[10];
    P->jptr = copy_int(jptr, P->nkeys + 1);
    P->jsrc = copy_int(jsrc, jptr[P->nkeys]);
    P->jpos = copy_int(jpos, jptr[P->nkeys]);
    P->gx_out = copy_int(gx_out, P->ngx);
    P->pr_e = copy_int(pairs, n); P->pr_gptr = copy_int(pairs + n, n + 1); P->pr_sptr = copy_int(pairs + 2 * n + 1, n + 1);
    P->gy_nz = copy_int(gy, ngy); P->gy_joff = copy_int(gy + ngy, ngy);
    P->ev_nz = copy_int(ev, E); P->ev_ncol = copy_int(ev + E, E); P->ev_row = copy_int(ev + 2 * E, E);
    P->srow = copy_int(srow, nsrow);
    P->scol = copy_int(scol, nsnz);
    P->sval = copy_double(sval, nsnz);
    P->sc_local = copy_int(sc_local, nsc);
    P->sc_out = copy_int(sc_out, nsc);
    P->Jd = (double *)calloc((size_t)(P->nJd > 0 ? P->nJd : 1), sizeof(double));
    P->v = (double *)calloc((size_t)(P->maxz > 0 ? P->maxz : 1), sizeof(double));
    P->acc = (double *)calloc((size_t)(P->maxc > 0 ? P->maxc : 1), sizeof(double));
    if (!P->jptr || !P->jsrc || !P->jpos || !P->gx_out || !P->pr_e || !P->pr_gptr || !P->pr_sptr || !P->gy_nz || !P->gy_joff
        || !P->ev_nz || !P->ev_ncol || !P->ev_row || !P->srow || !P->scol || !P->sval || !P->sc_local
        || !P->sc_out || !P->Jd || !P->v || !P->acc) {
        unigait_jac_plan_free(P);
        return NULL;
    }
    return P;
}

/* J[k]: key k's Jacobian input's nonzeros; gx, gy: G_x's and G_Y's; out: J's (the plan's pattern) */
void unigait_jac_assemble(void *handle, const double *const *J, const double *gx, const double *gy,
                          double *out, int nout) {
    JPlan *P = (JPlan *)handle;
    double *Jd = P->Jd, *v = P->v, *acc = P->acc;
    for (int k = 0; k < P->nkeys; k++) {
        const double *src = J[k];
        for (int p = P->jptr[k]; p < P->jptr[k + 1]; p++) Jd[P->jpos[p]] = src[P->jsrc[p]];
    }
    memset(out, 0, sizeof(double) * (size_t)nout);
    for (int p = 0; p < P->ngx; p++) out[P->gx_out[p]] = gx[p];
    for (int q = 0; q < P->npair; q++) {
        int e = P->pr_e[q], ne = P->ev_nz[e], ce = P->ev_ncol[e];
        const int *re = P->srow + P->ev_row[e];
        memset(v, 0, sizeof(double) * (size_t)ne);
        for (int t = P->pr_gptr[q]; t < P->pr_gptr[q + 1]; t++) {
            double g = gy[P->gy_nz[t]];
            const double *Jr = Jd + P->gy_joff[t];
            for (int i = 0; i < ne; i++) v[i] += g * Jr[i];
        }
        memset(acc, 0, sizeof(double) * (size_t)ce);
        for (int i = 0; i < ne; i++) {
            if (v[i] == 0.0) continue;
            for (int p = re[i]; p < re[i + 1]; p++) acc[P->scol[p]] += v[i] * P->sval[p];
        }
        for (int p = P->pr_sptr[q]; p < P->pr_sptr[q + 1]; p++) out[P->sc_out[p]] += acc[P->sc_local[p]];
    }
}
