/* unigait's linear solver for IPOPT's KKT systems, behind the MA27 calling convention.

   IPOPT hands its linear solver the augmented system of an interior-point iteration, in four
   blocks in this order (IpStdAugSystemSolver):

       [ W + Dx      .       Jc^T     Jd^T ]   x   (nx)  primal variables
       [   .        Ds        .       -I   ]   s   (nd)  slacks of the inequality rows
       [  Jc         .      -dc I      .   ]   c   (nc)  equality rows
       [  Jd        -I        .      -dd I ]   d   (nd)  inequality rows

   A gait's NLP has 7 to 40 times as many inequality rows as variables (joint, torque, contact,
   ZMP and clearance limits at every node), so this matrix is 16 to 38 times as large as the
   system that matters.  Eliminating each slack and its row first (two 1x1 pivots: Ds > 0, then
   -dd - 1/Ds < 0) leaves the condensed matrix

       M = [ W + Dx + Jd^T E Jd   Jc^T ]     E = diag(1 / (dd + 1/Ds)) > 0
           [        Jc           -dc I ]

   of nx + nc rows.  Its variables are spline coefficients, each acting over a few sections of
   the trajectory, so ordered by reverse Cuthill-McKee M is banded; each equality row is moved
   to just after the last of its variables, so that its pivot is the Schur complement of a
   Hessian block and has the sign of a negative eigenvalue, and M is factored as L D L^T inside
   its envelope, where all the fill of that order lies.  The rows of the inequality limits of one
   node share their columns: Jd^T E Jd is gathered a group of such rows at a time.

   No pivoting, but for one case: a pivot that cancels (to 1e-12 of its terms) where the next
   row is coupled to it, as a direction of no curvature that an equality row after it fixes,
   takes a 2x2 pivot with that row (D has 1x1 and 2x2 blocks; the envelope starts a column
   early, for the fill this adds).  Any other cancelled pivot is reported as singular (dependent
   equality rows, as the kick's), for IPOPT to regularise the matrix and factorise it again.
   The inertia is the slacks' nd positive and the rows' nd negative pivots plus D's (Sylvester's
   law of inertia).  The condensed factor loses digits where an active row's E reaches 1/mu:
   IPOPT's iterative refinement against its full system recovers them (unigait.linsol.IPOPT).

   The entry points have MA27's names and arguments (ma27id_, ma27ad_, ma27bd_, ma27cd_), so that
   IPOPT loads them with `linear_solver ma27` and `hsllib <this library>`.  The factor is kept
   here, not in IPOPT's work arrays: a handle is written into IKEEP (analysis) and IW
   (factorisation).  Matrices of any other block structure are refused at the analysis
   (IFLAG -1): IPOPT stops with an error, and unigait solves again with MUMPS.  IPOPT's
   restoration phase reduces its systems to the original problem's blocks before they come
   here. */

#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "../spin.h"

#define MAGIC 0x756e6967
/* analyses kept at once, the oldest given up first: IPOPT analyses once per solve (its
   restoration phase uses the same analysis), and a process runs one solve at a time (the
   table is not thread-safe) */
#define SLOTS 4
#define SINGULAR_TOL 1e-12
/* rows of the factor computed together, left of their block (ldl_block): their L D side by
   side in one vector (vrow) */
#define BLOCK 8
/* columns of a tile of block_ld_wait: the rows of L it reads at once */
#define TILE 4
/* zeros after each row of the envelope: sums over a row run in whole vectors of this many */
#define PAD 8

enum { K_M, K_MDIAG, K_SS, K_DD, K_SD, K_JD };

typedef struct {
    int used;
    unsigned long stamp;
    int nx, nd, nc, m;   /* the blocks' sizes; m = nx + nc, the condensed matrix's */
    unsigned char *kind;  /* per triplet, during the analysis */
    long *tgt;            /* per triplet, during the analysis: index into its array below */
    int *jd_ptr, *jd_col; /* Jd by row; columns as new M indices, descending */
    double *val;          /* one array: jd_val (nslot), kss, kdd, ksd (nd each), env, diag (m) */
    double *jd_val, *kss, *kdd, *ksd, *env, *diag, *pd;
    long nval;            /* val's size; each factorisation clears it, then val[dst[k]] += a[k] in */
    int *dst;             /* the triplets' order (repeated triplets of one slot summed in that order) */
    int ngroup, *g_ptr, *g_rows; /* rows with the same columns: rows g_rows[g_ptr[g] .. g_ptr[g + 1]) */
    int *iperm;           /* iperm[old M index] = new index */
    int *first;           /* first column of row i of the envelope (new order) */
    long *rowstart;       /* row i's strict lower part: env[rowstart[i] .. + i - first[i]) */
    long envsize;
    double *work, *lwork, *buf; /* lwork: each thread's BLOCK rows of L D (factor) */
    double *twork;        /* each thread's BLOCK rows of L D by column, side by side (block_ld_wait) */
    double *zeros;        /* m of them (block_ld_wait) */
    unsigned char *blk;   /* D's blocks: 0 a 1x1 pivot, 1 and 2 the rows of a 2x2 one */
    double *offd;         /* a 2x2 block's off-diagonal, at its first row */
    double *dinv;         /* 1 / D at a 1x1 pivot (L's rows from L D: products, not divisions) */
    int blocks;           /* 2x2 pivots in the last factorisation */
    int n, nz;            /* the analysed matrix's order and triplets, */
    int *irn, *icn;       /* and the triplets themselves (a later solve of the same structure reuses it) */
} State;

static State slots[SLOTS];
static unsigned long clock_ = 0;
static char last_error[256] = "";
static int refusals = 0;

/* the last refusal's reason, and how many matrices were refused (analyses and factorisations
   without one): unigait solves again with MUMPS where a solve's count grew */
const char *unigait_condensed_error(void) { return last_error; }
int unigait_condensed_refusals(void) { return refusals; }

static void release(State *st) {
    free(st->kind); free(st->tgt); free(st->jd_ptr); free(st->jd_col); free(st->val); free(st->pd);
    free(st->dst); free(st->g_ptr); free(st->g_rows);
    free(st->iperm); free(st->first); free(st->rowstart); free(st->work); free(st->lwork); free(st->twork); free(st->zeros); free(st->buf); free(st->blk); free(st->offd); free(st->dinv);
    free(st->irn); free(st->icn);
    memset(st, 0, sizeof(*st));
}

static int new_slot(void) {
    int best = 0;
    for (int i = 0; i < SLOTS; i++) {
        if (!slots[i].used) { best = i; goto found; }
        if (slots[i].stamp < slots[best].stamp) best = i;
    }
    release(&slots[best]); /* the oldest analysis: IPOPT has long finished with it */
found:
    slots[best].used = 1;
    slots[best].stamp = ++clock_;
    return best;
}

