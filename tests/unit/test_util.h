/* Helpers shared by the CMocka unit tests. Debian's CMocka 1.1.5 has no floating-point assertions. */
#ifndef TANK_TEST_UTIL_H
#define TANK_TEST_UTIL_H

#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>
#include <stdio.h>

/* Fails the test, printing both values, when |actual - expected| > tol (or either is NaN). */
#define assert_double_near(actual, expected, tol)                                                         \
    do {                                                                                                  \
        const double tu_a_ = (actual);                                                                    \
        const double tu_e_ = (expected);                                                                  \
        const double tu_t_ = (tol);                                                                       \
        if (!(fabs(tu_a_ - tu_e_) <= tu_t_)) {                                                            \
            fail_msg("%s = %.12g, expected %.12g +- %.3g (%s:%d)", #actual, tu_a_, tu_e_, tu_t_, __FILE__, \
                     __LINE__);                                                                           \
        }                                                                                                 \
    } while (0)

#endif
