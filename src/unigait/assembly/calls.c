/* A core batch's CasADi callback in one C call (unigait.assembly.batch.CoreBatch.eval_buffer).

   CasADi calls a Python callback's eval_buffer with a tuple of memoryviews of its inputs and one
   of its outputs.  The Python body of a batch's call (the parameters' check, the memo's compare
   and copies, the spline map, the run) made about ten ctypes calls, one per buffer address and
   per copy: about 20 us a call, against 1.2 us for a callback that does nothing, and a dynamic
   re-plan makes some 125 of them.  Here the same steps run in C, called once through
   ctypes.PyDLL (the GIL held, as it is in a callback), the buffers read through CPython's
   buffer protocol.

   Only functions of CPython's stable ABI (3.11: PyObject_GetBuffer, PyBuffer_Release,
   PyTuple_GetItem) and Py_buffer's layout of that ABI are used; they are declared below and
   resolved in the running interpreter, so no Python headers are needed to compile.  Python falls
   back to its own body where this library does not load. */

#include <stdlib.h>
#include <string.h>
#include <sys/types.h>

typedef struct _object PyObject;
typedef ssize_t Py_ssize_t;
typedef struct {
    void *buf;
    PyObject *obj;
    Py_ssize_t len, itemsize;
    int readonly, ndim;
    char *format;
    Py_ssize_t *shape, *strides, *suboffsets;
    void *internal;
} Py_buffer;
int PyObject_GetBuffer(PyObject *obj, Py_buffer *view, int flags);
void PyBuffer_Release(Py_buffer *view);
PyObject *PyTuple_GetItem(PyObject *tuple, Py_ssize_t i);

typedef void (*run_fn)(void *plan, const double *Z, const double *W, double **out, int threads);
typedef void (*spmv_fn)(int n, const int *ptr, const int *idx, const double *val, const double *x,
                        const double *c, double *y);
typedef void (*set_p_fn)(void *plan, int j, const double *P);

/* The address (and size in bytes) of item i of a tuple of buffers, NULL where it is None (CasADi
   passes None for an output it does not need, or an empty input).  -1: not a buffer. */
static int item(PyObject *tuple, Py_ssize_t i, PyObject *none, void **at, Py_ssize_t *len) {
    PyObject *o = PyTuple_GetItem(tuple, i);
    if (!o) return -1;
    if (o == none) { *at = NULL; *len = 0; return 0; }
    Py_buffer v;
    if (PyObject_GetBuffer(o, &v, 0) != 0) return -1;
    *at = v.buf;
    *len = v.len;
    PyBuffer_Release(&v);  /* CasADi's work vector outlives the call */
    return 0;
}

/* addresses (n) of a tuple's n buffers, NULL for None: 0, or -1 with Python's error set */
int unigait_addresses(PyObject *tuple, int n, PyObject *none, void **out) {
    for (int i = 0; i < n; i++) {
        Py_ssize_t len;
        if (item(tuple, i, none, &out[i], &len) != 0) return -1;
    }
    return 0;
}

/* ------------------------------------------------------------------ the spline map

   Z = S x + c, kept for the last x (its bytes compared): the batches of one oracle take it. */

typedef struct {
    int nZ, nx, known;
    const int *ptr, *idx;
    const double *val, *c;
    double *Z, *x;
    spmv_fn spmv;
} SMap;

SMap *unigait_smap_new(int nZ, int nx, const int *ptr, const int *idx, const double *val, const double *c,
                       double *Z, double *x, void *spmv) {
    SMap *m = calloc(1, sizeof(SMap));
    if (!m) return NULL;
    *m = (SMap){nZ, nx, 0, ptr, idx, val, c, Z, x, (spmv_fn)spmv};
    return m;
}

void unigait_smap_free(SMap *m) { free(m); }

const double *unigait_smap_at(SMap *m, const double *x) {
    size_t n = sizeof(double) * (size_t)m->nx;
    if (!(m->known && memcmp(x, m->x, n) == 0)) {
        m->spmv(m->nZ, m->ptr, m->idx, m->val, x, m->c, m->Z);
        memcpy(m->x, x, n);
        m->known = 1;
    }
    return m->Z;
}

/* ------------------------------------------------------------------ a batch's call */

typedef struct {
    void *plan;
    run_fn run;
    set_p_fn set_p;
    SMap *smap;          /* NULL: the first input is Z itself */
    int njob, nin, nW, nP, memo, known;
    long long hits;
    const long *bytes;   /* each output's size [bytes] */
    double **spare;      /* each output's buffer where CasADi hands none (not memo; made on first need) */
    double **outs;       /* the pointers handed to run (njob) */
    /* the parameters: p_last (nP; NaN at first), and for each (job, row of its P, index into p)
       of npr: the job's P (np_j, N_j) column-major, written and handed to set_p on a change */
    double *p_last;
    int npr;
    const int *pr_job, *pr_row, *pr_idx, *job_np, *job_N;
    double **job_P;
    /* the memo: the last inputs (nin + nW) and outputs */
    double *last_in;
    double **last_out;
} Call;

/* A batch's call.  plan, run and set_p: the batch runner's (batch.c); smap or NULL; bytes (njob)
   each output's size; nin: the first input's entries (x with a spline map, else Z); nW, nP: the
   other inputs' (0: none); the parameter
   rows (npr of job, row, index into p) and each job's np, N and P; p_last (nP, NaN); with memo,
   last_in (nin + nW) and last_out (njob, bytes[j] each).  Every array stays the caller's (kept
   alive by the Python object).  NULL where memory runs out. */
