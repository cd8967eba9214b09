/* The pieces under the scheduled PID, the feedforward and the improved fuzzy PID: gain_schedule (table,
 * interpolation, errors), pid_set_output_limits (the shifted range of a feedforward) and the RELATIVE mode
 * of fuzzy_pid (normalised inputs, factors on base gains, the error scale set at a setpoint change). */
#include "test_util.h"

#include <string.h>

#include "fis.h"
#include "fuzzy_pid.h"
#include "gain_schedule.h"
#include "pid.h"

static void test_schedule_lookup(void **state)
{
    (void)state;
    const double h2[] = {5.0, 9.0, 15.0};
    const double kp[] = {100.0, 60.0, 30.0};
    const double ki[] = {10.0, 6.0, 3.0};
    const double kd[] = {100.0, 150.0, 300.0};
    gain_schedule_t s;
    tank_error_t err;
    assert_int_equal(gain_schedule_init(&s, h2, 3, kp, 3, ki, 3, kd, 3, &err), GAIN_SCHEDULE_OK);
    assert_string_equal(err.message, "");
    pid_gains_t g = gain_schedule_lookup(&s, 9.0);
    assert_double_near(g.kp, 60.0, 0.0);
    g = gain_schedule_lookup(&s, 7.0); /* half way between 5 and 9 */
    assert_double_near(g.kp, 80.0, 1e-12);
    assert_double_near(g.ki, 8.0, 1e-12);
    assert_double_near(g.kd, 125.0, 1e-12);
    g = gain_schedule_lookup(&s, 13.5); /* three quarters from 9 to 15 */
    assert_double_near(g.kp, 37.5, 1e-12);
    /* Held beyond the ends, and for a level that is not a number. */
    assert_double_near(gain_schedule_lookup(&s, 1.0).kp, 100.0, 0.0);
    assert_double_near(gain_schedule_lookup(&s, 29.0).kd, 300.0, 0.0);
    assert_double_near(gain_schedule_lookup(&s, NAN).kp, 100.0, 0.0);
    /* Continuous: no jump across a point. */
    const double below = gain_schedule_lookup(&s, 9.0 - 1e-9).kp;
    const double above = gain_schedule_lookup(&s, 9.0 + 1e-9).kp;
    assert_true(fabs(below - above) < 1e-6);
    /* One point: a fixed-gain PID. */
    assert_int_equal(gain_schedule_init(&s, h2, 1, kp, 1, ki, 1, kd, 1, &err), GAIN_SCHEDULE_OK);
    assert_double_near(gain_schedule_lookup(&s, 20.0).kp, 100.0, 0.0);
}

static void test_schedule_errors(void **state)
{
    (void)state;
    const double h2[] = {5.0, 9.0, 9.0};
    const double one[] = {1.0, 1.0, 1.0};
    const double bad[] = {1.0, -1.0, 1.0};
    gain_schedule_t s;
    memset(&s, 0x5A, sizeof s);
    const gain_schedule_t before = s;
    tank_error_t err;
    assert_int_equal(gain_schedule_init(&s, h2, 2, one, 3, one, 2, one, 2, &err), GAIN_SCHEDULE_ERR_COUNT);
    assert_string_equal(err.message,
                        "schedule.h2, kp, ki, kd must have the same number of points, 1 .. 8 (have 2, 3, 2, 2)");
    assert_int_equal(gain_schedule_init(&s, h2, 0, one, 0, one, 0, one, 0, &err), GAIN_SCHEDULE_ERR_COUNT);
    assert_int_equal(gain_schedule_init(&s, h2, 3, one, 3, one, 3, one, 3, &err), GAIN_SCHEDULE_ERR_ORDER);
    assert_string_equal(err.message,
                        "schedule.h2 must increase strictly: point 3 (9 cm) is not above point 2 (9 cm)");
    assert_int_equal(gain_schedule_init(&s, h2, 2, one, 2, bad, 2, one, 2, &err), GAIN_SCHEDULE_ERR_GAIN);
    assert_string_equal(err.message, "schedule.ki: point 2 (-1) must be a finite gain >= 0");
    const double nan_h2[] = {5.0, NAN};
    assert_int_equal(gain_schedule_init(&s, nan_h2, 2, one, 2, one, 2, one, 2, &err), GAIN_SCHEDULE_ERR_ORDER);
    assert_int_equal(gain_schedule_init(NULL, h2, 2, one, 2, one, 2, one, 2, &err), GAIN_SCHEDULE_ERR_NULL);
    assert_memory_equal(&s, &before, sizeof s);
}