/* the slot holding an analysis of exactly this structure (n, nz, irn, icn), or -1: IPOPT
   analyses once per solve, and a re-plan on the same NLP hands over the same triplets (the
   analysis, with its ordering, is about 2 ms of the dynamic step's re-plan) */
static int same_structure(int n, int nz, const int *irn, const int *icn) {
    for (int i = 0; i < SLOTS; i++) {
        const State *st = &slots[i];
        if (st->used && st->irn && st->n == n && st->nz == nz && memcmp(st->irn, irn, sizeof(int) * nz) == 0
            && memcmp(st->icn, icn, sizeof(int) * nz) == 0)
            return i;
    }
    return -1;
}

static State *lookup(const int *h) {
    if (h[0] != MAGIC || h[1] < 0 || h[1] >= SLOTS) return NULL;
    State *st = &slots[h[1]];
    return st->used && (int)(st->stamp & 0x3fffffff) == h[2] ? st : NULL;
}

static void put_handle(int *h, int slot) {
    h[0] = MAGIC; h[1] = slot; h[2] = (int)(slots[slot].stamp & 0x3fffffff);
}

static int fail(int *info, const char *msg) {
    strncpy(last_error, msg, sizeof(last_error) - 1);
    refusals++;
    info[0] = -1;
    return -1;
}

/* a CSR structure (ptr of n + 1, idx) from (row, value) pairs; idx in the pairs' order */
static void csr(int n, long count, const int *row, const int *val, int **ptr_out, int **idx_out) {
    int *ptr = calloc(n + 1, sizeof(int)), *idx = malloc(sizeof(int) * (count + 1));
    for (long e = 0; e < count; e++) ptr[row[e] + 1]++;
    for (int i = 0; i < n; i++) ptr[i + 1] += ptr[i];
    int *at = malloc(sizeof(int) * (n + 1));
    memcpy(at, ptr, sizeof(int) * (n + 1));
    for (long e = 0; e < count; e++) idx[at[row[e]]++] = val[e];
    free(at);
    *ptr_out = ptr; *idx_out = idx;
}

/* reverse Cuthill-McKee over every component; order[k] = old index */
static void rcm(int m, const int *ptr, const int *adj, int *order) {
    int *deg = malloc(sizeof(int) * m), *level = malloc(sizeof(int) * m), *seen = calloc(m, sizeof(int));
    int *queue = malloc(sizeof(int) * m);
    for (int i = 0; i < m; i++) { deg[i] = ptr[i + 1] - ptr[i]; level[i] = -1; }
    int done = 0, scan = 0;
    while (done < m) {
        while (seen[scan]) scan++;
        int root = scan;
        for (int i = scan; i < m; i++)
            if (!seen[i] && deg[i] < deg[root]) root = i;
        /* a pseudo-peripheral root: the least-degree node of the last BFS level, while the
           eccentricity grows */
        int ecc = -1;
        for (int pass = 0; pass < 8; pass++) {
            int head = 0, tail = 0, maxlev = 0;
            queue[tail++] = root; level[root] = 0;
            while (head < tail) {
                int u = queue[head++];
                for (int k = ptr[u]; k < ptr[u + 1]; k++)
                    if (!seen[adj[k]] && level[adj[k]] < 0) {
                        level[adj[k]] = level[u] + 1;
                        if (level[adj[k]] > maxlev) maxlev = level[adj[k]];
                        queue[tail++] = adj[k];
                    }
            }
            int best = -1;
            for (int k = 0; k < tail; k++)
                if (level[queue[k]] == maxlev && (best < 0 || deg[queue[k]] < deg[best])) best = queue[k];
            for (int k = 0; k < tail; k++) level[queue[k]] = -1;
            if (maxlev <= ecc) break;
            ecc = maxlev;
            root = best;
        }
        int head = done, tail = done;
        order[tail++] = root; seen[root] = 1;
        while (head < tail) {
            int u = order[head++], start = tail;
            for (int k = ptr[u]; k < ptr[u + 1]; k++)
                if (!seen[adj[k]]) { seen[adj[k]] = 1; order[tail++] = adj[k]; }
            for (int a = start + 1; a < tail; a++) { /* by degree, ascending (insertion sort) */
                int v = order[a], b = a - 1;
                while (b >= start && deg[order[b]] > deg[v]) { order[b + 1] = order[b]; b--; }
                order[b + 1] = v;
            }
        }
        done = tail;
    }
    for (int i = 0; i < m / 2; i++) { int t = order[i]; order[i] = order[m - 1 - i]; order[m - 1 - i] = t; }
    free(deg); free(level); free(seen); free(queue);
}

/* block of node i: 0 x, 1 s, 2 c, 3 d */
static inline int block(const State *st, int i) {
    return i < st->nx ? 0 : i < st->nx + st->nd ? 1 : i < st->nx + st->nd + st->nc ? 2 : 3;
}

/* M's index of an x or c node */
static inline int m_index(const State *st, int i) { return i < st->nx ? i : i - st->nd; }

static unsigned long hash_cols(const int *c, int k) {
    unsigned long h = 1469598103934665603UL ^ (unsigned long)k;
    for (int a = 0; a < k; a++) h = (h ^ (unsigned long)c[a]) * 1099511628211UL;
    return h;
}

static int find_blocks(State *st, int n, int nz, const int *irn, const int *icn, int *info) {
    /* the last row is an inequality row d; its slack is the last node with one off-diagonal
       entry, in that row; the slacks before it pair with the rows before it, at the same offset */
    int *deg = calloc(n, sizeof(int)), *nb = malloc(sizeof(int) * n);
    for (int k = 0; k < nz; k++) {
        int i = irn[k] - 1, j = icn[k] - 1;
        if (i < 0 || j < 0 || i >= n || j >= n) { free(deg); free(nb); return fail(info, "an index out of range"); }
        if (i == j) continue;
        /* counts distinct neighbours only where repeats are consecutive; a slack's only
           neighbour is counted once however often its entry is repeated */
        if (deg[i] == 0 || nb[i] != j) { deg[i]++; nb[i] = j; }
        if (deg[j] == 0 || nb[j] != i) { deg[j]++; nb[j] = i; }
    }
    int last = n - 1, s_last = -1;
    for (int i = last - 1; i >= 0; i--)
        if (deg[i] == 1 && nb[i] == last) { s_last = i; break; }
    int i0 = s_last, off = last - s_last;
    while (s_last >= 0 && i0 - 1 >= 0 && deg[i0 - 1] == 1 && nb[i0 - 1] == i0 - 1 + off) i0--;
    free(deg); free(nb);
    if (s_last < 0) return fail(info, "no inequality rows: not an interior-point KKT matrix of the expected blocks");
    st->nx = i0; st->nd = s_last - i0 + 1; st->nc = off - st->nd;
    if (st->nc < 0 || st->nx + 2 * st->nd + st->nc != n) return fail(info, "block sizes do not add up");
    st->m = st->nx + st->nc;
    return 0;
}

