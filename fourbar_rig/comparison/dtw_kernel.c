/* The banded DTW recursion of fourbar_rig.comparison.dtw (see its docstring for the algorithm,
 * the tie rule and why it is compiled): band_sums(c, t, r) -> (D, sum |c - t|, sum |t|) at
 * (n-1, n-1) along the optimal path in the Sakoe-Chiba band |i - j| <= r.
 *
 * c, t: C-contiguous float64 buffers of one length n >= 1 (numpy arrays); 0 <= r <= n - 1.
 * The sweep runs along anti-diagonals i + j = k: a cell needs only the two diagonals before
 * its own, so a diagonal's cells are independent, and the loop over them is branch-free
 * (selects, not jumps) and vectorised.  Each cell does the operations of the row-wise
 * recursion, in the same order, so the sums are the same to the bit; only the order in which
 * independent cells are visited changed.  Memory O(n + r): c reversed and three diagonals of
 * (D, E, R) rows.  Built without floating-point contraction (-ffp-contract=off, setup.py) so
 * every operation is the IEEE double operation the recursion names: the result does not
 * depend on the CPU. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdlib.h>

static int get_vector(PyObject *obj, Py_buffer *view, const char *name)
{
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return -1;
    if (view->ndim != 1 || view->itemsize != 8 || !view->format
            || strcmp(view->format, "d") != 0) {
        PyErr_Format(PyExc_TypeError, "band_sums: %s must be a 1-D float64 buffer", name);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

/* One anti-diagonal k = i + j of the band.  Its cells are independent of one another (each
 * needs only diagonals k-1 and k-2), so the loop has no carried dependency and vectorises.
 * Cell (i, j) has w = j - i + r in 0..2r, of the parity p of k + r, and is stored at slot
 * (w - p)/2 + 1 of the diagonal's D, E and R rows (slots 0 and r + 2 hold INFINITY, as does
 * every slot off the matrix).  Its predecessors, at slot s: vertical (i-1, j), w + 1 on
 * k-1, at s + p; horizontal (i, j-1), w - 1 on k-1, at s + p - 1; diagonal (i-1, j-1), w on
 * k-2, at s.  crev is c reversed: i falls by one as the slot rises, j rises by one. */
typedef struct { double *D, *E, *R; } Diagonal;

/* m cells of a diagonal: the predecessors' (D, E, R) vertical v*, horizontal h*, diagonal g*;
 * the local cost from cr and tt (restrict parameters: no written row overlaps a read one, so
 * the loop vectorises). */
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
/* compiled twice, for AVX2 (4-wide selects: ~3x the throughput of SSE2's emulated blends)
 * and the x86-64 baseline, chosen at load time by the CPU; the same IEEE operations either
 * way (no FMA: -ffp-contract=off), so the same bits */
__attribute__((target_clones("avx2", "default")))
#endif
static void cells(Py_ssize_t m, const double *restrict cr,
                  const double *restrict tt, const double *restrict vD,
                  const double *restrict vE, const double *restrict vR,
                  const double *restrict hD, const double *restrict hE,
                  const double *restrict hR, const double *restrict gD,
                  const double *restrict gE, const double *restrict gR, double *restrict D,
                  double *restrict E, double *restrict R)
{
    for (Py_ssize_t s = 0; s < m; s++) {
        const double diff = cr[s] - tt[s];
        const double vd = vD[s], ve = vE[s], vr = vR[s];
        const double hd = hD[s], he = hE[s], hr = hR[s];
        const double gd = gD[s], ge = gE[s], gr = gR[s];
        /* vertical (i-1, j) first, then horizontal (i, j-1), then diagonal (i-1, j-1) */
        const double bd = hd < vd ? hd : vd, be = hd < vd ? he : ve, br = hd < vd ? hr : vr;
        const double cd = gd < bd ? gd : bd, ce = gd < bd ? ge : be, cc = gd < bd ? gr : br;
        D[s] = cd + diff * diff;
        E[s] = ce + fabs(diff);
        R[s] = cc + fabs(tt[s]);
    }
}

