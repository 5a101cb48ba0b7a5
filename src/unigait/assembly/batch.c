/* The core functions' evaluations of one oracle call, shared between two threads.

   An oracle call (the Lagrangian Hessian, the rows' Jacobian) evaluates each core at all its
   N_k points: the compiled lane functions (unigait.vectorize, CasADi's calling convention,
   `lanes` points per call) called ceil(N_k / lanes) times.  The calls are independent and each
   writes its own slice of the output, so a plan lists them once, largest first, and the calling
   thread and one worker take the next call from a shared counter until none is left.  Every
   call is the same function on the same inputs as CasADi's map of it, so the outputs are the
   same bits whichever thread made them, and with one thread or two.

   Layout (as unigait.oracle.CoreDerivatives.over gives it): job j evaluates its core at the
   columns of Z_j = Z[z_off .. + nz N] (nz, N) and P_j (np, N) (the plan's copy), and W_j =
   W[w_off .. + nw N] (nw, N) where the function has a third input (a Hessian's multipliers);
   its output is the N blocks side by side, out_nnz nonzeros each, in order.  The last call of a
   job whose N is not a multiple of `lanes` repeats its last column, and the copies' blocks are
   dropped, as CasADi's padded map does.

   The worker is started on first use.  Between runs it spins for SPIN_S seconds, then sleeps on
   a condition variable: an IPOPT iteration calls the oracle several times a few ms apart, and a
   sleeping worker woke too late to help (the dynamic preset's Hessian, with 8 ms of other work
   between calls: 5.0 ms with CasADi's maps, 4.8 ms with a sleeping worker, 4.0 ms with a
   spinning one).  A forked child has no worker (fork copies only the calling thread): the pool
   notes the process that started it and runs single-threaded in any other.  The caller says how
   many threads a run may use (unigait.assembly.batch: one while side-by-side solves already
   keep both cores busy).

   While it spins, the worker also reads through the machine code of the lane functions the
   plans call (`unigait_batch_warm_add`: each function's executable segment), a cache line at a
   time, continuing where it stopped, at most one pass per wait.  Between two Hessian
   evaluations of a solve the processor's caches lose that code (about 6 MB for kid13's cores,
   fetched again from memory): the cores' Hessians took 2.3 ms at the first call of an
   iteration against 0.9 ms when called again at once (dynamic preset, two threads); with the
   code read as data beforehand, 1.6 ms.  It only reads (the outputs are the same bits); it
   checks for work every WARM_CHUNK bytes, so a run starts as soon as without it. */

#if defined(__linux__)
#define _GNU_SOURCE /* dl_iterate_phdr */
#include <link.h>
#endif
#include <pthread.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "../spin.h"

typedef long long cint; /* casadi_int */
typedef int (*casadi_fn)(const double **arg, double **res, cint *iw, double *w, int mem);

typedef struct {
    casadi_fn f;
    int n_in, lanes, N, nz, np, nw;
    long z_off, w_off, out_nnz;
    double *P; /* (np, N), the plan's copy */
} Job;

typedef struct {
    double *w, *pz, *pp, *pw, *pout;
    cint *iw;
    const double **arg;
    double **res;
} Scratch;

typedef struct {
    int njob, ntask;
    Job *job;
    int *task_job, *task_call; /* the calls in the order they are taken */
    Scratch scratch[2];
    /* the current run */
    const double *Z, *W;
    double **out;
    int next;
} Plan;

static void *xcalloc(size_t n, size_t size) { return n ? calloc(n, size) : calloc(1, 1); }

static void free_scratch(Scratch *s) {
    free(s->w); free(s->pz); free(s->pp); free(s->pw); free(s->pout); free(s->iw); free(s->arg); free(s->res);
}

void unigait_batch_plan_free(Plan *pl) {
    if (!pl) return;
    for (int j = 0; j < pl->njob; j++) free(pl->job[j].P);
    free(pl->job); free(pl->task_job); free(pl->task_call);
    free_scratch(&pl->scratch[0]); free_scratch(&pl->scratch[1]);
    free(pl);
}

/* njob jobs: fn[j] (the function's address), ints[j*6 ..] = n_in, lanes, N, nz, np, nw, longs[j*5 ..]
   = z_off, w_off, out_nnz, sz_w, sz_iw (the function's work sizes, from its _work), P[j] its
   (np, N) parameters; order: the jobs' indices, largest first (their calls are listed in that
   order).  NULL where memory runs out. */