static int analyse(State *st, int n, int nz, const int *irn, const int *icn, int *info) {
    if (find_blocks(st, n, nz, irn, icn, info) != 0) return -1;
    int nx = st->nx, nd = st->nd, nc = st->nc, m = st->m;

    /* classify the triplets: M's own entries (pairs, both ways), Jd's entries (row, column) */
    int *pa = malloc(sizeof(int) * (2L * nz + 1)), *pb = malloc(sizeof(int) * (2L * nz + 1));
    int *jr = malloc(sizeof(int) * (nz + 1)), *jc = malloc(sizeof(int) * (nz + 1));
    long np = 0, njd = 0;
    st->kind = malloc(nz + 1); st->tgt = malloc(sizeof(long) * (nz + 1));
    for (int k = 0; k < nz; k++) {
        int i = irn[k] - 1, j = icn[k] - 1;
        if (i < j) { int t = i; i = j; j = t; } /* i >= j: blocks are in the order x, s, c, d */
        int bi = block(st, i), bj = block(st, j);
        if (i == j) {
            st->kind[k] = bi == 1 ? K_SS : bi == 3 ? K_DD : K_MDIAG;
            st->tgt[k] = bi == 1 ? i - nx : bi == 3 ? i - nx - nd - nc : m_index(st, i);
        } else if (bi == 3 && bj == 1 && i - nx - nd - nc == j - nx) {
            st->kind[k] = K_SD; st->tgt[k] = j - nx;
        } else if (bi == 3 && bj == 0) {
            st->kind[k] = K_JD; st->tgt[k] = njd;
            jr[njd] = i - nx - nd - nc; jc[njd] = j; njd++;
        } else if ((bi == 0 || bi == 2) && bj == 0) {
            st->kind[k] = K_M; st->tgt[k] = -1;
            pa[np] = m_index(st, i); pb[np] = j; np++;
            pa[np] = j; pb[np] = m_index(st, i); np++;
        } else {
            free(pa); free(pb); free(jr); free(jc);
            return fail(info, "an entry outside the expected blocks (slack-x, slack-equality, row-row or "
                              "a slack joined to another row)");
        }
    }
    /* Jd by row, each row's columns sorted and de-duplicated; the triplets point at their slot */
    int *rptr, *rent; /* entries (indices into jr/jc) by row */
    int *eidx = malloc(sizeof(int) * (njd + 1));
    for (long e = 0; e < njd; e++) eidx[e] = (int)e;
    csr(nd, njd, jr, eidx, &rptr, &rent);
    free(eidx);
    int *col = malloc(sizeof(int) * (njd + 1)), *slot_of = malloc(sizeof(int) * (njd + 1));
    st->jd_ptr = calloc(nd + 1, sizeof(int));
    long nslot = 0;
    int maxk = 0;
    for (int r = 0; r < nd; r++) {
        int b = rptr[r], e = rptr[r + 1];
        for (int a = b + 1; a < e; a++) { /* insertion sort by column: rows are short */
            int v = rent[a], c = a - 1;
            while (c >= b && jc[rent[c]] > jc[v]) { rent[c + 1] = rent[c]; c--; }
            rent[c + 1] = v;
        }
        for (int a = b; a < e; a++) {
            if (a == b || jc[rent[a]] != jc[rent[a - 1]]) col[nslot++] = jc[rent[a]];
            slot_of[rent[a]] = (int)nslot - 1;
        }
        st->jd_ptr[r + 1] = (int)nslot;
        if (st->jd_ptr[r + 1] - st->jd_ptr[r] > maxk) maxk = st->jd_ptr[r + 1] - st->jd_ptr[r];
    }
    free(rptr); free(rent); free(jr); free(jc);

    /* groups of rows with the same columns (the limits of one node share its coefficients) */
    int *grp = malloc(sizeof(int) * (nd + 1)), *rep = malloc(sizeof(int) * (nd + 1)); /* rep: a row */
    long tsize = 1;
    while (tsize < 2L * nd + 2) tsize *= 2;
    int *table = malloc(sizeof(int) * tsize);
    for (long t = 0; t < tsize; t++) table[t] = -1;
    int ng = 0;
    for (int r = 0; r < nd; r++) {
        const int *c = col + st->jd_ptr[r];
        int k = st->jd_ptr[r + 1] - st->jd_ptr[r];
        long t = (long)(hash_cols(c, k) & (unsigned long)(tsize - 1));
        for (;; t = (t + 1) & (tsize - 1)) {
            if (table[t] < 0) { table[t] = ng; rep[ng] = r; grp[r] = ng++; break; }
            int q = rep[table[t]], kq = st->jd_ptr[q + 1] - st->jd_ptr[q];
            if (kq == k && memcmp(col + st->jd_ptr[q], c, sizeof(int) * k) == 0) { grp[r] = table[t]; break; }
        }
    }
    free(table);
    int *ridx = malloc(sizeof(int) * (nd + 1));
    for (int r = 0; r < nd; r++) ridx[r] = r;
    csr(ng, nd, grp, ridx, &st->g_ptr, &st->g_rows);
    free(ridx); free(grp);
    st->ngroup = ng;

    /* M's graph: its own entries, and each group's clique of columns, by a marker per node */
    int *dptr, *dadj, *gn_ptr, *gn_idx;
    csr(m, np, pa, pb, &dptr, &dadj);
    free(pa); free(pb);
    {
        long cnt = 0;
        for (int g = 0; g < ng; g++) cnt += st->jd_ptr[rep[g] + 1] - st->jd_ptr[rep[g]];
        int *gr = malloc(sizeof(int) * (cnt + 1)), *gv = malloc(sizeof(int) * (cnt + 1));
        cnt = 0;
        for (int g = 0; g < ng; g++)
            for (int p = st->jd_ptr[rep[g]]; p < st->jd_ptr[rep[g] + 1]; p++) { gr[cnt] = col[p]; gv[cnt] = g; cnt++; }
        csr(m, cnt, gr, gv, &gn_ptr, &gn_idx); /* the groups of each x node */
        free(gr); free(gv);
    }
    int *mark = malloc(sizeof(int) * m), *ptr = calloc(m + 1, sizeof(int));
    long cap = 16L * m + 16, na = 0;
    int *adj = malloc(sizeof(int) * cap);
    for (int i = 0; i < m; i++) mark[i] = -1;
    for (int v = 0; v < m; v++) {
        mark[v] = v;
        for (int e = dptr[v]; e < dptr[v + 1]; e++) {
            int u = dadj[e];
            if (mark[u] == v) continue;
            mark[u] = v;
            if (na == cap) { cap *= 2; adj = realloc(adj, sizeof(int) * cap); }
            adj[na++] = u;
        }
        for (int e = gn_ptr[v]; e < gn_ptr[v + 1]; e++) {
            int g = gn_idx[e];
            for (int p = st->jd_ptr[rep[g]]; p < st->jd_ptr[rep[g] + 1]; p++) {
                int u = col[p];
                if (mark[u] == v) continue;
                mark[u] = v;
                if (na == cap) { cap *= 2; adj = realloc(adj, sizeof(int) * cap); }
                adj[na++] = u;
            }
        }
        ptr[v + 1] = (int)na;
    }
    free(mark); free(dptr); free(dadj); free(gn_ptr); free(gn_idx); free(rep);

    /* the order: RCM, then each equality row right after the last of its variables */
    int *order = malloc(sizeof(int) * m), *pos = malloc(sizeof(int) * m), *final = malloc(sizeof(int) * m);
    rcm(m, ptr, adj, order);
    for (int k = 0; k < m; k++) pos[order[k]] = k;
    int *head = malloc(sizeof(int) * (nx + 1)), *next = malloc(sizeof(int) * m);
    for (int i = 0; i <= nx; i++) head[i] = -1;
    for (int k = m - 1; k >= 0; k--) { /* each x node's rows, in RCM order */
        int c = order[k];
        if (c < nx) continue;
        int lastx = -1;
        for (int e = ptr[c]; e < ptr[c + 1]; e++)
            if (adj[e] < nx && (lastx < 0 || pos[adj[e]] > pos[lastx])) lastx = adj[e];
        int h = lastx < 0 ? nx : lastx;
        next[c] = head[h]; head[h] = c;
    }
    int nf = 0;
    for (int k = 0; k < m; k++) {
        int v = order[k];
        if (v >= nx) continue;
        final[nf++] = v;
        for (int c = head[v]; c >= 0; c = next[c]) final[nf++] = c;
    }
    for (int c = head[nx]; c >= 0; c = next[c]) final[nf++] = c; /* rows of no variable: singular */
    free(head); free(next); free(order); free(pos);
    st->iperm = malloc(sizeof(int) * m);
    for (int k = 0; k < m; k++) st->iperm[final[k]] = k;

    /* the envelope of M in the new order: the fill of L D L^T stays inside it */
    st->first = malloc(sizeof(int) * m); st->rowstart = malloc(sizeof(long) * (m + 1));
    for (int k = 0; k < m; k++) {
        int v = final[k], f = k;
        for (int e = ptr[v]; e < ptr[v + 1]; e++)
            if (st->iperm[adj[e]] < f) f = st->iperm[adj[e]];
        st->first[k] = f > 0 && f < k ? f - 1 : f; /* a column early: room for a 2x2 pivot's fill */
    }
    st->rowstart[0] = 0;
    for (int k = 0; k < m; k++) st->rowstart[k + 1] = st->rowstart[k] + (k - st->first[k]) + PAD;
    st->envsize = st->rowstart[m];
    free(final); free(ptr); free(adj);

    /* Jd's columns in the new order, descending (the same permutation for every row of a
       group); the triplets' slots follow */
    int *where = malloc(sizeof(int) * (nslot + 1)); /* old slot -> new slot */
    st->jd_col = malloc(sizeof(int) * (nslot + 1));
    int *perm = malloc(sizeof(int) * (maxk + 1));
    for (int g = 0; g < ng; g++) {
        int r0 = st->g_rows[st->g_ptr[g]], b0 = st->jd_ptr[r0], k = st->jd_ptr[r0 + 1] - b0;
        for (int a = 0; a < k; a++) perm[a] = a;
        for (int a = 1; a < k; a++) { /* local positions by new column, descending */
            int v = perm[a], c = a - 1;
            while (c >= 0 && st->iperm[col[b0 + perm[c]]] < st->iperm[col[b0 + v]]) { perm[c + 1] = perm[c]; c--; }
            perm[c + 1] = v;
        }
        for (int q = st->g_ptr[g]; q < st->g_ptr[g + 1]; q++) {
            int b = st->jd_ptr[st->g_rows[q]];
            for (int a = 0; a < k; a++) {
                where[b + perm[a]] = b + a;
                st->jd_col[b + a] = st->iperm[col[b0 + perm[a]]];
            }
        }
    }
    free(perm); free(col);
    for (int k = 0; k < nz; k++) {
        if (st->kind[k] == K_JD) st->tgt[k] = where[slot_of[st->tgt[k]]];
        else if (st->kind[k] == K_MDIAG) st->tgt[k] = st->iperm[st->tgt[k]];
        else if (st->kind[k] == K_M) {
            int i = irn[k] - 1, j = icn[k] - 1;
            if (i < j) { int t = i; i = j; j = t; }
            int a = st->iperm[m_index(st, i)], b = st->iperm[j];
            if (a < b) { int t = a; a = b; b = t; }
            st->tgt[k] = a == b ? -1 - a : st->rowstart[a] + (b - st->first[a]); /* -1 - a: a diagonal */
        }
    }
    free(where); free(slot_of);
    /* one value array, and each triplet's offset in it (dst: every triplet added there, in
       IPOPT's order, after a clear) */
    long nval = nslot + 3L * nd + st->envsize + m;
    if (nval >= INT_MAX) return fail(info, "the factor's arrays exceed the int offsets of the triplets' targets");
    st->val = malloc(sizeof(double) * (nval + 1));
    st->jd_val = st->val; st->kss = st->val + nslot; st->kdd = st->kss + nd; st->ksd = st->kdd + nd;
    st->env = st->ksd + nd; st->diag = st->env + st->envsize;
    st->nval = nval;
    st->dst = malloc(sizeof(int) * ((long)nz + 1));
    for (int k = 0; k < nz; k++) {
        long t = st->tgt[k], off;
        switch (st->kind[k]) {
        case K_JD: off = t; break;
        case K_SS: off = nslot + t; break;
        case K_DD: off = nslot + nd + t; break;
        case K_SD: off = nslot + 2L * nd + t; break;
        case K_MDIAG: off = st->diag - st->val + t; break;
        default: off = t >= 0 ? st->env - st->val + t : st->diag - st->val + (-1 - t); break;
        }
        st->dst[k] = (int)off;
    }
    free(st->kind); free(st->tgt); st->kind = NULL; st->tgt = NULL;
    st->pd = malloc(sizeof(double) * (nd + 1));
    st->work = malloc(sizeof(double) * (m + 1));
    st->lwork = malloc(sizeof(double) * 2 * BLOCK * ((long)m + BLOCK + PAD));
    st->twork = aligned_alloc(64, sizeof(double) * 2 * BLOCK * ((long)m + TILE + 8));
    st->zeros = calloc((size_t)m + 1, sizeof(double));
    st->blk = calloc(m + 1, 1); st->offd = malloc(sizeof(double) * (m + 1));
    st->dinv = malloc(sizeof(double) * (m + 1));
    st->buf = malloc(sizeof(double) * ((long)maxk * maxk + 1));
    return 0;
}