/* A feedforward ff outside the PID: its range becomes [0 - ff, 300 - ff] and anti-windup acts at the
 * limits of the sum. */
static void test_pid_output_limits(void **state)
{
    (void)state;
    pid_config_t c;
    pid_default_config(&c);
    c.kd = 0.0;
    pid_controller_t p;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    assert_int_equal(pid_set_output_limits(&p, -95.0, 205.0), PID_OK);
    double u = 0.0;
    assert_int_equal(pid_reset(&p, 9.0, 9.0, -20.0), PID_OK); /* below 0: allowed by the shifted range */
    assert_int_equal(pid_update(&p, 9.0, 9.0, &u), PID_OK);
    assert_double_near(u, -20.0, 1e-12);
    /* A large error saturates at the shifted top, and the integral stays in the shifted window. */
    for (int i = 0; i < 1000; i++) {
        assert_int_equal(pid_update(&p, 20.0, 9.0, &u), PID_OK);
    }
    assert_double_near(u, 205.0, 0.0);
    assert_true(pid_last_terms(&p).i <= 205.0);
    assert_int_equal(pid_set_output_limits(&p, 1.0, 1.0), PID_ERR_OUT_LIMITS);
    assert_int_equal(pid_set_output_limits(&p, NAN, 1.0), PID_ERR_OUT_LIMITS);
    assert_int_equal(pid_set_output_limits(NULL, 0.0, 1.0), PID_ERR_NULL);
    assert_double_near(p.cfg.out_max, 205.0, 0.0); /* refused: unchanged */
}

static fuzzy_config_t g_improved;

static int setup(void **state)
{
    (void)state;
    tank_error_t err;
    if (fis_load_file(TANK_FIS_DIR "/fuzzy_pid_improved.fis", &g_improved, &err) != FIS_OK) {
        fprintf(stderr, "%s\n", err.message);
        return -1;
    }
    return 0;
}

static fuzzy_pid_config_t relative_cfg(void)
{
    fuzzy_pid_config_t c;
    fuzzy_pid_default_config(&c);
    c.fis = &g_improved;
    c.gains_mode = FUZZY_PID_GAINS_RELATIVE;
    c.e_scale_min_cm = 1.0;
    c.ce_time_s = 10.0;
    return c;
}

