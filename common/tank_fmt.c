#include "tank_fmt.h"

#include <float.h>
#include <math.h>
#include <stdio.h>

/* 10^k, exact in long double for k <= 27 (5^27 < 2^64). */
static long double pow10_exact(int k)
{
    static const long double table[28] = {
        1e0L,  1e1L,  1e2L,  1e3L,  1e4L,  1e5L,  1e6L,  1e7L,  1e8L,  1e9L,  1e10L, 1e11L, 1e12L, 1e13L,
        1e14L, 1e15L, 1e16L, 1e17L, 1e18L, 1e19L, 1e20L, 1e21L, 1e22L, 1e23L, 1e24L, 1e25L, 1e26L, 1e27L};
    return table[k];
}

static int slow(char *buf, size_t size, double v, int digits)
{
    return snprintf(buf, size, "%.*g", digits, v);
}

/* |v| scaled to [10^(digits-1), 10^digits) with decimal exponent *e, or a negative return if the scale
 * falls outside the exact powers of ten. */
static int scale(double a, int digits, int *e, long double *scaled)
{
    int x = (int)floor(log10(a));
    for (int tries = 0; tries < 3; tries++) {
        const int k = digits - 1 - x;
        if (k > 27 || k < -27) {
            return -1;
        }
        const long double s = k >= 0 ? (long double)a * pow10_exact(k) : (long double)a / pow10_exact(-k);
        if (s < pow10_exact(digits - 1)) {
            x--;
        } else if (s >= pow10_exact(digits)) {
            x++;
        } else {
            *e = x;
            *scaled = s;
            return 0;
        }
    }
    return -1;
}

int tank_fmt_g(char *buf, size_t size, double v, int digits)
{
    if (buf == NULL || size < TANK_FMT_G_MIN || digits < 1 || digits > 17) {
        return -1;
    }
    const double a = fabs(v);
    if (!(a > 0.0) && !isnan(v)) {
        /* Zero is common in the outputs (flows that are off): "0", or "-0" for negative zero. */
        size_t n = 0;
        if (signbit(v)) {
            buf[n++] = '-';
        }
        buf[n++] = '0';
        buf[n] = '\0';
        return (int)n;
    }
    if (LDBL_MANT_DIG < 64 || !isfinite(v)) {
        return slow(buf, size, v, digits);
    }
    int e = 0;
    long double s = 0.0L;
    if (scale(a, digits, &e, &s) != 0) {
        return slow(buf, size, v, digits);
    }
    const long double fl = floorl(s);
    const long double frac = s - fl;
    if (fabsl(frac - 0.5L) < 0.01L) {
        return slow(buf, size, v, digits);
    }
    unsigned long long d = (unsigned long long)fl + (frac > 0.5L ? 1u : 0u);
    if ((long double)d >= pow10_exact(digits)) {
        d /= 10u; /* 99..9.6 rounds to 10^digits: the exponent grows by one, the digits are 10..0 */
        e++;
    }
    char dig[17] = {0}; /* digits is 1..17: every used slot is written below */
    for (int i = digits - 1; i >= 0; i--) {
        dig[i] = (char)('0' + (int)(d % 10u));
        d /= 10u;
    }
    /* %g drops trailing zeros (and the point if nothing follows). */
    int last = digits - 1;
    while (last > 0 && dig[last] == '0') {
        last--;
    }
    size_t n = 0;
    if (v < 0.0) {
        buf[n++] = '-';
    }
    if (e < -4 || e >= digits) {
        buf[n++] = dig[0];
        if (last > 0) {
            buf[n++] = '.';
            for (int i = 1; i <= last; i++) {
                buf[n++] = dig[i];
            }
        }
        buf[n++] = 'e';
        buf[n++] = e < 0 ? '-' : '+';
        const int ae = e < 0 ? -e : e;
        if (ae >= 100) {
            buf[n++] = (char)('0' + ae / 100);
        }
        buf[n++] = (char)('0' + (ae / 10) % 10);
        buf[n++] = (char)('0' + ae % 10);
    } else if (e >= 0) {
        int i = 0;
        for (; i <= e; i++) {
            buf[n++] = dig[i];
        }
        if (last >= i) {
            buf[n++] = '.';
            for (; i <= last; i++) {
                buf[n++] = dig[i];
            }
        }
    } else {
        buf[n++] = '0';
        buf[n++] = '.';
        for (int z = 0; z < -e - 1; z++) {
            buf[n++] = '0';
        }
        for (int i = 0; i <= last; i++) {
            buf[n++] = dig[i];
        }
    }
    buf[n] = '\0';
    return (int)n;
}