Plan *unigait_batch_plan_new(int njob, void **fn, const int *ints, const long long *longs, const double **P,
                             const int *order) {
    Plan *pl = calloc(1, sizeof(Plan));
    if (!pl) return NULL;
    pl->njob = njob;
    pl->job = xcalloc((size_t)njob, sizeof(Job));
    if (!pl->job) { free(pl); return NULL; }
    long mw = 1, miw = 1, mz = 1, mp = 1, mwv = 1, mout = 1, ntask = 0;
    for (int j = 0; j < njob; j++) {
        Job *b = &pl->job[j];
        b->f = (casadi_fn)fn[j];
        b->n_in = ints[6 * j]; b->lanes = ints[6 * j + 1]; b->N = ints[6 * j + 2];
        b->nz = ints[6 * j + 3]; b->np = ints[6 * j + 4]; b->nw = ints[6 * j + 5];
        b->z_off = longs[5 * j]; b->w_off = longs[5 * j + 1]; b->out_nnz = longs[5 * j + 2];
        if (longs[5 * j + 3] > mw) mw = longs[5 * j + 3];
        if (longs[5 * j + 4] > miw) miw = longs[5 * j + 4];
        long L = b->lanes;
        if (L * b->nz > mz) mz = L * b->nz;
        if (L * b->np > mp) mp = L * b->np;
        if (L * b->nw > mwv) mwv = L * b->nw;
        if (L * b->out_nnz > mout) mout = L * b->out_nnz;
        b->P = xcalloc((size_t)b->np * b->N, sizeof(double));
        if (!b->P) { pl->njob = j; unigait_batch_plan_free(pl); return NULL; }
        if (b->np) memcpy(b->P, P[j], sizeof(double) * b->np * b->N);
        ntask += (b->N + b->lanes - 1) / b->lanes;
    }
    pl->ntask = (int)ntask;
    pl->task_job = xcalloc((size_t)ntask, sizeof(int));
    pl->task_call = xcalloc((size_t)ntask, sizeof(int));
    int ok = pl->task_job && pl->task_call;
    for (int t = 0; t < 2 && ok; t++) {
        Scratch *s = &pl->scratch[t];
        s->w = xcalloc((size_t)mw, sizeof(double)); s->iw = xcalloc((size_t)miw, sizeof(cint));
        s->pz = xcalloc((size_t)mz, sizeof(double)); s->pp = xcalloc((size_t)mp, sizeof(double));
        s->pw = xcalloc((size_t)mwv, sizeof(double)); s->pout = xcalloc((size_t)mout, sizeof(double));
        s->arg = xcalloc(8, sizeof(double *)); s->res = xcalloc(8, sizeof(double *));
        ok = s->w && s->iw && s->pz && s->pp && s->pw && s->pout && s->arg && s->res;
    }
    if (!ok) { unigait_batch_plan_free(pl); return NULL; }
    int t = 0;
    for (int k = 0; k < njob; k++) {
        int j = order[k];
        for (int c = 0; c * pl->job[j].lanes < pl->job[j].N; c++) { pl->task_job[t] = j; pl->task_call[t] = c; t++; }
    }
    return pl;
}

/* job j's parameters (np, N) replaced by P (between runs: the NLP's parameters changed) */
void unigait_batch_plan_set_P(Plan *pl, int j, const double *P) {
    Job *b = &pl->job[j];
    if (b->np) memcpy(b->P, P, sizeof(double) * b->np * b->N);
}

/* columns [first, first + cnt) of the (rows, N) matrix A into `lanes` columns at dst, the last
   one repeated */
static void pad(double *dst, const double *A, int rows, int first, int cnt, int lanes) {
    memcpy(dst, A + (long)first * rows, sizeof(double) * rows * cnt);
    for (int c = cnt; c < lanes; c++) memcpy(dst + (long)c * rows, A + (long)(first + cnt - 1) * rows, sizeof(double) * rows);
}

static void run_task(Plan *pl, Scratch *s, int t) {
    const Job *b = &pl->job[pl->task_job[t]];
    int first = pl->task_call[t] * b->lanes, cnt = b->N - first < b->lanes ? b->N - first : b->lanes;
    const double *Z = pl->Z + b->z_off, *W = b->nw ? pl->W + b->w_off : NULL;
    double *out = pl->out[pl->task_job[t]] + first * b->out_nnz;
    if (cnt == b->lanes) {
        s->arg[0] = Z + (long)first * b->nz;
        s->arg[1] = b->P + (long)first * b->np;
        s->arg[2] = W ? W + (long)first * b->nw : NULL;
        s->res[0] = out;
    } else {
        pad(s->pz, Z, b->nz, first, cnt, b->lanes);
        pad(s->pp, b->P, b->np, first, cnt, b->lanes);
        if (W) pad(s->pw, W, b->nw, first, cnt, b->lanes);
        s->arg[0] = s->pz; s->arg[1] = s->pp; s->arg[2] = W ? s->pw : NULL;
        s->res[0] = s->pout;
    }
    b->f(s->arg, s->res, s->iw, s->w, 0);
    if (cnt != b->lanes) memcpy(out, s->pout, sizeof(double) * cnt * b->out_nnz);
}

