/* The step recursion of fourbar_rig.realtime.crank_angle_integrator (see its docstring for why
 * it is compiled):
 *
 *   affine_steps(R, r, c, idx, X):  for k = 0 .. K-1, with i = idx[k], x = X[k], y = X[k+1]:
 *     y[2n + q] = sum_j R[i, j, q] x[j] + r[i, q]          q < p   (a1 and the internal variables)
 *     y[d]      = c[i,0,0] x[d] + c[i,0,1] x[n+d] + c[i,0,2] x[2n+d] + c[i,0,3] a1[d]   (u1)
 *     y[n + d]  = c[i,1,0] x[d] + c[i,1,1] x[n+d] + c[i,1,2] x[2n+d] + c[i,1,3] a1[d]   (v1)
 *
 * i.e. x[k+1] = A[i] x[k] + b[i] for step maps whose (u, v) rows are Newmark's update of
 * (u, v, a, a1) (step_algebra.affine_maps): only the rows from 2n on, transposed (R: (N, m, p),
 * r: (N, p), p = m - 2n), and the update coefficients (c: (N, 2, 4)) are stored, a third of the
 * full maps for an elastic state (m = 3n).  The product runs by columns (each row's sum in the
 * order of j, the rows independent: vectorised without reassociation).  idx: int64 (K,),
 * each in [0, N); X: (K + 1, m), X[0] given, rows 1..K written.  Every buffer C-contiguous, X writable and apart from the others.  Built
 * without floating-point contraction (setup.py). */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <string.h>

static int get_array(PyObject *obj, Py_buffer *view, int flags, const char *name,
                     const char *format)
{
    if (PyObject_GetBuffer(obj, view, flags | PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return -1;
    /* int64 is 'l' on LP64 systems and 'q' elsewhere: either, 8 bytes */
    if (view->itemsize != 8 || !view->format || (strcmp(view->format, format) != 0
            && !(format[0] == 'q' && strcmp(view->format, "l") == 0))) {
        PyErr_Format(PyExc_TypeError, "affine_steps: %s must be a %s buffer", name,
                     format[0] == 'd' ? "float64" : "int64");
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
static void steps(const double *R, const double *r, const double *c, const int64_t *idx,
                  double *X, Py_ssize_t K, Py_ssize_t p, Py_ssize_t m)
{
    const Py_ssize_t n = (m - p) / 2;
    for (Py_ssize_t k = 0; k < K; k++) {
        const Py_ssize_t i = (Py_ssize_t)idx[k];
        const double *restrict x = X + k * m;
        double *restrict y = X + (k + 1) * m;
        const double *restrict Ri = R + i * p * m;
        const double *restrict ri = r + i * p;
        const double *restrict ci = c + i * 8;
        double *restrict acc = y + 2 * n;
        for (Py_ssize_t q = 0; q < p; q++)
            acc[q] = 0.0;
        for (Py_ssize_t j = 0; j < m; j++) {        /* by columns: independent rows, SIMD */
            const double *restrict col = Ri + j * p;
            const double xj = x[j];
            for (Py_ssize_t q = 0; q < p; q++)
                acc[q] += col[q] * xj;
        }
        for (Py_ssize_t q = 0; q < p; q++)
            acc[q] += ri[q];
        const double *a1 = acc;
        for (Py_ssize_t d = 0; d < n; d++) {
            y[d] = ci[0] * x[d] + ci[1] * x[n + d] + ci[2] * x[2 * n + d] + ci[3] * a1[d];
            y[n + d] = ci[4] * x[d] + ci[5] * x[n + d] + ci[6] * x[2 * n + d] + ci[7] * a1[d];
        }
    }
}

static PyObject *affine_steps(PyObject *self, PyObject *args)
{
    PyObject *obj[5];
    Py_buffer b[5];
    static const char *names[5] = {"R", "r", "c", "idx", "X"};
    (void)self;
    if (!PyArg_ParseTuple(args, "OOOOO:affine_steps", &obj[0], &obj[1], &obj[2], &obj[3],
                          &obj[4]))
        return NULL;
    int got = 0;
    for (; got < 5; got++)
        if (get_array(obj[got], &b[got], got == 4 ? PyBUF_WRITABLE : PyBUF_SIMPLE,
                      names[got], got == 3 ? "q" : "d") < 0)
            break;
    const char *bad = NULL;
    Py_ssize_t N = 0, p = 0, m = 0, K = 0;
    if (got == 5) {
        if (b[0].ndim != 3 || b[4].ndim != 2 || b[3].ndim != 1)
            bad = "R must be (N, m, p), idx (K,) and X (K + 1, m)";
        else {
            N = b[0].shape[0];
            m = b[0].shape[1];
            p = b[0].shape[2];
            K = b[3].shape[0];
            if (b[4].shape[0] != K + 1 || b[4].shape[1] != m)
                bad = "X must be (K + 1, m) for idx (K,) and R (N, m, p)";
            else if (p > m || (m - p) % 2 != 0)
                bad = "R's rows p must leave an even count m - p (the u and v rows)";
            else if (b[1].ndim != 2 || b[1].shape[0] != N || b[1].shape[1] != p)
                bad = "r must be (N, p) for R (N, m, p)";
            else if (b[2].ndim != 3 || b[2].shape[0] != N || b[2].shape[1] != 2
                     || b[2].shape[2] != 4)
                bad = "c must be (N, 2, 4) for R (N, m, p)";
            else if (overlap(&b[4], &b[0]) || overlap(&b[4], &b[1]) || overlap(&b[4], &b[2])
                     || overlap(&b[4], &b[3]))
                bad = "X must not share memory with R, r, c or idx";
            else {
                const int64_t *ix = (const int64_t *)b[3].buf;
                for (Py_ssize_t k = 0; k < K; k++)
                    if (ix[k] < 0 || ix[k] >= N) {
                        bad = "every idx must lie in [0, N)";
                        break;
                    }
            }
        }
        if (!bad) {
            Py_BEGIN_ALLOW_THREADS
            steps((const double *)b[0].buf, (const double *)b[1].buf,
                  (const double *)b[2].buf, (const int64_t *)b[3].buf, (double *)b[4].buf,
                  K, p, m);
            Py_END_ALLOW_THREADS
        }
    }
    for (int q = 0; q < got; q++)
        PyBuffer_Release(&b[q]);
    if (got < 5)
        return NULL;
    if (bad) {
        PyErr_Format(PyExc_ValueError, "affine_steps: %s", bad);
        return NULL;
    }
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"affine_steps", affine_steps, METH_VARARGS,
     "affine_steps(R, r, c, idx, X) -> None: X[k+1] = A[idx[k]] X[k] + b[idx[k]] from the "
     "maps' rows 2n.. and Newmark's update (fourbar_rig.realtime.crank_angle_integrator)."},
    {NULL, NULL, 0, NULL}
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "step_kernel",
    "Compiled step recursion of fourbar_rig.realtime.crank_angle_integrator.", -1, methods,
    NULL, NULL, NULL, NULL
};

PyMODINIT_FUNC PyInit_step_kernel(void)
{
    return PyModule_Create(&module);
}