/* row r of L D, columns first[r] .. upto - 1, into ld (env holds the row of M on entry) */
/* entry j of row r's L D, from its row of M (Lr, indexed by column) and the rows of L before
   j; fr = first[r] */
static inline void ld_entry(const State *st, int fr, int j, const double *Lr, double *ld) {
    int fj = st->first[j], f = fr > fj ? fr : fj;
    const double *Lj = st->env + st->rowstart[j] - fj;
    double c[PAD] = {0.0};
    for (int k = f; k < j; k += PAD) /* the last vector's entries past j - 1 are the row's zeros */
#pragma omp simd
        for (int q = 0; q < PAD; q++) c[q] += ld[k + q] * Lj[k + q];
    double s = 0.0;
    for (int q = 0; q < PAD; q++) s += c[q];
    ld[j] = Lr[j] - s;
}

static inline void row_ld(const State *st, int r, int upto, double *ld) {
    int fr = st->first[r];
    const double *Lr = st->env + st->rowstart[r] - fr;
    for (int j = fr; j < upto; j++) ld_entry(st, fr, j, Lr, ld);
}

/* row r of L from its row of L D (columns first[r] .. upto - 1), through D's 1x1 and 2x2
   blocks; *sum = (L D L^T)'s share of the row's pivot, *mag += its terms' sizes.  Nonzero where
   a 2x2 block before the row's envelope would put an entry outside it (not expected: the
   envelope starts a column early for this) */
