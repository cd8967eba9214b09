/* pump_curve: the drive's dead band and curve, forwards and inverted; the ideal drive bit for bit; what a
 * curve that cannot be inverted says at load. */
#include "../test_util.h"

#include <math.h>
#include <string.h>

#include "pump_curve.h"

/* The emulator's off-nominal drive of tests/python/hil/test_commission_vcan.py. */
static const double CMD[] = {0.0, 100.0, 200.0, 300.0};
static const double FLOW[] = {0.0, 88.0, 190.0, 280.0};

static void test_ideal_drive_is_exact(void **state)
{
    (void)state;
    pump_curve_t c;
    const double ends[] = {0.0, 300.0};
    assert_int_equal(pump_curve_init(&c, 0.0, ends, 2, ends, 2, NULL), PUMP_CURVE_OK);
    for (int i = 0; i < 3000; i++) {
        const double q = 0.1 * i + 1e-7 * (i % 7);
        assert_true(memcmp(&(double){pump_curve_command(&c, q)}, &q, sizeof q) == 0);
        assert_true(memcmp(&(double){pump_curve_flow(&c, q)}, &q, sizeof q) == 0);
    }
    assert_true(pump_curve_command(&c, 0.0) <= 0.0 && pump_curve_command(&c, -3.0) <= 0.0);
    assert_true(pump_curve_command(&c, NAN) <= 0.0);
}

static void test_curve_and_dead_band(void **state)
{
    (void)state;
    pump_curve_t c;
    assert_int_equal(pump_curve_init(&c, 25.0, CMD, 4, FLOW, 4, NULL), PUMP_CURVE_OK);
    /* Forwards, as the emulator's drive: nothing below the dead band, the curve at and above it. */
    assert_double_near(pump_curve_flow(&c, 24.9), 0.0, 0.0);
    assert_double_near(pump_curve_flow(&c, 25.0), 22.0, 1e-12);
    assert_double_near(pump_curve_flow(&c, 150.0), 139.0, 1e-12);
    assert_double_near(pump_curve_flow(&c, 300.0), 280.0, 1e-12);
    /* Inverted: every deliverable flow comes back. */
    for (double q = 22.0; q <= 280.0; q += 0.37) {
        const double cmd = pump_curve_command(&c, q);
        assert_true(cmd >= 25.0 && cmd <= 300.0);
        assert_double_near(pump_curve_flow(&c, cmd), q, 1e-9);
    }
    assert_double_near(pump_curve_command(&c, 190.0), 200.0, 1e-12);
    /* More than the drive delivers: its full command. */
    assert_double_near(pump_curve_command(&c, 295.0), 300.0, 0.0);
    /* The gap 0 .. 22 the drive cannot deliver: the nearer of off and the dead band. */
    assert_double_near(pump_curve_command(&c, 10.9), 0.0, 0.0);
    assert_double_near(pump_curve_command(&c, 11.1), 25.0, 0.0);
    assert_double_near(pump_curve_command(&c, 0.0), 0.0, 0.0);
}

static void test_dead_band_alone(void **state)
{
    (void)state;
    pump_curve_t c;
    const double ends[] = {0.0, 300.0};
    assert_int_equal(pump_curve_init(&c, 25.0, ends, 2, ends, 2, NULL), PUMP_CURVE_OK);
    assert_double_near(pump_curve_command(&c, 30.0), 30.0, 0.0);
    assert_double_near(pump_curve_command(&c, 20.0), 25.0, 0.0);
    assert_double_near(pump_curve_command(&c, 12.0), 0.0, 0.0);
    assert_double_near(pump_curve_flow(&c, 24.0), 0.0, 0.0);
}

/* A flat stretch: the smallest command that reaches the flow. */
static void test_flat_segment(void **state)
{
    (void)state;
    pump_curve_t c;
    const double cmd[] = {0.0, 100.0, 200.0, 300.0};
    const double flow[] = {0.0, 100.0, 100.0, 250.0};
    assert_int_equal(pump_curve_init(&c, 0.0, cmd, 4, flow, 4, NULL), PUMP_CURVE_OK);
    assert_double_near(pump_curve_command(&c, 100.0), 100.0, 1e-12);
    assert_double_near(pump_curve_command(&c, 175.0), 250.0, 1e-12);
}

static void test_refused_curves_name_the_key(void **state)
{
    (void)state;
    pump_curve_t c;
    memset(&c, 0x5A, sizeof c);
    const pump_curve_t before = c;
    tank_error_t err;
    const double bad_flow[] = {0.0, 88.0, 80.0, 280.0};
    assert_int_equal(pump_curve_init(&c, 0.0, CMD, 4, bad_flow, 4, &err), PUMP_CURVE_ERR_ORDER);
    assert_string_equal(err.message,
                        "pump.curve_flow point 3 = 80: below point 2 = 88; allowed: non-decreasing "
                        "flows (a monotonic curve: the controller inverts it)");
    assert_memory_equal(&c, &before, sizeof c);
    const double bad_cmd[] = {0.0, 100.0, 100.0, 300.0};
    assert_int_equal(pump_curve_init(&c, 0.0, bad_cmd, 4, FLOW, 4, &err), PUMP_CURVE_ERR_ORDER);
    assert_non_null(strstr(err.message, "pump.curve_cmd point 3 = 100: not above point 2 = 100"));
    assert_int_equal(pump_curve_init(&c, 0.0, CMD, 4, FLOW, 3, &err), PUMP_CURVE_ERR_POINTS);
    assert_non_null(strstr(err.message, "pump.curve_cmd has 4 points, pump.curve_flow 3"));
    assert_int_equal(pump_curve_init(&c, 0.0, CMD, 1, FLOW, 1, &err), PUMP_CURVE_ERR_POINTS);
    const double flat[] = {50.0, 50.0, 50.0, 50.0};
    assert_int_equal(pump_curve_init(&c, 0.0, CMD, 4, flat, 4, &err), PUMP_CURVE_ERR_ORDER);
    assert_non_null(strstr(err.message, "a curve whose flow rises"));
    assert_int_equal(pump_curve_init(&c, 300.0, CMD, 4, FLOW, 4, &err), PUMP_CURVE_ERR_DEAD_BAND);
    assert_non_null(strstr(err.message, "pump.dead_band = 300"));
    const double nan_flow[] = {0.0, NAN, 190.0, 280.0};
    assert_int_equal(pump_curve_init(&c, 0.0, CMD, 4, nan_flow, 4, &err), PUMP_CURVE_ERR_ORDER);
    assert_memory_equal(&c, &before, sizeof c);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_ideal_drive_is_exact),
        cmocka_unit_test(test_curve_and_dead_band),
        cmocka_unit_test(test_dead_band_alone),
        cmocka_unit_test(test_flat_segment),
        cmocka_unit_test(test_refused_curves_name_the_key),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