/* Factors x base; Es = |E| at a setpoint change (at least e_scale_min), kept until the next change. */
static void test_fuzzy_relative(void **state)
{
    (void)state;
    static fuzzy_pid_t f;
    fuzzy_pid_config_t c = relative_cfg();
    tank_error_t err;
    assert_int_equal(fuzzy_pid_init(&f, &c, &err), FUZZY_PID_OK);
    const pid_gains_t base = {.kp = 50.0, .ki = 4.0, .kd = 100.0};
    assert_int_equal(fuzzy_pid_set_base(&f, &base), FUZZY_PID_OK);
    assert_int_equal(fuzzy_pid_reset(&f, 9.0, 9.0, 95.0), FUZZY_PID_OK);
    double u = 0.0;
    fuzzy_pid_info_t info;
    assert_int_equal(fuzzy_pid_update(&f, 9.0, 9.0, &u, &info), FUZZY_PID_OK);
    assert_double_near(u, 95.0, 1e-9);
    /* At rest the factors are the FIS's at (0, 0). */
    fuzzy_result_t fr;
    static fuzzy_t eng;
    assert_int_equal(fuzzy_init(&eng, &g_improved, NULL), FUZZY_OK);
    const double zero[2] = {0.0, 0.0};
    assert_int_equal(fuzzy_evaluate(&eng, zero, 2, &fr), FUZZY_OK);
    assert_double_near(info.gains.kp, fr.outputs[0] * base.kp, 1e-12);
    assert_double_near(info.gains.kd, fr.outputs[2] * base.kd, 1e-12);
    /* A 4 cm step: Es = 4, so E = 4 enters as 1 and E = 1 as 0.25, whatever the step size. */
    assert_int_equal(fuzzy_pid_update(&f, 13.0, 9.0, &u, &info), FUZZY_PID_OK);
    assert_double_near(f.e_scale, 4.0, 1e-12);
    const double x1[2] = {1.0, 0.0};
    assert_int_equal(fuzzy_evaluate(&eng, x1, 2, &fr), FUZZY_OK);
    assert_double_near(info.gains.ki, fmax(fr.outputs[1] * base.ki, c.ki_min), 1e-9);
    assert_int_equal(fuzzy_pid_update(&f, 13.0, 12.0, &u, &info), FUZZY_PID_OK);
    assert_double_near(f.e_scale, 4.0, 1e-12); /* kept: no setpoint change */
    /* A small step: Es is e_scale_min. */
    assert_int_equal(fuzzy_pid_update(&f, 12.5, 12.0, &u, &info), FUZZY_PID_OK);
    assert_double_near(f.e_scale, 1.0, 1e-12);
    /* The base moves the gains. */
    const pid_gains_t twice = {.kp = 100.0, .ki = 8.0, .kd = 200.0};
    const double kp_before = info.gains.kp;
    assert_int_equal(fuzzy_pid_set_base(&f, &twice), FUZZY_PID_OK);
    assert_int_equal(fuzzy_pid_update(&f, 12.5, 12.0, &u, &info), FUZZY_PID_OK);
    assert_true(info.gains.kp > 1.9 * kp_before);
    /* Errors. */
    const pid_gains_t neg = {.kp = -1.0, .ki = 1.0, .kd = 1.0};
    assert_int_equal(fuzzy_pid_set_base(&f, &neg), FUZZY_PID_ERR_BASE);
    c.ce_time_s = 0.0;
    assert_int_equal(fuzzy_pid_init(&f, &c, &err), FUZZY_PID_ERR_RELATIVE);
    assert_string_equal(err.message, fuzzy_pid_strerror(FUZZY_PID_ERR_RELATIVE));
    c = relative_cfg();
    c.gains_mode = (fuzzy_pid_gains_mode_t)7;
    assert_int_equal(fuzzy_pid_init(&f, &c, &err), FUZZY_PID_ERR_RELATIVE);
}

/* ABSOLUTE (the paper's) is the default and ignores the base gains. */
static void test_fuzzy_absolute_ignores_base(void **state)
{
    (void)state;
    static fuzzy_config_t paper;
    tank_error_t err;
    assert_int_equal(fis_load_file(TANK_FIS_DIR "/fuzzy_pid.fis", &paper, &err), FIS_OK);
    static fuzzy_pid_t a;
    static fuzzy_pid_t b;
    fuzzy_pid_config_t c;
    fuzzy_pid_default_config(&c);
    assert_int_equal(c.gains_mode, FUZZY_PID_GAINS_ABSOLUTE);
    c.fis = &paper;
    assert_int_equal(fuzzy_pid_init(&a, &c, &err), FUZZY_PID_OK);
    assert_int_equal(fuzzy_pid_init(&b, &c, &err), FUZZY_PID_OK);
    const pid_gains_t base = {.kp = 1.0, .ki = 1.0, .kd = 1.0};
    assert_int_equal(fuzzy_pid_set_base(&b, &base), FUZZY_PID_OK);
    assert_int_equal(fuzzy_pid_reset(&a, 9.0, 9.0, 95.0), FUZZY_PID_OK);
    assert_int_equal(fuzzy_pid_reset(&b, 9.0, 9.0, 95.0), FUZZY_PID_OK);
    for (int k = 0; k < 200; k++) {
        double ua = 0.0;
        double ub = 0.0;
        const double y = 9.0 + 0.005 * k;
        assert_int_equal(fuzzy_pid_update(&a, 10.0, y, &ua, NULL), FUZZY_PID_OK);
        assert_int_equal(fuzzy_pid_update(&b, 10.0, y, &ub, NULL), FUZZY_PID_OK);
        assert_memory_equal(&ua, &ub, sizeof ua);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_schedule_lookup),
        cmocka_unit_test(test_schedule_errors),
        cmocka_unit_test(test_pid_output_limits),
        cmocka_unit_test(test_fuzzy_relative),
        cmocka_unit_test(test_fuzzy_absolute_ignores_base),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