static inline int to_l(const State *st, int r, int upto, const double *ld, double *sum, double *mag) {
    int j = st->first[r];
    double *Lr = st->env + st->rowstart[r] - j;
    double s = 0.0, g = 0.0;
    if (j < upto && st->blk[j] == 2) { /* the block (j - 1, j): the row has nothing at j - 1 */
        if (ld[j] != 0.0) return 1;
        Lr[j] = 0.0;
        j++;
    }
    while (j < upto) {
        uint64_t eight;
        if (j + 8 <= upto && (memcpy(&eight, st->blk + j, 8), eight == 0)) { /* eight 1x1 pivots */
            const double *y = ld + j, *w = st->dinv + j;
            double *out = Lr + j;
#pragma omp simd reduction(+ : s, g)
            for (int q = 0; q < 8; q++) {
                double l = y[q] * w[q], t = y[q] * l;
                out[q] = l; s += t; g += fabs(t);
            }
            j += 8;
        } else if (st->blk[j] == 0) {
            double l = ld[j] * st->dinv[j];
            Lr[j] = l; s += ld[j] * l; g += fabs(ld[j] * l);
            j++;
        } else {
            double a = st->diag[j], b = st->diag[j + 1], e = st->offd[j], det = a * b - e * e;
            double y0 = ld[j], y1 = ld[j + 1], l0 = (y0 * b - y1 * e) / det, l1 = (y1 * a - y0 * e) / det;
            Lr[j] = l0; Lr[j + 1] = l1;
            s += y0 * l0 + y1 * l1; g += fabs(y0 * l0) + fabs(y1 * l1);
            j += 2;
        }
    }
    *sum = s; *mag += g;
    return 0;
}

/* ---- L D L^T, a block of rows at a time, on one thread or two ----

   Row i needs the rows before it final, and its own row of L D is a run of sums over them in
   ascending column order.  The rows go in blocks of BLOCK consecutive rows, side by side: the
   block's L D by column (T, BLOCK numbers a column, one vector), so that each sum over a row
   of L is one vector's for the whole block, a product of T's column by one number of L, with
   no sum across a vector's entries (block_ld_wait); then row by row, each row's pivot
   (ldl_pivot) and, from its row of L, the block's later rows at its column.  Where one row at a
   time summed over whole vectors of PAD entries of its row (every row of the envelope is
   followed by PAD zeros, so no sum has a scalar remainder), BLOCK = 4 rows sharing each row of L
   they read, the dynamic step's factorisation took 0.83 -> 0.52 ms on one thread and 0.61 ->
   0.44 ms on two (medians of 400, the two interleaved; benchmarks/linsol.py); L from L D by
   products with 1 / D.

   A second thread can work on the next block up to the last final row while the first finishes
   its own.  Each thread takes the next block from a counter and waits, column by column, for
   the rows it reads (`done`: the rows [0, done) are final, published in order); a 2x2 pivot
   finishes two rows at once, and a thread that had the second in its block drops it.  The
   blocks are the same on one thread or two and each is computed the same way, so the factor is
   the same to the bit.  The second thread is unigait's batch worker (unigait.assembly.batch),
   through the pool runner Python hands over (unigait_condensed_set_pool); without one, or on
   one thread, the blocks go one after another. */
typedef void (*pool_fn)(void *arg, int thread);
typedef void (*pool_run_fn)(pool_fn fn, void *arg, int threads);
static pool_run_fn pool_run = NULL;
static int pool_threads = 1, pool_rows = 1 << 30;

/* run: the pool runner (NULL: none); threads: 1 or 2; min_rows: the smallest condensed matrix
   factored on two threads */
void unigait_condensed_set_pool(void *run, int threads, int min_rows) {
    pool_run = (pool_run_fn)run; pool_threads = threads; pool_rows = min_rows;
}

typedef struct {
    State *st;
    int next, done, failed;
    int neg[2], blocks[2];
} Ldl;

/* until the rows [0, j] are final (nonzero where the factorisation failed meanwhile) */
static inline int wait_done(Ldl *L, int j, int *d) {
    while (*d <= j) {
        if (__atomic_load_n(&L->failed, __ATOMIC_RELAXED)) return 1;
        cpu_relax();
        *d = __atomic_load_n(&L->done, __ATOMIC_ACQUIRE);
    }
    return 0;
}

