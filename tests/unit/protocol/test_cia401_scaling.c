/* cia401_scaling: the raw-value pairs of the CiA 401 module, one check for the controller and the emulator.
 */
#include "test_util.h"

#include "cia401_scaling.h"

#define AI_MSG(a, b)                                                                                         \
    "cia401.ai_raw_4ma = " a " and cia401.ai_raw_20ma = " b ": the two raw values of a scaling pair must "   \
    "differ; allowed: finite values at least 1 count apart"
#define AO_MSG(a, b)                                                                                         \
    "cia401.ao_raw_zero = " a " and cia401.ao_raw_full = " b ": the two raw values of a scaling pair must "  \
    "differ; allowed: finite values at least 1 count apart"

static void expect_refused(double ai4, double ai20, double ao0, double aof, const char *msg)
{
    tank_error_t err;
    assert_int_equal(cia401_scaling_check(ai4, ai20, ao0, aof, &err), CIA401_SCALING_ERR_PAIR);
    assert_string_equal(err.message, msg);
}

/* The defaults pass; one count apart is enough, in either direction (a falling line is a line). */
static void test_distinct_pairs_pass(void **state)
{
    (void)state;
    tank_error_t err;
    assert_int_equal(cia401_scaling_check(4000.0, 20000.0, 0.0, 30000.0, &err), CIA401_SCALING_OK);
    assert_int_equal(cia401_scaling_check(100.0, 101.0, 5.0, 4.0, &err), CIA401_SCALING_OK);
    assert_int_equal(cia401_scaling_check(20000.0, 4000.0, 30000.0, 0.0, NULL), CIA401_SCALING_OK);
}

/* Equal, less than a count apart or not finite: refused, the message naming the pair's keys. */
static void test_bad_pairs_refused(void **state)
{
    (void)state;
    expect_refused(4000.0, 4000.0, 0.0, 30000.0, AI_MSG("4000", "4000"));
    expect_refused(4000.0, 4000.5, 0.0, 30000.0, AI_MSG("4000", "4000.5"));
    expect_refused(NAN, 20000.0, 0.0, 30000.0, AI_MSG("nan", "20000"));
    expect_refused(4000.0, 20000.0, 30000.0, 30000.0, AO_MSG("30000", "30000"));
    expect_refused(4000.0, 20000.0, 0.0, INFINITY, AO_MSG("0", "inf"));
    /* inputs first when both are bad */
    expect_refused(1.0, 1.0, 2.0, 2.0, AI_MSG("1", "1"));
    assert_int_equal(cia401_scaling_check(1.0, 1.0, 0.0, 30000.0, NULL), CIA401_SCALING_ERR_PAIR);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_distinct_pairs_pass),
        cmocka_unit_test(test_bad_pairs_refused),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