static void drain(void *arg, int thread) {
    Plan *pl = arg;
    Scratch *s = &pl->scratch[thread];
    for (;;) {
        int t = __atomic_fetch_add(&pl->next, 1, __ATOMIC_RELAXED);
        if (t >= pl->ntask) return;
        run_task(pl, s, t);
    }
}

/* ---- the worker ---- */
static pthread_mutex_t mtx = PTHREAD_MUTEX_INITIALIZER;
static pthread_cond_t go = PTHREAD_COND_INITIALIZER, done = PTHREAD_COND_INITIALIZER;
typedef void (*pool_fn)(void *arg, int thread);
typedef struct { pool_fn fn; void *arg; } Work;
static Work *current;          /* what the worker is to help with, NULL when none */
static int busy;               /* the worker is in drain() */
static pid_t owner;            /* the process whose worker it is (0: none started) */
#ifndef SPIN_S
#define SPIN_S 0.01
#endif

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

/* ---- the code the worker keeps warm ---- */
#define WARM_MAX 256
#define WARM_CHUNK 8192
static struct { const volatile char *p; size_t n; } warm_seg[WARM_MAX];
static int nwarm;        /* segments [0, nwarm) are set (appended under mtx, read by the worker) */
static int warm_on = 1;  /* unigait_batch_warm_enable */
static int warm_seg_at;  /* the worker's cursor: segment and offset */
static size_t warm_off;

#if defined(__linux__)
typedef struct { const char *addr; const char *start; size_t len; } SegQuery;

static int find_segment(struct dl_phdr_info *info, size_t size, void *data) {
    (void)size;
    SegQuery *q = data;
    for (int i = 0; i < info->dlpi_phnum; i++) {
        const ElfW(Phdr) *ph = &info->dlpi_phdr[i];
        if (ph->p_type != PT_LOAD || !(ph->p_flags & PF_X)) continue;
        const char *a = (const char *)(info->dlpi_addr + ph->p_vaddr);
        if (q->addr >= a && q->addr < a + ph->p_memsz) { q->start = a; q->len = ph->p_memsz; return 1; }
    }
    return 0;
}
#endif

/* Keep the executable segment of the loaded object that holds the function at `fn` warm (once
   per segment).  1 where it is kept, 0 where it cannot be found (not Linux) or the table is
   full.  A segment is never dropped: its library stays loaded, as ctypes never closes the
   libraries it opened (unigait.assembly.batch opens each plan's). */
int unigait_batch_warm_add(const void *fn) {
#if defined(__linux__)
    SegQuery q = {fn, NULL, 0};
    if (!dl_iterate_phdr(find_segment, &q) || !q.start) return 0;
    int ok = 0;
    pthread_mutex_lock(&mtx);
    for (int i = 0; i < nwarm; i++)
        if (warm_seg[i].p == q.start) ok = 1;
    if (!ok && nwarm < WARM_MAX) {
        warm_seg[nwarm].p = q.start; warm_seg[nwarm].n = q.len;
        __atomic_store_n(&nwarm, nwarm + 1, __ATOMIC_RELEASE);
        ok = 1;
    }
    pthread_mutex_unlock(&mtx);
    return ok;
#else
    (void)fn;
    return 0;
#endif
}

void unigait_batch_warm_enable(int on) { __atomic_store_n(&warm_on, on, __ATOMIC_RELAXED); }

static long warm_read; /* bytes the worker has read so far (tests) */

long unigait_batch_warm_read(void) { return __atomic_load_n(&warm_read, __ATOMIC_RELAXED); }

/* the bytes of every segment kept warm */
long unigait_batch_warm_bytes(void) {
    long n = 0;
    int k = __atomic_load_n(&nwarm, __ATOMIC_ACQUIRE);
    for (int i = 0; i < k; i++) n += (long)warm_seg[i].n;
    return n;
}

/* read the next WARM_CHUNK bytes of the segments (a line at a time) from the worker's cursor;
   the bytes read */