/* BLOCK rows' entries at one column, side by side (unaligned loads allowed) */
typedef double vrow __attribute__((vector_size(BLOCK * sizeof(double)), aligned(8)));

/* sum_k T[k] l[k], k from a to b - 1, in four chains of dependent sums */
static inline vrow run_sum(const vrow *T, const double *l, int a, int b) {
    vrow p0 = {0.0}, p1 = {0.0}, p2 = {0.0}, p3 = {0.0};
    int k = a;
    for (; k + 3 < b; k += 4) {
        p0 += T[k] * l[k]; p1 += T[k + 1] * l[k + 1]; p2 += T[k + 2] * l[k + 2]; p3 += T[k + 3] * l[k + 3];
    }
    for (; k < b; k++) p0 += T[k] * l[k];
    return (p0 + p1) + (p2 + p3);
}

/* the block's rows of M by column (M[b][j], j from the row's first column) and their first
   columns fb (a row past the matrix's end, b >= nb: row i0's M, and no columns) */
static inline void block_rows(const State *st, int i0, int nb, const double **M, int *fb) {
    for (int b = 0; b < BLOCK; b++) {
        int r = i0 + (b < nb ? b : 0);
        M[b] = st->env + st->rowstart[r] - st->first[r];
        fb[b] = b < nb ? st->first[r] : INT_MAX;
    }
}

/* the rows i0 .. i0 + nb - 1 (nb <= BLOCK) of L D at the columns before i0, into T (each
   thread's, from twork; by column, the block's rows side by side), waiting for each row of L
   they read:

       T[j] = M[:, j] - sum_k T[k] L[j][k]        (k from row j's first column to j - 1).

   TILE rows of L go together: over their common columns TILE sums side by side read each T[k]
   once (and two columns at a time, eight chains of dependent sums in flight); each row then
   adds its columns before the common ones, and its terms in the tile's earlier columns once
   those are final.  *lo_out: the block's first column (T's first) */
static inline int block_ld_wait(const State *st, Ldl *L, int i0, int nb, double *T, int *lo_out) {
    int lo = i0, d = __atomic_load_n(&L->done, __ATOMIC_ACQUIRE);
    for (int b = 0; b < nb; b++) lo = st->first[i0 + b] < lo ? st->first[i0 + b] : lo;
    vrow *Tv = (vrow *)T - lo; /* Tv[k]: column k */
    const double *M[BLOCK]; /* (its own copy: pointers passed in, the stores into T may alias them
                               for the compiler, 5-7 % slower) */
    int fb[BLOCK];
    block_rows(st, i0, nb, M, fb);
    for (int j = lo; j < i0; j += TILE) {
        int nt = i0 - j < TILE ? i0 - j : TILE;
        if (wait_done(L, j + nt - 1, &d)) return 1;
        /* Lc[c]: row j + c of L by column; Lb[c]: the same where it has entries before j, else
           zeros (a row whose envelope starts in the tile takes no part in the shared sums) */
        const double *Lc[TILE], *Lb[TILE];
        int fc[TILE], f = lo;
        for (int c = 0; c < TILE; c++) {
            int r = j + (c < nt ? c : 0), fr = st->first[r];
            Lc[c] = st->env + st->rowstart[r] - fr;
            fc[c] = fr > lo ? fr : lo;
            Lb[c] = fc[c] < j ? Lc[c] : st->zeros;
            if (c < nt && fc[c] < j && fc[c] > f) f = fc[c];
        }
        vrow acc[TILE];
        for (int c = 0; c < TILE; c++) acc[c] = (vrow){0.0};
        for (int c = 0; c < nt; c++) /* where the rows of L start apart: each its own columns */
            acc[c] += run_sum(Tv, Lc[c], fc[c], f);
        if (nt == TILE) { /* two columns at a time: eight chains of dependent sums in flight */
            vrow odd[TILE] = {{0.0}, {0.0}, {0.0}, {0.0}};
            int k = f;
            for (; k + 1 < j; k += 2) {
                vrow x = Tv[k], y = Tv[k + 1];
                acc[0] += x * Lb[0][k]; acc[1] += x * Lb[1][k]; acc[2] += x * Lb[2][k]; acc[3] += x * Lb[3][k];
                odd[0] += y * Lb[0][k + 1]; odd[1] += y * Lb[1][k + 1]; odd[2] += y * Lb[2][k + 1];
                odd[3] += y * Lb[3][k + 1];
            }
            if (k < j) {
                vrow x = Tv[k];
                acc[0] += x * Lb[0][k]; acc[1] += x * Lb[1][k]; acc[2] += x * Lb[2][k]; acc[3] += x * Lb[3][k];
            }
            for (int c = 0; c < TILE; c++) acc[c] += odd[c];
        } else {
            for (int c = 0; c < nt; c++) acc[c] += run_sum(Tv, Lb[c], f, j);
        }
        for (int c = 0; c < nt; c++) {
            int col = j + c;
            for (int k = j; k < col; k++) /* the tile's columns before this one, final by now */
                if (k >= fc[c]) acc[c] += Tv[k] * Lc[c][k];
            vrow m;
            for (int b = 0; b < BLOCK; b++) m[b] = fb[b] <= col ? M[b][col] : 0.0;
            Tv[col] = m - acc[c]; /* (zero for a row not yet in its envelope: its T is zero there) */
        }
    }
    *lo_out = lo;
    return 0;
}

/* row i of the factor from its row of L D in ld (and row i + 1 with it, for a 2x2 pivot), the
   rows before it final; nonzero where the matrix is singular here */
static int ldl_pivot(State *st, Ldl *L, int i, double *ld, int t) {
    int m = st->m;
    if (__atomic_load_n(&L->done, __ATOMIC_ACQUIRE) > i) return 0; /* the second row of a 2x2 pivot */
    double mag = fabs(st->diag[i]), sum;
    if (to_l(st, i, i, ld, &sum, &mag) != 0) return 1;
    double d = st->diag[i] - sum;
    if (d != d) return 1; /* NaN */
    if (fabs(d) > SINGULAR_TOL * mag) {
        st->diag[i] = d; st->dinv[i] = 1.0 / d; st->blk[i] = 0;
        if (d < 0) L->neg[t]++;
        __atomic_store_n(&L->done, i + 1, __ATOMIC_RELEASE);
        return 0;
    }
    /* the pivot cancels: this order's leading block is singular here (a direction of no
       curvature that an equality row after it fixes); a 2x2 pivot with the next row, as
       Bunch-Kaufman takes, where the two are coupled.  Else the matrix is singular:
       IPOPT regularises it and factorises again */
    if (i + 1 >= m || st->first[i + 1] > i) return 1;
    double mag2 = fabs(st->diag[i + 1]);
    row_ld(st, i + 1, i + 1, ld);
    double e = ld[i];
    if (to_l(st, i + 1, i, ld, &sum, &mag2) != 0) return 1;
    double f = st->diag[i + 1] - sum, det = d * f - e * e;
    if (!(fabs(det) > SINGULAR_TOL * (mag * mag2 + e * e))) return 1;
    st->env[st->rowstart[i + 1] + (i - st->first[i + 1])] = 0.0; /* L is the identity on the block */
    st->diag[i] = d; st->diag[i + 1] = f; st->offd[i] = e;
    st->blk[i] = 1; st->blk[i + 1] = 2;
    L->neg[t] += det < 0 ? 1 : d + f < 0 ? 2 : 0;
    L->blocks[t]++;
    __atomic_store_n(&L->done, i + 2, __ATOMIC_RELEASE);
    return 0;
}

