/* tank_nvector's kernels against the SUNDIALS serial library's, bit for bit (memcmp), on coefficients that
 * select each special case of N_VLinearSum, aliased and separate outputs, and data with signed zeros,
 * subnormals and large values: any difference would change the plant's integration. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <nvector/nvector_serial.h>
#include <string.h>
#include <sundials/sundials_context.h>
#include <sundials/sundials_version.h>

#include "tank_nvector.h"

enum { N = 10, DATA_SETS = 3 };

typedef struct {
    SUNContext ctx;
    N_Vector lib[3]; /* library kernels */
    N_Vector fast[3];
} fixture_t;

static const double DATA[DATA_SETS][3][N] = {
    {{1.0, -2.5, 0.0, -0.0, 3e-310, 1e300, 7.25, -1e-12, 0.1, 123456.789},
     {-0.0, 0.0, -0.0, 0.0, -3e-310, 1e300, -7.25, 1e-12, 0.2, -0.3},
     {0.5, 0.5, -0.5, 2.0, 4.0, -8.0, 1e-5, 3.0, 0.0, -0.0}},
    {{0.0, 0.0, 0.0, 0.0, 0.0, -0.0, -0.0, -0.0, -0.0, -0.0},
     {-0.0, 0.0, -0.0, 0.0, -0.0, 0.0, -0.0, 0.0, -0.0, 0.0},
     {1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0}},
    {{13.6, 9.0, 95.64, 1.5e3, 2.2e2, 1.1e2, 0.0, 0.0, 3.3, -3.3},
     {13.6000001, 9.0000002, 95.6399, 1.5e3, 2.2e2, 1.1e2, 1e-20, 0.0, 3.3, 3.3},
     {1e-8, 1e-8, 1e-6, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4}},
};

static int setup(void **state)
{
    static fixture_t f;
    memset(&f, 0, sizeof f);
#if SUNDIALS_VERSION_MAJOR >= 7
    if (SUNContext_Create(SUN_COMM_NULL, &f.ctx) != 0) {
#else
    if (SUNContext_Create(NULL, &f.ctx) != 0) {
#endif
        return -1;
    }
    N_Vector proto = N_VNew_Serial(N, f.ctx);
    if (proto == NULL || tank_nvector_use_fast_ops(proto) != 0) {
        return -1;
    }
    for (int i = 0; i < 3; i++) {
        f.lib[i] = N_VNew_Serial(N, f.ctx);
        f.fast[i] = N_VClone(proto); /* clones inherit the table, as CVODE's work vectors do */
        if (f.lib[i] == NULL || f.fast[i] == NULL) {
            return -1;
        }
    }
    N_VDestroy(proto);
    *state = &f;
    return 0;
}

static int teardown(void **state)
{
    fixture_t *f = *state;
    for (int i = 0; i < 3; i++) {
        N_VDestroy(f->lib[i]);
        N_VDestroy(f->fast[i]);
    }
    return SUNContext_Free(&f->ctx);
}

static void load(fixture_t *f, int set)
{
    for (int v = 0; v < 3; v++) {
        memcpy(N_VGetArrayPointer(f->lib[v]), DATA[set][v], sizeof DATA[set][v]);
        memcpy(N_VGetArrayPointer(f->fast[v]), DATA[set][v], sizeof DATA[set][v]);
    }
}

static void assert_same(fixture_t *f, const char *what, double a, double b, int set)
{
    for (int v = 0; v < 3; v++) {
        if (memcmp(N_VGetArrayPointer(f->lib[v]), N_VGetArrayPointer(f->fast[v]), sizeof(double) * N) != 0) {
            fail_msg("%s differs from the library's: a = %g, b = %g, data set %d, vector %d", what, a, b, set,
                     v);
        }
    }
}

static void test_fast_ops_refuse_a_non_serial_vector(void **state)
{
    (void)state;
    assert_int_equal(tank_nvector_use_fast_ops(NULL), -1);
}

static void test_linear_sum_matches_library(void **state)
{
    fixture_t *f = *state;
    static const double COEF[] = {1.0, -1.0, 0.0,       -0.0,       0.5,    -0.5,
                                  2.0, -2.0, 1.0 / 3.0, -1.0 / 3.0, 1e-300, 7.0};
    const size_t nc = sizeof COEF / sizeof COEF[0];
    /* outputs: separate, z = x, z = y */
    for (int set = 0; set < DATA_SETS; set++) {
        for (size_t i = 0; i < nc; i++) {
            for (size_t j = 0; j < nc; j++) {
                for (int out = 0; out < 3; out++) {
                    const double a = COEF[i];
                    const double b = COEF[j];
                    load(f, set);
                    const int zi = out == 0 ? 2 : out == 1 ? 0 : 1;
                    N_VLinearSum(a, f->lib[0], b, f->lib[1], f->lib[zi]);
                    N_VLinearSum(a, f->fast[0], b, f->fast[1], f->fast[zi]);
                    assert_same(f, "N_VLinearSum", a, b, set);
                }
            }
        }
    }
}

static void test_other_kernels_match_library(void **state)
{
    fixture_t *f = *state;
    static const double COEF[] = {1.0, -1.0, 0.0, -0.0, 0.5, 3.0, -1e-7};
    for (int set = 0; set < DATA_SETS; set++) {
        for (size_t i = 0; i < sizeof COEF / sizeof COEF[0]; i++) {
            for (int alias = 0; alias < 2; alias++) {
                load(f, set);
                const int zi = alias ? 0 : 2;
                N_VScale(COEF[i], f->lib[0], f->lib[zi]);
                N_VScale(COEF[i], f->fast[0], f->fast[zi]);
                assert_same(f, "N_VScale", COEF[i], 0.0, set);
            }
            load(f, set);
            N_VConst(COEF[i], f->lib[2]);
            N_VConst(COEF[i], f->fast[2]);
            assert_same(f, "N_VConst", COEF[i], 0.0, set);
        }
        load(f, set);
        N_VAbs(f->lib[1], f->lib[2]);
        N_VAbs(f->fast[1], f->fast[2]);
        assert_same(f, "N_VAbs", 0.0, 0.0, set);
        load(f, set);
        N_VInv(f->lib[2], f->lib[0]);
        N_VInv(f->fast[2], f->fast[0]);
        assert_same(f, "N_VInv", 0.0, 0.0, set);
        load(f, set);
        for (int x = 0; x < 3; x++) {
            for (int w = 0; w < 3; w++) {
                const double lib = N_VWrmsNorm(f->lib[x], f->lib[w]);
                const double fast = N_VWrmsNorm(f->fast[x], f->fast[w]);
                assert_memory_equal(&lib, &fast, sizeof lib);
            }
            const double lib_min = N_VMin(f->lib[x]);
            const double fast_min = N_VMin(f->fast[x]);
            assert_memory_equal(&lib_min, &fast_min, sizeof lib_min);
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fast_ops_refuse_a_non_serial_vector),
        cmocka_unit_test(test_linear_sum_matches_library),
        cmocka_unit_test(test_other_kernels_match_library),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
