/* tank_fmt_g against snprintf("%.*g"): random doubles over all magnitudes, rounding ties, powers of ten,
 * carries (9.99..), signs, zero, non-finite values, and the argument checks. */
#include "tank_fmt.h"

#include "../test_util.h"

#include <math.h>
#include <string.h>

static void expect_same(double v, int digits)
{
    char got[TANK_FMT_G_MIN];
    char want[64];
    const int n = tank_fmt_g(got, sizeof got, v, digits);
    snprintf(want, sizeof want, "%.*g", digits, v);
    if (n < 0 || strcmp(got, want) != 0 || (size_t)n != strlen(want)) {
        fail_msg("%.17g at %d digits: got '%s' (%d), printf '%s'", v, digits, got, n, want);
    }
}

static uint64_t lcg(uint64_t *s)
{
    *s = *s * 6364136223846793005u + 1442695040888963407u;
    return *s;
}

static void test_random_doubles_all_digits(void **state)
{
    (void)state;
    uint64_t seed = 42u;
    for (int i = 0; i < 200000; i++) {
        /* Uniform bit patterns cover every exponent; a second value in 1e-6..1e6 covers the common case. */
        const uint64_t bits = lcg(&seed);
        double v;
        memcpy(&v, &bits, sizeof v);
        const double u = (double)(lcg(&seed) >> 11) / 9007199254740992.0;
        const double w = (u - 0.5) * pow(10.0, (double)(int)(lcg(&seed) % 13u) - 6.0);
        for (int d = 1; d <= 17; d += (i % 3) + 1) {
            expect_same(v, d);
            expect_same(w, d);
        }
    }
}

static void test_edges(void **state)
{
    (void)state;
    const double cases[] = {0.0,
                            -0.0,
                            1.0,
                            -1.0,
                            0.5,
                            0.25,
                            0.125,
                            1e-4,
                            9.99e-5,
                            1e-5,
                            1e15,
                            1e16,
                            1e17,
                            123456789.0,
                            0.1,
                            0.3,
                            2.5,
                            3.5,
                            0.0001,
                            99999.5,
                            9.5,
                            0.95,
                            999999999.5,
                            1e-300,
                            1e300,
                            5e-324,
                            1.7976931348623157e308,
                            9.4755671883782182e-05,
                            0.01,
                            140.0,
                            28.0,
                            2.1};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        for (int d = 1; d <= 17; d++) {
            expect_same(cases[i], d);
            expect_same(-cases[i], d);
            expect_same(nextafter(cases[i], 1e308), d);
            expect_same(nextafter(cases[i], -1e308), d);
        }
    }
    /* Ties and near-ties at every digit count: k + 0.5 units, and 9s that carry. */
    for (int d = 1; d <= 15; d++) {
        for (int k = 0; k < 200; k++) {
            const double unit = pow(10.0, -(double)d);
            expect_same((double)k * unit + 0.5 * unit, d);
            expect_same(1.0 - (double)k * unit * 0.1, d);
        }
    }
    for (int d = 1; d <= 17; d++) {
        expect_same(INFINITY, d);
        expect_same(-INFINITY, d);
        expect_same(NAN, d);
    }
}

static void test_arguments(void **state)
{
    (void)state;
    char buf[TANK_FMT_G_MIN];
    assert_int_equal(tank_fmt_g(NULL, sizeof buf, 1.0, 9), -1);
    assert_int_equal(tank_fmt_g(buf, TANK_FMT_G_MIN - 1, 1.0, 9), -1);
    assert_int_equal(tank_fmt_g(buf, sizeof buf, 1.0, 0), -1);
    assert_int_equal(tank_fmt_g(buf, sizeof buf, 1.0, 18), -1);
    assert_int_equal(tank_fmt_g(buf, sizeof buf, 1.0, 17), 1);
    assert_string_equal(buf, "1");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_random_doubles_all_digits),
        cmocka_unit_test(test_edges),
        cmocka_unit_test(test_arguments),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
