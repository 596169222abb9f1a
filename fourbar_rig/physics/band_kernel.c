/* The band matrix product of fourbar_rig.physics.band_rows (see its docstring for the storage
 * and why it is compiled):
 *
 *   band_dot(D, x, y, accumulate):  y[i, c] (+)= sum_d A_c[i, j] x[j, c],  j = i + d - hb,
 *
 * A_c the band matrix of column c, stored by its nd = 2 hb + 1 diagonals indexed by column
 * (scipy's DIA convention): A_c[j - (d - hb), j] = D[d, j, c] for D of shape (nd, n, m), one
 * matrix a column (the instants of a revolution); D of shape (nd, n) is one matrix for every
 * column (a mean matrix on a spectrum).  x and y are (n, m); every buffer C-contiguous
 * float64, y writable and apart from D and x.  Terms are added in the order of d, as scipy's
 * DIA product adds them.  Built without floating-point contraction (setup.py). */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <string.h>

static int get_array(PyObject *obj, Py_buffer *view, int flags, const char *name)
{
    if (PyObject_GetBuffer(obj, view, flags | PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return -1;
    if (view->itemsize != 8 || !view->format || strcmp(view->format, "d") != 0) {
        PyErr_Format(PyExc_TypeError, "band_dot: %s must be a float64 buffer", name);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

static int overlap(const Py_buffer *a, const Py_buffer *b)
{
    const char *a0 = a->buf, *b0 = b->buf;
    return a0 < b0 + b->len && b0 < a0 + a->len;
}

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
/* compiled for AVX2 and the x86-64 baseline, chosen at load time (as dtw_kernel.c's cells);
 * the same IEEE operations either way (no FMA: -ffp-contract=off), so the same bits */
__attribute__((target_clones("avx2", "default")))
#endif
static void product(const double *D, int per_column, const double *x, double *y,
                    Py_ssize_t nd, Py_ssize_t n, Py_ssize_t m, int accumulate)
{
    const Py_ssize_t hb = (nd - 1) / 2;
    for (Py_ssize_t i = 0; i < n; i++) {
        double *restrict yi = y + i * m;
        if (!accumulate)
            memset(yi, 0, sizeof(double) * (size_t)m);
        const Py_ssize_t d0 = hb - i > 0 ? hb - i : 0;                  /* 0 <= j */
        const Py_ssize_t d1 = hb + n - 1 - i < nd - 1 ? hb + n - 1 - i : nd - 1; /* j < n */
        for (Py_ssize_t d = d0; d <= d1; d++) {
            const Py_ssize_t j = i + d - hb;
            const double *restrict xj = x + j * m;
            if (per_column) {
                const double *restrict a = D + (d * n + j) * m;
                for (Py_ssize_t c = 0; c < m; c++)
                    yi[c] += a[c] * xj[c];
            } else {
                const double a = D[d * n + j];
                for (Py_ssize_t c = 0; c < m; c++)
                    yi[c] += a * xj[c];
            }
        }
    }
}

static PyObject *band_dot(PyObject *self, PyObject *args)
{
    PyObject *Do, *xo, *yo;
    int accumulate;
    Py_buffer Db, xb, yb;
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOp:band_dot", &Do, &xo, &yo, &accumulate))
        return NULL;
    if (get_array(Do, &Db, PyBUF_SIMPLE, "D") < 0)
        return NULL;
    if (get_array(xo, &xb, PyBUF_SIMPLE, "x") < 0) {
        PyBuffer_Release(&Db);
        return NULL;
    }
    if (get_array(yo, &yb, PyBUF_WRITABLE, "y") < 0) {
        PyBuffer_Release(&Db);
        PyBuffer_Release(&xb);
        return NULL;
    }
    const char *bad = NULL;
    Py_ssize_t nd = 0, n = 0, m = 0;
    if (xb.ndim != 2 || yb.ndim != 2 || xb.shape[0] != yb.shape[0]
            || xb.shape[1] != yb.shape[1])
        bad = "x and y must be 2-D arrays of one shape (n, m)";
    else {
        n = xb.shape[0];
        m = xb.shape[1];
        if ((Db.ndim != 2 && Db.ndim != 3) || Db.shape[0] % 2 != 1 || Db.shape[1] != n
                || (Db.ndim == 3 && Db.shape[2] != m))
            bad = "D must be (nd, n) or (nd, n, m) with nd odd, x and y (n, m)";
        else if (overlap(&yb, &xb) || overlap(&yb, &Db))
            bad = "y must not share memory with D or x";
        nd = Db.shape[0];
    }
    if (!bad) {
        Py_BEGIN_ALLOW_THREADS
        product((const double *)Db.buf, Db.ndim == 3, (const double *)xb.buf,
                (double *)yb.buf, nd, n, m, accumulate);
        Py_END_ALLOW_THREADS
    }
    PyBuffer_Release(&Db);
    PyBuffer_Release(&xb);
    PyBuffer_Release(&yb);
    if (bad) {
        PyErr_Format(PyExc_ValueError, "band_dot: %s", bad);
        return NULL;
    }
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"band_dot", band_dot, METH_VARARGS,
     "band_dot(D, x, y, accumulate) -> None: y (+)= the band matrices D times x "
     "(fourbar_rig.physics.band_rows)."},
    {NULL, NULL, 0, NULL}
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "band_kernel",
    "Compiled band matrix product of fourbar_rig.physics.band_rows.", -1, methods,
    NULL, NULL, NULL, NULL
};

PyMODINIT_FUNC PyInit_band_kernel(void)
{
    return PyModule_Create(&module);
}