/* the rows of one block, i0 .. i0 + BLOCK - 1: their L D left of the block together
   (block_ld_wait), then row by row: its pivot, then the later rows' L D at its column */
static int ldl_block(State *st, Ldl *L, int i0, double *const *lds, double *T, int t) {
    int nb = st->m - i0 < BLOCK ? st->m - i0 : BLOCK, lo;
    const double *M[BLOCK];
    int fb[BLOCK];
    if (block_ld_wait(st, L, i0, nb, T, &lo)) return 1;
    block_rows(st, i0, nb, M, fb);
    vrow *Tv = (vrow *)T - lo;
    int d = __atomic_load_n(&L->done, __ATOMIC_ACQUIRE);
    for (int q = 0; q < nb; q++) {
        /* row r's L D (T's entry q at each column; those in the block were computed below, as
           the rows before it became final), its pivot, then the block's later rows' L D at
           column r, side by side, from row r of L */
        int r = i0 + q, fr = st->first[r];
        double *ld = lds[q];
        for (int k = fr; k < r; k++) ld[k] = Tv[k][q];
        memset(ld + r, 0, sizeof(double) * (BLOCK + PAD)); /* (read by the vectors past a row's end) */
        if (wait_done(L, r - 1, &d)) return 1;
        if (ldl_pivot(st, L, r, ld, t)) return 1;
        if (q + 1 < nb) {
            int f = fr > lo ? fr : lo;
            vrow acc = run_sum(Tv, st->env + st->rowstart[r] - fr, f, r), m;
            for (int b = 0; b < BLOCK; b++) m[b] = b > q && fb[b] <= r ? M[b][r] : 0.0;
            Tv[r] = m - acc; /* (rows up to q: not theirs; a row whose envelope starts later: zero) */
        }
    }
    return 0;
}

static void ldl_rows(void *arg, int t) {
    Ldl *L = arg;
    State *st = L->st;
    double *lds[BLOCK];
    for (int b = 0; b < BLOCK; b++) lds[b] = st->lwork + ((long)t * BLOCK + b) * ((long)st->m + BLOCK + PAD);
    double *T = st->twork + (long)t * BLOCK * ((long)st->m + TILE + 8);
    for (;;) {
        int i0 = __atomic_fetch_add(&L->next, BLOCK, __ATOMIC_RELAXED);
        if (i0 >= st->m || __atomic_load_n(&L->failed, __ATOMIC_RELAXED)) return;
        if (ldl_block(st, L, i0, lds, T, t)) {
            __atomic_store_n(&L->failed, 1, __ATOMIC_RELEASE);
            return;
        }
    }
}

static int factor(State *st, const double *a, int *negs) {
    int nd = st->nd, m = st->m;
    /* the triplets into Jd, the slacks' and rows' pivots and M, read in IPOPT's order (its
       Jacobian comes by columns, Jd is kept by rows): the same sums as gathered in Jd's order,
       the default walk's largest factorisation 2.27 -> 2.11 ms */
    memset(st->val, 0, sizeof(double) * st->nval);
    for (int k = 0; k < st->nz; k++) st->val[st->dst[k]] += a[k];
    /* the slacks' and inequality rows' pivots, and Jd^T E Jd added to M, a group at a time:
       buf (k x k, upper) gathers the group's rank-one terms before they go to the envelope */
    int neg = 0;
    for (int r = 0; r < nd; r++) {
        if (st->kss[r] == 0.0) return 1;
        if (st->kss[r] < 0) neg++;
        st->pd[r] = st->kdd[r] - st->ksd[r] * st->ksd[r] / st->kss[r];
        if (st->pd[r] == 0.0) return 1;
        if (st->pd[r] < 0) neg++;
    }
    double *buf = st->buf;
    for (int g = 0; g < st->ngroup; g++) {
        int r0 = st->g_rows[st->g_ptr[g]], k = st->jd_ptr[r0 + 1] - st->jd_ptr[r0];
        const int *c = st->jd_col + st->jd_ptr[r0];
        memset(buf, 0, sizeof(double) * k * k);
        int q = st->g_ptr[g], qe = st->g_ptr[g + 1];
        for (; q + 4 <= qe; q += 4) { /* four rows at a time: four FMAs per load of buf */
            const double *v0 = st->jd_val + st->jd_ptr[st->g_rows[q]], *v1 = st->jd_val + st->jd_ptr[st->g_rows[q + 1]];
            const double *v2 = st->jd_val + st->jd_ptr[st->g_rows[q + 2]], *v3 = st->jd_val + st->jd_ptr[st->g_rows[q + 3]];
            double w0 = -1.0 / st->pd[st->g_rows[q]], w1 = -1.0 / st->pd[st->g_rows[q + 1]];
            double w2 = -1.0 / st->pd[st->g_rows[q + 2]], w3 = -1.0 / st->pd[st->g_rows[q + 3]];
            for (int p = 0; p < k; p++) {
                double t0 = w0 * v0[p], t1 = w1 * v1[p], t2 = w2 * v2[p], t3 = w3 * v3[p];
                double *bp = buf + (long)p * k;
                for (int s = p; s < k; s++) bp[s] += t0 * v0[s] + t1 * v1[s] + t2 * v2[s] + t3 * v3[s];
            }
        }
        for (; q < qe; q++) {
            const double *v = st->jd_val + st->jd_ptr[st->g_rows[q]];
            double w = -1.0 / st->pd[st->g_rows[q]];
            for (int p = 0; p < k; p++) {
                double t = w * v[p];
                double *bp = buf + (long)p * k;
                for (int s = p; s < k; s++) bp[s] += t * v[s];
            }
        }
        for (int p = 0; p < k; p++) {
            int i = c[p];
            const double *bp = buf + (long)p * k;
            st->diag[i] += bp[p];
            double *row = st->env + st->rowstart[i] - st->first[i];
            for (int s = p + 1; s < k; s++) row[c[s]] += bp[s];
        }
    }
    /* L D L^T inside the envelope, a block of rows at a time, with D of 1x1 and 2x2 blocks (the
       rows' work zero: a sum's last vector reads entries past its end, times the row of L's
       zeros) */
    memset(st->lwork, 0, sizeof(double) * 2 * BLOCK * ((long)m + BLOCK + PAD));
    Ldl L = {st, 0, 0, 0, {0, 0}, {0, 0}};
    if (pool_run && pool_threads > 1 && st->m >= pool_rows) pool_run(ldl_rows, &L, pool_threads);
    else ldl_rows(&L, 0);
    if (L.failed) return 1;
    neg += L.neg[0] + L.neg[1];
    st->blocks = L.blocks[0] + L.blocks[1];
    *negs = neg;
    return 0;
}