static size_t warm_chunk(void) {
    int k = __atomic_load_n(&nwarm, __ATOMIC_ACQUIRE);
    if (!k) return 0;
    if (warm_seg_at >= k) { warm_seg_at = 0; warm_off = 0; }
    const volatile char *p = warm_seg[warm_seg_at].p;
    size_t n = warm_seg[warm_seg_at].n, end = warm_off + WARM_CHUNK < n ? warm_off + WARM_CHUNK : n;
    for (size_t o = warm_off; o < end; o += 64) (void)p[o];
    size_t done = end - warm_off;
    __atomic_store_n(&warm_read, warm_read + (long)done, __ATOMIC_RELAXED);
    warm_off = end;
    if (warm_off >= n) { warm_seg_at++; warm_off = 0; }
    return done;
}

static void *worker(void *unused) {
    (void)unused;
    pthread_mutex_lock(&mtx);
    for (;;) {
        if (!current) { /* spin a while first: the next run is usually a few ms away */
            pthread_mutex_unlock(&mtx);
            double until = now() + SPIN_S;
            long budget = __atomic_load_n(&warm_on, __ATOMIC_RELAXED) ? unigait_batch_warm_bytes() : 0;
            while (!__atomic_load_n(&current, __ATOMIC_ACQUIRE)) {
                if (budget > 0 && __atomic_load_n(&warm_on, __ATOMIC_RELAXED)) { /* off: at once */
                    size_t d = warm_chunk();
                    budget = d ? budget - (long)d : 0;
                } else {
                    for (int i = 0; i < 256; i++) cpu_relax();
                }
                if (now() > until) break;
            }
            pthread_mutex_lock(&mtx);
        }
        while (!current) pthread_cond_wait(&go, &mtx);
        Work w = *current;
        current = NULL;
        busy = 1;
        pthread_mutex_unlock(&mtx);
        w.fn(w.arg, 1);
        pthread_mutex_lock(&mtx);
        busy = 0;
        pthread_cond_signal(&done);
    }
    return NULL;
}

static int have_worker(void) {
    if (owner == getpid()) return 1;
    if (owner != 0) return 0; /* a forked child: its parent's worker is not here */
    pthread_t th;
    pthread_attr_t at;
    pthread_attr_init(&at);
    pthread_attr_setdetachstate(&at, PTHREAD_CREATE_DETACHED);
    int ok = pthread_create(&th, &at, worker, NULL) == 0;
    pthread_attr_destroy(&at);
    owner = ok ? getpid() : -1;
    return ok;
}

/* fn(arg, 0) on the calling thread and, where threads > 1, fn(arg, 1) on the worker at the same
   time; returns when both have.  fn must do all the work when it runs alone: the worker may take
   it late or not at all (then it is not called; fn(arg, 0) has left it nothing).  Not
   re-entrant: one run at a time per process.  (unigait.linsol's condensed factorisation runs its
   rows through this too.) */
void unigait_pool_run(pool_fn fn, void *arg, int threads) {
    Work w = {fn, arg};
    int two = threads > 1 && have_worker();
    if (two) {
        pthread_mutex_lock(&mtx);
        __atomic_store_n(&current, &w, __ATOMIC_RELEASE);
        pthread_cond_signal(&go);
        pthread_mutex_unlock(&mtx);
    }
    fn(arg, 0);
    if (two) {
        pthread_mutex_lock(&mtx);
        current = NULL; /* not taken yet: nothing is left for the worker anyway */
        while (busy) pthread_cond_wait(&done, &mtx);
        pthread_mutex_unlock(&mtx);
    }
}

/* y (n) = A x + c: A in compressed rows (ptr (n + 1), idx and val (ptr[n])), c (n) or NULL.  A
   batch's spline map Z = S x + c (unigait.assembly.batch.CoreBatch with ``smap``): each y[i] sums
   c[i], then its row's terms in column order, the order of CasADi's sparse product it replaces
   (the same bits, without the product's copies of S into its work vector at every call). */
void unigait_spmv(int n, const int *ptr, const int *idx, const double *val, const double *x, const double *c,
                  double *y) {
    for (int i = 0; i < n; i++) {
        double s = c ? c[i] : 0.0;
        for (int k = ptr[i]; k < ptr[i + 1]; k++) s += val[k] * x[idx[k]];
        y[i] = s;
    }
}

/* Evaluate every job on `threads` threads (1 or 2): Z (all the cores' inputs), W (the third
   inputs, or NULL), out[j] job j's output (N_j out_nnz_j values). */
void unigait_batch_run(Plan *pl, const double *Z, const double *W, double **out, int threads) {
    pl->Z = Z; pl->W = W; pl->out = out; pl->next = 0;
    unigait_pool_run(drain, pl, pl->ntask > 1 ? threads : 1);
}