Call *unigait_batch_call_new(void *plan, void *run, void *set_p, SMap *smap, int njob, const long *bytes,
                             int nin, int nW, int nP, int npr, const int *pr_job,
                             const int *pr_row, const int *pr_idx, const int *job_np, const int *job_N,
                             double **job_P, double *p_last, int memo, double *last_in, double **last_out) {
    Call *c = calloc(1, sizeof(Call));
    if (!c) return NULL;
    c->outs = calloc((size_t)(njob > 0 ? njob : 1), sizeof(double *));
    c->spare = calloc((size_t)(njob > 0 ? njob : 1), sizeof(double *));
    if (!c->outs || !c->spare) { free(c->outs); free(c->spare); free(c); return NULL; }
    c->plan = plan; c->run = (run_fn)run; c->set_p = (set_p_fn)set_p; c->smap = smap;
    c->njob = njob; c->nin = nin; c->nW = nW; c->nP = nP; c->memo = memo;
    c->bytes = bytes;
    c->npr = npr; c->pr_job = pr_job; c->pr_row = pr_row; c->pr_idx = pr_idx;
    c->job_np = job_np; c->job_N = job_N; c->job_P = job_P; c->p_last = p_last;
    c->last_in = last_in; c->last_out = last_out;
    return c;
}

void unigait_batch_call_free(Call *c) {
    if (!c) return;
    for (int j = 0; j < c->njob; j++) free(c->spare[j]);
    free(c->spare);
    free(c->outs);
    free(c);
}

long long unigait_batch_call_hits(const Call *c) { return c->hits; }

void unigait_batch_call_forget(Call *c) { c->known = 0; }

/* The parameters p (nP) into the jobs' P where they changed since the last call (the memo's
   outputs were at the old ones: forgotten).  NaN in p_last matches nothing. */
static void parameters(Call *c, const double *p) {
    if (memcmp(p, c->p_last, sizeof(double) * (size_t)c->nP) == 0) return;
    for (int q = 0; q < c->npr; q++) {
        int j = c->pr_job[q], np = c->job_np[j], N = c->job_N[j];
        double *P = c->job_P[j], v = p[c->pr_idx[q]];
        for (int col = 0; col < N; col++) P[c->pr_row[q] + (long)col * np] = v;
    }
    for (int j = 0, last = -1; j < c->npr; j++)  /* each job once, in order */
        if (c->pr_job[j] != last) { last = c->pr_job[j]; c->set_p(c->plan, last, c->job_P[last]); }
    memcpy(c->p_last, p, sizeof(double) * (size_t)c->nP);
    c->known = 0;
}

/* CasADi's eval_buffer: arg (x or Z[, W][, p]) and res (njob) tuples of buffers (None where
   absent), threads 1 or 2.  0; -1 with Python's error set (an item not a buffer); -2 where
   memory ran out. */
int unigait_batch_call(Call *c, PyObject *arg, PyObject *res, PyObject *none, int threads) {
    void *in[3] = {NULL, NULL, NULL};
    int n_in = 1 + (c->nW > 0) + (c->nP > 0);
    for (int i = 0; i < n_in; i++) {
        Py_ssize_t len;
        if (item(arg, i, none, &in[i], &len) != 0) return -1;
    }
    if (c->nP && in[n_in - 1]) parameters(c, (const double *)in[n_in - 1]);
    const double *X = in[0], *W = c->nW ? in[1] : NULL;
    if (c->memo) {
        size_t nz = sizeof(double) * (size_t)c->nin, nw = sizeof(double) * (size_t)c->nW;
        char *last = (char *)c->last_in;
        if (c->known && memcmp(X, last, nz) == 0 && (!W || memcmp(W, last + nz, nw) == 0)) {
            c->hits++;
        } else {
            c->known = 0;  /* until the outputs are in */
            for (int j = 0; j < c->njob; j++) c->outs[j] = c->last_out[j];
            c->run(c->plan, c->smap ? unigait_smap_at(c->smap, X) : X, W, c->outs, threads);
            memcpy(last, X, nz);
            if (W) memcpy(last + nz, W, nw);
            c->known = 1;
        }
        for (int j = 0; j < c->njob; j++) {
            void *r;
            Py_ssize_t len;
            if (item(res, j, none, &r, &len) != 0) return -1;
            if (r && len >= c->bytes[j]) memcpy(r, c->last_out[j], (size_t)c->bytes[j]);
        }
        return 0;
    }
    for (int j = 0; j < c->njob; j++) {
        void *r;
        Py_ssize_t len;
        if (item(res, j, none, &r, &len) != 0) return -1;
        if (r && len >= c->bytes[j]) {
            c->outs[j] = (double *)r;
        } else {  /* an output CasADi does not need: into a buffer of this call's */
            if (!c->spare[j] && !(c->spare[j] = malloc((size_t)(c->bytes[j] > 0 ? c->bytes[j] : 1)))) return -2;
            c->outs[j] = c->spare[j];
        }
    }
    c->run(c->plan, c->smap ? unigait_smap_at(c->smap, X) : X, W, c->outs, threads);
    return 0;
}
