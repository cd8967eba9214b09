/*
 * tank_fmt: printf's "%.*g" for doubles, byte for byte, several times faster in the common cases.
 *
 * Writers of large text outputs (STATES.csv rows, fuzzy-eval lines) spend most of their time in printf's
 * exact decimal conversion. tank_fmt_g scales |v| to a digits-digit integer in long double (64-bit
 * mantissa: one rounding of relative size 2^-64, at most about 0.006 of a unit in the last digit at 17
 * digits) and rounds it; when the scaled value lies within 0.01 of a rounding tie, or v is not
 * finite, or outside about 1e-11..1e27 (where powers of ten are not exact in long double), it calls
 * snprintf itself. Either way the text is what snprintf(buf, size, "%.*g", digits, v) writes, so with 17
 * digits it reads back to the same double. Pure, no state; needs x86's 80-bit long double (or wider) for
 * the fast path, and takes the snprintf path everywhere else (LDBL_MANT_DIG < 64).
 */
#ifndef TANK_FMT_H
#define TANK_FMT_H

#include <stddef.h>

/* Smallest buffer tank_fmt_g accepts: sign, 17 digits, point, exponent, NUL with room to spare. */
#define TANK_FMT_G_MIN 40

/* Writes v with digits (1..17) significant digits as "%.*g" does into buf (size >= TANK_FMT_G_MIN bytes);
 * returns the length written (no NUL counted), or -1 if buf is NULL, size too small or digits outside
 * 1..17 (buf untouched). */
int tank_fmt_g(char *buf, size_t size, double v, int digits);

#endif