static void diagonal(const double *crev, const double *t, Py_ssize_t n, Py_ssize_t r,
                     Py_ssize_t k, Diagonal d1, Diagonal d2, Diagonal d0)
{
    const Py_ssize_t p = (k + r) & 1;
    /* v = j - i in [max(-r, -k, k - 2(n-1)), min(r, k, 2(n-1) - k)], of the parity of k */
    Py_ssize_t vlo = -r, vhi = r;
    if (-k > vlo) vlo = -k;
    if (k - 2 * (n - 1) > vlo) vlo = k - 2 * (n - 1);
    if (k < vhi) vhi = k;
    if (2 * (n - 1) - k < vhi) vhi = 2 * (n - 1) - k;
    if (((vlo + r) & 1) != p) vlo++;
    if (((vhi + r) & 1) != p) vhi--;
    const Py_ssize_t lo = (vlo + r - p) / 2 + 1, hi = (vhi + r - p) / 2 + 1;   /* slots */
    for (Py_ssize_t s = 1; s < lo; s++)
        d0.D[s] = INFINITY;
    for (Py_ssize_t s = hi + 1; s <= r + 1; s++)
        d0.D[s] = INFINITY;
    /* at slot lo: i = (k - vlo) / 2, j = (k + vlo) / 2, and crev[n - 1 - i] = c[i] */
    const Py_ssize_t v = lo + p, h = lo + p - 1;
    cells(hi - lo + 1, crev + (n - 1 - (k - vlo) / 2), t + (k + vlo) / 2,
          d1.D + v, d1.E + v, d1.R + v, d1.D + h, d1.E + h, d1.R + h,
          d2.D + lo, d2.E + lo, d2.R + lo, d0.D + lo, d0.E + lo, d0.R + lo);
}

/* (D, E, R) at (n-1, n-1); work: n + 9 (r + 3) doubles (c reversed, three diagonals). */
static void sweep(const double *c, const double *t, Py_ssize_t n, Py_ssize_t r,
                  double *work, double out[3])
{
    const Py_ssize_t len = r + 3;
    double *crev = work, *rows = work + n;
    for (Py_ssize_t i = 0; i < n; i++)
        crev[n - 1 - i] = c[i];
    Diagonal d[3];
    for (int q = 0; q < 3; q++) {
        d[q].D = rows + 3 * q * len;
        d[q].E = d[q].D + len;
        d[q].R = d[q].E + len;
        for (Py_ssize_t s = 0; s < len; s++) {
            d[q].D[s] = INFINITY; d[q].E[s] = 0.0; d[q].R[s] = 0.0;
        }
    }
    /* k = 0: the cell (0, 0) after a virtual (0, -1) of D 0, as in the row-wise recursion:
     * (D, E, R) = (d^2, |d|, |t_0|), at w = r */
    Diagonal d0 = d[0], d1 = d[1], d2 = d[2];
    const double diff = c[0] - t[0];
    Py_ssize_t s = (r - (r & 1)) / 2 + 1;
    d0.D[s] = diff * diff; d0.E[s] = fabs(diff); d0.R[s] = fabs(t[0]);
    for (Py_ssize_t k = 1; k <= 2 * (n - 1); k++) {
        Diagonal swap = d2; d2 = d1; d1 = d0; d0 = swap;
        diagonal(crev, t, n, r, k, d1, d2, d0);
    }
    s = (r - ((2 * (n - 1) + r) & 1)) / 2 + 1;          /* (n-1, n-1): w = r */
    out[0] = d0.D[s]; out[1] = d0.E[s]; out[2] = d0.R[s];
}

static PyObject *band_sums(PyObject *self, PyObject *args)
{
    PyObject *co, *to;
    Py_ssize_t r;
    Py_buffer cb, tb;
    double out[3];
    (void)self;
    if (!PyArg_ParseTuple(args, "OOn:band_sums", &co, &to, &r))
        return NULL;
    if (get_vector(co, &cb, "c") < 0)
        return NULL;
    if (get_vector(to, &tb, "t") < 0) {
        PyBuffer_Release(&cb);
        return NULL;
    }
    const Py_ssize_t n = cb.shape[0];
    if (n < 1 || tb.shape[0] != n || r < 0 || r > n - 1) {
        PyBuffer_Release(&cb);
        PyBuffer_Release(&tb);
        PyErr_SetString(PyExc_ValueError, "band_sums: need two signals of one length n >= 1 "
                        "and 0 <= r <= n - 1");
        return NULL;
    }
    double *rows = malloc(sizeof(double) * ((size_t)n + 9 * (size_t)(r + 3)));
    if (!rows) {
        PyBuffer_Release(&cb);
        PyBuffer_Release(&tb);
        return PyErr_NoMemory();
    }
    Py_BEGIN_ALLOW_THREADS
    sweep((const double *)cb.buf, (const double *)tb.buf, n, r, rows, out);
    Py_END_ALLOW_THREADS
    free(rows);
    PyBuffer_Release(&cb);
    PyBuffer_Release(&tb);
    return Py_BuildValue("(ddd)", out[0], out[1], out[2]);
}

static PyMethodDef methods[] = {
    {"band_sums", band_sums, METH_VARARGS,
     "band_sums(c, t, r) -> (D, sum|c-t|, sum|t|) at (n-1, n-1) of the banded DTW "
     "(fourbar_rig.comparison.dtw)."},
    {NULL, NULL, 0, NULL}
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "dtw_kernel",
    "Compiled banded DTW recursion of fourbar_rig.comparison.dtw.", -1, methods,
    NULL, NULL, NULL, NULL
};

PyMODINIT_FUNC PyInit_dtw_kernel(void)
{
    return PyModule_Create(&module);
}
