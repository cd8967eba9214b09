/*
 * Serial N_Vector kernels with the library's arithmetic (see tank_nvector.h). The equality tests below
 * select the same special cases as the library's serial kernels; they are exact comparisons on purpose,
 * written with islessgreater/isunordered because of -Wfloat-equal.
 */
#include "tank_nvector.h"

#include <math.h>
#include <nvector/nvector_serial.h>
#include <stdbool.h>

/* a == b as IEEE compares it (false for a NaN, +0 equals -0). */
static bool eq(double a, double b)
{
    return !islessgreater(a, b) && !isunordered(a, b);
}

static void linear_sum(sunrealtype a, N_Vector x, sunrealtype b, N_Vector y, N_Vector z)
{
    const sunindextype n = NV_LENGTH_S(x);
    const sunrealtype *xd = NV_DATA_S(x);
    const sunrealtype *yd = NV_DATA_S(y);
    sunrealtype *zd = NV_DATA_S(z);
    /* The library's case order: y += a x, x += b y, x + y, x - y or y - x, c v1 + v2, c v1 - v2,
     * a (x + y), a (x - y), then a x + b y. */
    if (eq(b, 1.0) && z == y) {
        if (eq(a, 1.0)) {
            for (sunindextype i = 0; i < n; i++) {
                zd[i] += xd[i];
            }
        } else if (eq(a, -1.0)) {
            for (sunindextype i = 0; i < n; i++) {
                zd[i] -= xd[i];
            }
        } else {
            for (sunindextype i = 0; i < n; i++) {
                zd[i] += a * xd[i];
            }
        }
        return;
    }
    if (eq(a, 1.0) && z == x) {
        linear_sum(b, y, 1.0, x, x);
        return;
    }
    if (eq(a, 1.0) && eq(b, 1.0)) {
        for (sunindextype i = 0; i < n; i++) {
            zd[i] = xd[i] + yd[i];
        }
        return;
    }
    const bool a_one = eq(a, 1.0);
    if ((a_one && eq(b, -1.0)) || (eq(a, -1.0) && eq(b, 1.0))) {
        const sunrealtype *p = a_one ? xd : yd; /* p - m */
        const sunrealtype *m = a_one ? yd : xd;
        for (sunindextype i = 0; i < n; i++) {
            zd[i] = p[i] - m[i];
        }
        return;
    }
    if (a_one || eq(b, 1.0)) {
        const sunrealtype c = a_one ? b : a; /* c v1 + v2 */
        const sunrealtype *v1 = a_one ? yd : xd;
        const sunrealtype *v2 = a_one ? xd : yd;
        for (sunindextype i = 0; i < n; i++) {
            zd[i] = c * v1[i] + v2[i];
        }
        return;
    }
    const bool a_minus = eq(a, -1.0);
    if (a_minus || eq(b, -1.0)) {
        const sunrealtype c = a_minus ? b : a; /* c v1 - v2 */
        const sunrealtype *v1 = a_minus ? yd : xd;
        const sunrealtype *v2 = a_minus ? xd : yd;
        for (sunindextype i = 0; i < n; i++) {
            zd[i] = c * v1[i] - v2[i];
        }
        return;
    }
    if (eq(a, b)) {
        for (sunindextype i = 0; i < n; i++) {
            zd[i] = a * (xd[i] + yd[i]);
        }
        return;
    }
    if (eq(a, -b)) {
        for (sunindextype i = 0; i < n; i++) {
            zd[i] = a * (xd[i] - yd[i]);
        }
        return;
    }
    for (sunindextype i = 0; i < n; i++) {
        zd[i] = a * xd[i] + b * yd[i];
    }
}

static void set_const(sunrealtype c, N_Vector z)
{
    const sunindextype n = NV_LENGTH_S(z);
    sunrealtype *zd = NV_DATA_S(z);
    for (sunindextype i = 0; i < n; i++) {
        zd[i] = c;
    }
}

/* c x; c = 1 and c = -1 (the library's copy and negation) give the same bits as the product. */
static void scale(sunrealtype c, N_Vector x, N_Vector z)
{
    const sunindextype n = NV_LENGTH_S(x);
    const sunrealtype *xd = NV_DATA_S(x);
    sunrealtype *zd = NV_DATA_S(z);
    if (eq(c, 1.0)) {
        for (sunindextype i = 0; i < n; i++) {
            zd[i] = xd[i];
        }
    } else if (eq(c, -1.0)) {
        for (sunindextype i = 0; i < n; i++) {
            zd[i] = -xd[i];
        }
    } else {
        for (sunindextype i = 0; i < n; i++) {
            zd[i] = c * xd[i];
        }
    }
}

static void vabs(N_Vector x, N_Vector z)
{
    const sunindextype n = NV_LENGTH_S(x);
    const sunrealtype *xd = NV_DATA_S(x);
    sunrealtype *zd = NV_DATA_S(z);
    for (sunindextype i = 0; i < n; i++) {
        zd[i] = fabs(xd[i]);
    }
}

static void inv(N_Vector x, N_Vector z)
{
    const sunindextype n = NV_LENGTH_S(x);
    const sunrealtype *xd = NV_DATA_S(x);
    sunrealtype *zd = NV_DATA_S(z);
    for (sunindextype i = 0; i < n; i++) {
        zd[i] = 1.0 / xd[i];
    }
}

static sunrealtype wsqrsum(N_Vector x, N_Vector w)
{
    const sunindextype n = NV_LENGTH_S(x);
    const sunrealtype *xd = NV_DATA_S(x);
    const sunrealtype *wd = NV_DATA_S(w);
    sunrealtype sum = 0.0;
    for (sunindextype i = 0; i < n; i++) {
        const sunrealtype p = xd[i] * wd[i];
        sum += p * p;
    }
    return sum;
}

static sunrealtype wrms_norm(N_Vector x, N_Vector w)
{
    const sunrealtype mean = wsqrsum(x, w) / (sunrealtype)NV_LENGTH_S(x);
    return mean <= 0.0 ? 0.0 : sqrt(mean);
}

static sunrealtype vmin(N_Vector x)
{
    const sunindextype n = NV_LENGTH_S(x);
    const sunrealtype *xd = NV_DATA_S(x);
    sunrealtype m = xd[0];
    for (sunindextype i = 1; i < n; i++) {
        if (xd[i] < m) {
            m = xd[i];
        }
    }
    return m;
}

int tank_nvector_use_fast_ops(N_Vector v)
{
    if (v == NULL || v->ops == NULL || N_VGetVectorID(v) != SUNDIALS_NVEC_SERIAL) {
        return -1;
    }
    v->ops->nvlinearsum = linear_sum;
    v->ops->nvconst = set_const;
    v->ops->nvscale = scale;
    v->ops->nvabs = vabs;
    v->ops->nvinv = inv;
    v->ops->nvwrmsnorm = wrms_norm;
    v->ops->nvwsqrsumlocal = wsqrsum;
    v->ops->nvmin = vmin;
    return 0;
}