static void solve(const State *st, double *rhs) {
    int nx = st->nx, nd = st->nd, nc = st->nc, m = st->m;
    double *rs = rhs + nx, *rc = rhs + nx + nd, *rd = rhs + nx + nd + nc, *z = st->work;
    const int *c = st->jd_col;
    const double *v = st->jd_val;
    for (int i = 0; i < nx; i++) z[st->iperm[i]] = rhs[i];
    for (int k = 0; k < nc; k++) z[st->iperm[nx + k]] = rc[k];
    for (int r = 0; r < nd; r++) {
        rd[r] -= st->ksd[r] * rs[r] / st->kss[r];
        double t = rd[r] / st->pd[r];
        for (int p = st->jd_ptr[r]; p < st->jd_ptr[r + 1]; p++) z[c[p]] -= v[p] * t;
    }
    for (int i = 0; i < m; i++) {
        int fi = st->first[i];
        const double *Li = st->env + st->rowstart[i] - fi;
        double s = 0.0;
#pragma omp simd reduction(+ : s)
        for (int k = fi; k < i; k++) s += Li[k] * z[k];
        z[i] -= s;
    }
    for (int i = 0; i < m; i++) {
        if (st->blk[i] == 0) { z[i] /= st->diag[i]; continue; }
        double a = st->diag[i], b = st->diag[i + 1], e = st->offd[i], det = a * b - e * e, z0 = z[i];
        z[i] = (z0 * b - z[i + 1] * e) / det;
        z[i + 1] = (z[i + 1] * a - z0 * e) / det;
        i++;
    }
    for (int i = m - 1; i >= 0; i--) {
        int fi = st->first[i];
        const double *Li = st->env + st->rowstart[i] - fi;
        double zi = z[i];
        for (int k = fi; k < i; k++) z[k] -= Li[k] * zi;
    }
    for (int i = 0; i < nx; i++) rhs[i] = z[st->iperm[i]];
    for (int k = 0; k < nc; k++) rc[k] = z[st->iperm[nx + k]];
    for (int r = 0; r < nd; r++) {
        double s = rd[r];
        for (int p = st->jd_ptr[r]; p < st->jd_ptr[r + 1]; p++) s -= v[p] * z[c[p]];
        rd[r] = s / st->pd[r];
        rs[r] = (rs[r] - st->ksd[r] * rd[r]) / st->kss[r];
    }
}

/* ---- MA27's entry points ---- */

void ma27id_(int *icntl, double *cntl) {
    memset(icntl, 0, sizeof(int) * 30);
    memset(cntl, 0, sizeof(double) * 5);
}

void ma27ad_(int *n, int *nz, const int *irn, const int *icn, int *iw, int *liw, int *ikeep, int *iw1,
             int *nsteps, int *iflag, int *icntl, double *cntl, int *info, double *ops) {
    (void)iw; (void)liw; (void)iw1; (void)iflag; (void)icntl; (void)cntl;
    memset(info, 0, sizeof(int) * 20);
    int slot = same_structure(*n, *nz, irn, icn);
    State *st;
    if (slot >= 0) { /* the same structure again: its analysis holds (the newest use kept longest) */
        st = &slots[slot];
        st->stamp = ++clock_;
    } else {
        slot = new_slot();
        st = &slots[slot];
        if (analyse(st, *n, *nz, irn, icn, info) != 0) {
            release(st);
            return;
        }
        st->n = *n; st->nz = *nz;
        st->irn = malloc(sizeof(int) * ((long)*nz + 1)); st->icn = malloc(sizeof(int) * ((long)*nz + 1));
        if (st->irn && st->icn) {
            memcpy(st->irn, irn, sizeof(int) * *nz); memcpy(st->icn, icn, sizeof(int) * *nz);
        } else { /* no copy: the next solve analyses again */
            free(st->irn); free(st->icn); st->irn = st->icn = NULL;
        }
    }
    put_handle(ikeep, slot);
    info[4] = 1;  /* IPOPT sizes its real work array by this; the factor is kept here */
    info[5] = 3;  /* and its integer array: it carries the handle */
    *nsteps = 1;
    *ops = 0.0;
    for (int i = 0; i < st->m; i++) *ops += (double)(i - st->first[i]) * (i - st->first[i]);
}

void ma27bd_(int *n, int *nz, const int *irn, const int *icn, double *a, int *la, int *iw, int *liw,
             int *ikeep, int *nsteps, int *maxfrt, int *iw1, int *icntl, double *cntl, int *info) {
    (void)n; (void)nz; (void)irn; (void)icn; (void)la; (void)liw; (void)nsteps; (void)iw1; (void)icntl; (void)cntl;
    memset(info, 0, sizeof(int) * 20);
    State *st = lookup(ikeep);
    if (st == NULL) { fail(info, "factorisation without an analysis"); return; }
    *maxfrt = 1;
    int negs = 0;
    if (factor(st, a, &negs) != 0) {
        info[0] = -5; /* singular: IPOPT regularises the matrix and factorises again */
        return;
    }
    info[8] = (int)(st->envsize < 0x7fffffff ? st->envsize : 0x7fffffff);
    info[14] = negs;
    info[1] = st->blocks;
    put_handle(iw, (int)(st - slots));
}

void ma27cd_(int *n, double *a, int *la, int *iw, int *liw, double *w, int *maxfrt, double *rhs, int *iw1,
             int *nsteps, int *icntl, int *info) {
    (void)n; (void)a; (void)la; (void)liw; (void)w; (void)maxfrt; (void)iw1; (void)nsteps; (void)icntl; (void)info;
    State *st = lookup(iw);
    if (st != NULL) solve(st, rhs);
}
