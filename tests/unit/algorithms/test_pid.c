/* PID features against hand-computed sequences (see controller/algorithms/pid.h for the discretisation). */
#include "test_util.h"

#include <string.h>

#include "pid.h"

#define TOL 1e-12

/* test_unweighted_paths_bit_identical: recorded before the b < 1 integral window fix. */
#define PID_B1_HASH 0x297a3cb3715d1708u
#define PID_B1_CLAMPING_HASH 0x5a849d2eab4d626fu
#define FUZZY_LIKE_HASH 0xf6fcf0a04b0e53c9u

/* A bare controller: only what a test switches on acts; wide limits unless the test sets them. */
static pid_config_t bare(double kp, double ki, double kd, double dt)
{
    pid_config_t c;
    pid_default_config(&c);
    c.kp = kp;
    c.ki = ki;
    c.kd = kd;
    c.dt_s = dt;
    c.filter_n = 0.0;
    c.filter_tf_s = 0.0;
    c.antiwindup = PID_AW_NONE;
    c.out_min = -1e6;
    c.out_max = 1e6;
    c.integral_auto = false;
    c.integral_min = -1e6;
    c.integral_max = 1e6;
    return c;
}

static double step(pid_controller_t *p, double r, double y)
{
    double u = (double)NAN;
    assert_int_equal(pid_update(p, r, y, &u), PID_OK);
    return u;
}

static void test_defaults_are_table_ii(void **state)
{
    (void)state;
    pid_config_t c;
    pid_default_config(&c);
    pid_controller_t p;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    assert_double_near(pid_get_gains(&p).kp, 83.5, TOL);
    assert_double_near(pid_get_gains(&p).ki, 14.5, TOL);
    assert_double_near(pid_get_gains(&p).kd, 120.0, TOL);
    assert_double_near(c.out_min, 0.0, TOL);
    assert_double_near(c.out_max, 300.0, TOL);
}

static void expect_error(pid_config_t c, pid_status_t want, const char *field)
{
    pid_controller_t p;
    memset(&p, 0x5a, sizeof p);
    const pid_controller_t before = p;
    assert_int_equal(pid_init(&p, &c), want);
    assert_memory_equal(&p, &before, sizeof p);
    assert_non_null(strstr(pid_strerror(want), field));
}

static void test_validation_names_field(void **state)
{
    (void)state;
    pid_config_t c;
    pid_default_config(&c);
    pid_config_t b = c;
    b.kp = -1.0;
    expect_error(b, PID_ERR_KP, "kp");
    b = c;
    b.ki = (double)NAN;
    expect_error(b, PID_ERR_KI, "ki");
    b = c;
    b.kd = (double)INFINITY;
    expect_error(b, PID_ERR_KD, "kd");
    b = c;
    b.form = PID_FORM_IDEAL;
    b.ti_s = 0.0;
    expect_error(b, PID_ERR_TI, "ti_s");
    b = c;
    b.form = PID_FORM_IDEAL;
    b.td_s = -1.0;
    expect_error(b, PID_ERR_TD, "td_s");
    b = c;
    b.form = (pid_form_t)7;
    expect_error(b, PID_ERR_FORM, "form");
    b = c;
    b.dt_s = 0.0;
    expect_error(b, PID_ERR_DT, "dt_s");
    b = c;
    b.filter_n = -2.0;
    expect_error(b, PID_ERR_FILTER, "filter");
    b = c;
    b.b = 1.5;
    expect_error(b, PID_ERR_B, "b:");
    b = c;
    b.c = -0.1;
    expect_error(b, PID_ERR_C, "c:");
    b = c;
    b.deriv = (pid_deriv_t)5;
    expect_error(b, PID_ERR_DERIV_MODE, "deriv");
    b = c;
    b.antiwindup = (pid_antiwindup_t)9;
    expect_error(b, PID_ERR_AW_MODE, "antiwindup");
    b = c;
    b.tt_auto = false;
    b.tt_s = 0.001; /* < dt */
    expect_error(b, PID_ERR_TT, "tt_s");
    b = c;
    b.out_min = 300.0;
    expect_error(b, PID_ERR_OUT_LIMITS, "out_min");
    b = c;
    b.rate_limit_per_s = -1.0;
    expect_error(b, PID_ERR_RATE, "rate_limit");
    b = c;
    b.integral_auto = false;
    b.integral_min = 5.0;
    b.integral_max = 1.0;
    expect_error(b, PID_ERR_INT_LIMITS, "integral_min");
    assert_int_equal(pid_init(NULL, &c), PID_ERR_NULL);
}

static void test_proportional_and_output_limits(void **state)
{
    (void)state;
    pid_config_t c = bare(2.0, 0.0, 0.0, 0.1);
    c.out_min = 0.0;
    c.out_max = 5.0;
    pid_controller_t p;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    assert_double_near(step(&p, 10.0, 9.0), 2.0, TOL);
    assert_double_near(step(&p, 10.0, 12.0), 0.0, TOL); /* -4 clamped to 0 */
    assert_double_near(step(&p, 10.0, 5.0), 5.0, TOL);  /* 10 clamped to 5 */
    assert_true(pid_last_terms(&p).saturated);
    assert_double_near(pid_last_terms(&p).unlimited, 10.0, TOL);
}

static void test_integral_backward_euler(void **state)
{
    (void)state;
    pid_config_t c = bare(0.0, 1.0, 0.0, 0.1);
    pid_controller_t p;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    /* Backward Euler: the current error counts at once, u(k) = 0.1 * k for e = 1. */
    for (int k = 1; k <= 5; k++) {
        assert_double_near(step(&p, 1.0, 0.0), 0.1 * k, 1e-12);
    }
}

/* e = +1 for 100 samples with the output limited to 5, then e = -1: returns how many samples the output
 * stays at the limit after the error reversed. */
static int samples_stuck_after_reversal(pid_antiwindup_t aw, double *integral_at_reversal)
{
    pid_config_t c = bare(0.0, 1.0, 0.0, 0.1);
    c.out_min = -5.0;
    c.out_max = 5.0;
    c.antiwindup = aw;
    c.tt_auto = false;
    c.tt_s = 1.0;
    pid_controller_t p;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    for (int k = 0; k < 100; k++) {
        (void)step(&p, 1.0, 0.0);
    }
    *integral_at_reversal = pid_last_terms(&p).i;
    int stuck = 0;
    while (step(&p, 0.0, 1.0) >= 5.0 - 1e-12) {
        stuck++;
    }
    return stuck;
}

static void test_windup_without_antiwindup(void **state)
{
    (void)state;
    double i_rev = 0.0;
    const int stuck = samples_stuck_after_reversal(PID_AW_NONE, &i_rev);
    assert_double_near(i_rev, 10.0, 1e-9); /* 100 * 0.1 */
    assert_int_equal(stuck, 50);           /* I = 10 - 0.1 m keeps u at 5 for m = 1..50 */
}

static void test_clamping_antiwindup(void **state)
{
    (void)state;
    double i_rev = 0.0;
    const int stuck = samples_stuck_after_reversal(PID_AW_CLAMPING, &i_rev);
    assert_double_near(i_rev, 5.0, 1e-9); /* integration stops at the limit */
    assert_int_equal(stuck, 0);           /* first reversed sample: 4.9 */
}

static void test_back_calculation_antiwindup(void **state)
{
    (void)state;
    pid_config_t c = bare(0.0, 1.0, 0.0, 0.1);
    c.out_min = -5.0;
    c.out_max = 5.0;
    c.antiwindup = PID_AW_BACK_CALCULATION;
    c.tt_auto = false;
    c.tt_s = 1.0;
    pid_controller_t p;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    for (int k = 0; k < 50; k++) {
        (void)step(&p, 1.0, 0.0);
    }
    assert_double_near(pid_last_terms(&p).i, 5.0, 1e-9);
    /* Hand: v = 5.1, u = 5, I = 5.1 + 0.1/1 * (5 - 5.1) = 5.09; next v = 5.19, I = 5.19 - 0.019 = 5.171. */
    (void)step(&p, 1.0, 0.0);
    assert_double_near(pid_last_terms(&p).i, 5.09, 1e-9);
    (void)step(&p, 1.0, 0.0);
    assert_double_near(pid_last_terms(&p).i, 5.171, 1e-9);
    /* Fixed point: I + 0.1 - 0.1 (I + 0.1 - 5) = I  ->  I = 5.9 (tracking error Tt * Ki * e). */
    for (int k = 0; k < 2000; k++) {
        (void)step(&p, 1.0, 0.0);
    }
    assert_double_near(pid_last_terms(&p).i, 5.9, 1e-6);
    /* Reversal: I -> I - 0.1 - 0.1 (I - 0.1 - 5) while saturated: 5.72, 5.558, 5.4122, 5.28098, 5.162882,
     * 5.0565938, then v = 4.9565938 leaves the limit: 6 samples stuck instead of 50 without anti-windup. */
    const double want[] = {5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 4.9565938};
    for (size_t k = 0; k < 7; k++) {
        assert_double_near(step(&p, 0.0, 1.0), want[k], 1e-6);
    }
}

static void test_integral_limits(void **state)
{
    (void)state;
    pid_config_t c = bare(0.0, 1.0, 0.0, 0.1);
    c.integral_auto = false;
    c.integral_min = -0.25;
    c.integral_max = 0.25;
    pid_controller_t p;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    const double want[] = {0.1, 0.2, 0.25, 0.25};
    for (size_t k = 0; k < 4; k++) {
        assert_double_near(step(&p, 1.0, 0.0), want[k], 1e-12);
    }
    assert_double_near(step(&p, 0.0, 1.0), 0.15, 1e-12);
}

static void test_derivative_filter_backward_difference(void **state)
{
    (void)state;
    pid_config_t c = bare(0.0, 0.0, 1.0, 0.1);
    c.filter_tf_s = 0.2;
    c.deriv = PID_DERIV_ON_MEASUREMENT;
    pid_controller_t p;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    /* y ramps at 1 cm/s: w = -y steps by -0.1. d(k) = 2/3 d(k-1) - 0.1/0.3; first sample has no kick. */
    const double want[] = {0.0, -1.0 / 3.0, -5.0 / 9.0, -19.0 / 27.0, -65.0 / 81.0};
    for (size_t k = 0; k < 5; k++) {
        assert_double_near(step(&p, 0.0, 0.1 * (double)k), want[k], 1e-12);
    }
    for (size_t k = 5; k < 200; k++) {
        (void)step(&p, 0.0, 0.1 * (double)k);
    }
    assert_double_near(pid_last_terms(&p).d, -1.0, 1e-9); /* filtered slope -> true slope */
}

static void test_derivative_filter_from_n_and_unfiltered(void **state)
{
    (void)state;
    /* N = 5 with Td = Kd/Kp = 0.5 s gives Tf = 0.1 s = h: d(k) = 0.5 d(k-1) + dw/0.2. */
    pid_config_t c = bare(2.0, 0.0, 1.0, 0.1);
    c.filter_n = 5.0;
    c.deriv = PID_DERIV_ON_MEASUREMENT;
    pid_controller_t p;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    (void)step(&p, 0.0, 0.0);
    assert_double_near(step(&p, 0.0, 0.1), -0.2 - 0.5, 1e-12);        /* P = -0.2, D = -0.1/0.2 */
    assert_double_near(step(&p, 0.0, 0.2), -0.4 - 0.25 - 0.5, 1e-12); /* D = 0.5*(-0.5) - 0.5 */
    /* No filter: plain difference quotient. */
    c.filter_n = 0.0;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    (void)step(&p, 0.0, 0.0);
    assert_double_near(step(&p, 0.0, 0.1), -0.2 - 1.0, 1e-12);
}

static void test_setpoint_weights_and_derivative_kick(void **state)
{
    (void)state;
    pid_config_t c = bare(2.0, 0.0, 0.5, 0.1);
    c.b = 0.25;
    c.c = 0.5;
    c.deriv = PID_DERIV_ON_ERROR;
    pid_controller_t p;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    assert_double_near(step(&p, 0.0, 0.0), 0.0, TOL);
    /* r steps 0 -> 4 with y = 1: P = 2 (0.25*4 - 1) = 0, D = 0.5 * (0.5*4 - 1 - 0)/0.1 = 5. */
    assert_double_near(step(&p, 4.0, 1.0), 5.0, 1e-12);
    assert_double_near(pid_last_terms(&p).p, 0.0, 1e-12);
    /* On measurement the setpoint step gives no kick: D = 0.5 * (-1)/0.1 = -5 from y alone. */
    c.deriv = PID_DERIV_ON_MEASUREMENT;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    (void)step(&p, 0.0, 0.0);
    assert_double_near(step(&p, 4.0, 0.0), 2.0 * 0.25 * 4.0, 1e-12);
    assert_double_near(step(&p, 4.0, 1.0), 2.0 * (1.0 - 1.0) - 5.0, 1e-12);
}

static void test_ideal_equals_parallel(void **state)
{
    (void)state;
    pid_config_t par = bare(2.0, 0.5, 1.0, 0.01);
    par.filter_n = 10.0;
    par.b = 0.7;
    pid_config_t ideal = par;
    ideal.form = PID_FORM_IDEAL;
    ideal.ti_s = 4.0; /* Ki = 2/4 */
    ideal.td_s = 0.5; /* Kd = 2*0.5 */
    ideal.ki = 123.0; /* ignored in the ideal form */
    ideal.kd = 456.0;
    pid_controller_t a;
    pid_controller_t b;
    assert_int_equal(pid_init(&a, &par), PID_OK);
    assert_int_equal(pid_init(&b, &ideal), PID_OK);
    for (int k = 0; k < 500; k++) {
        const double r = k < 100 ? 1.0 : 3.0;
        const double y = sin(0.05 * k);
        assert_double_near(step(&a, r, y), step(&b, r, y), 1e-12);
    }
    const pid_gains_t g = pid_gains_from_ideal(2.0, 4.0, 0.5);
    assert_double_near(g.ki, 0.5, TOL);
    assert_double_near(g.kd, 1.0, TOL);
}

static void test_rate_limit(void **state)
{
    (void)state;
    pid_config_t c = bare(1.0, 0.0, 0.0, 0.1);
    c.rate_limit_per_s = 10.0; /* 1 cm^3/s per sample */
    pid_controller_t p;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    assert_int_equal(pid_reset(&p, 0.0, 0.0, 0.0), PID_OK);
    const double want[] = {1.0, 2.0, 3.0, 3.5, 2.5};
    const double r[] = {100.0, 100.0, 100.0, 3.5, -100.0};
    for (size_t k = 0; k < 5; k++) {
        assert_double_near(step(&p, r[k], 0.0), want[k], 1e-12);
    }
    assert_true(pid_last_terms(&p).saturated);
}

static void test_rate_limit_counts_for_clamping(void **state)
{
    (void)state;
    pid_config_t c = bare(0.0, 1.0, 0.0, 0.1);
    c.rate_limit_per_s = 0.5; /* 0.05 per sample, slower than the integral's 0.1 */
    c.antiwindup = PID_AW_CLAMPING;
    pid_controller_t p;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    assert_int_equal(pid_reset(&p, 0.0, 0.0, 0.0), PID_OK);
    for (int k = 1; k <= 4; k++) {
        assert_double_near(step(&p, 1.0, 0.0), 0.05 * k, 1e-12);
        /* The integral follows the rate-limited output instead of running ahead of it. */
        assert_double_near(pid_last_terms(&p).i, 0.05 * k, 1e-12);
    }
}

static void test_bumpless_manual_auto(void **state)
{
    (void)state;
    pid_config_t c = bare(2.0, 1.0, 0.5, 0.1);
    c.out_min = 0.0;
    c.out_max = 300.0;
    pid_controller_t p;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    for (int k = 0; k < 30; k++) {
        (void)step(&p, 10.0, 9.0 + 0.01 * k);
    }
    assert_int_equal(pid_set_mode(&p, PID_MODE_MANUAL), PID_OK);
    assert_int_equal(pid_set_manual_output(&p, 50.0), PID_OK);
    for (int k = 0; k < 10; k++) {
        assert_double_near(step(&p, 10.0, 9.5), 50.0, TOL);
    }
    assert_int_equal(pid_set_manual_output(&p, 400.0), PID_OK);
    assert_double_near(step(&p, 10.0, 9.5), 300.0, TOL); /* manual value limited too */
    assert_int_equal(pid_set_manual_output(&p, 50.0), PID_OK);
    (void)step(&p, 10.0, 9.5);
    assert_int_equal(pid_set_mode(&p, PID_MODE_AUTO), PID_OK);
    /* Same inputs: only the new integral increment Ki*h*e = 0.05 separates auto from the manual value. */
    assert_double_near(step(&p, 10.0, 9.5), 50.05, 1e-9);
    assert_int_equal(pid_set_mode(&p, (pid_mode_t)3), PID_ERR_MODE);
    assert_int_equal(pid_set_manual_output(&p, (double)NAN), PID_ERR_VALUE);
}

static void test_track_external_output(void **state)
{
    (void)state;
    pid_config_t c = bare(2.0, 1.0, 0.0, 0.1);
    pid_controller_t p;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    for (int k = 0; k < 10; k++) {
        (void)step(&p, 10.0, 9.0);
    }
    assert_int_equal(pid_track(&p, 42.0), PID_OK); /* e.g. a supervisor held the pump at 42 */
    assert_double_near(step(&p, 10.0, 9.0), 42.1, 1e-9);
    assert_int_equal(pid_track(&p, (double)NAN), PID_ERR_VALUE);
}

static void test_gain_change_keeps_integral(void **state)
{
    (void)state;
    pid_config_t c = bare(2.0, 1.0, 0.0, 0.1);
    pid_controller_t p;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    for (int k = 0; k < 10; k++) {
        (void)step(&p, 1.0, 0.0); /* I = 1.0, P = 2 */
    }
    const double before = step(&p, 1.0, 0.0); /* I = 1.1, u = 3.1 */
    assert_double_near(before, 3.1, 1e-12);
    /* Ki x10: an error-sum integral would jump by 9 * 1.1; the stored contribution only adds 10*0.1*1. */
    pid_gains_t g = {.kp = 2.0, .ki = 10.0, .kd = 0.0};
    assert_int_equal(pid_set_gains(&p, &g, PID_RETUNE_KEEP_INTEGRAL), PID_OK);
    assert_double_near(step(&p, 1.0, 0.0), 2.0 + 1.1 + 1.0, 1e-12);
    /* Kp x2 with KEEP_INTEGRAL: P follows at once. */
    g.kp = 4.0;
    g.ki = 1.0;
    assert_int_equal(pid_set_gains(&p, &g, PID_RETUNE_KEEP_INTEGRAL), PID_OK);
    assert_double_near(step(&p, 1.0, 0.0), 4.0 + 2.1 + 0.1, 1e-12);
    /* BUMPLESS: Kp back to 2 without a jump; the integral absorbs the P difference. */
    g.kp = 2.0;
    assert_int_equal(pid_set_gains(&p, &g, PID_RETUNE_BUMPLESS), PID_OK);
    assert_double_near(step(&p, 1.0, 0.0), 6.2 + 0.1, 1e-12);
    g.kd = -1.0;
    assert_int_equal(pid_set_gains(&p, &g, PID_RETUNE_BUMPLESS), PID_ERR_KD);
    g.kd = 0.0;
    assert_int_equal(pid_set_gains(&p, &g, (pid_retune_t)9), PID_ERR_RETUNE);
}

static void test_gain_change_error_positional(void **state)
{
    (void)state;
    pid_config_t c = bare(2.0, 1.0, 0.0, 0.1);
    c.b = 0.5;
    pid_controller_t p;
    pid_controller_t q;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    assert_int_equal(pid_reset(&p, 10.0, 10.0, 95.0), PID_OK);
    const double u0 = step(&p, 10.0, 10.0); /* e = 0: P = 2 (5 - 10) = -10, I = 105 */
    assert_double_near(u0, 95.0, 1e-12);
    q = p;
    const pid_gains_t g = {.kp = 4.0, .ki = 1.0, .kd = 0.0};
    /* Positional retune at e = 0 would jump by dKp (b - 1) r = 2 * (-5) = -10 cm^3/s. */
    assert_int_equal(pid_set_gains(&q, &g, PID_RETUNE_KEEP_INTEGRAL), PID_OK);
    assert_double_near(step(&q, 10.0, 10.0), 85.0, 1e-12);
    /* ERROR_POSITIONAL moves the offset into I: no jump at e = 0 ... */
    q = p;
    assert_int_equal(pid_set_gains(&q, &g, PID_RETUNE_ERROR_POSITIONAL), PID_OK);
    assert_double_near(step(&q, 10.0, 10.0), 95.0, 1e-12);
    /* ... and the new Kp acts on the error positionally: e = 1 adds Kp e + Ki h e = 4 + 0.1. */
    q = p;
    assert_int_equal(pid_set_gains(&q, &g, PID_RETUNE_ERROR_POSITIONAL), PID_OK);
    assert_double_near(step(&q, 10.0, 9.0), 95.0 + 4.0 + 0.1, 1e-12);
    /* With b = 1 it is the positional retune. */
    c.b = 1.0;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    assert_int_equal(pid_reset(&p, 10.0, 9.0, 50.0), PID_OK);
    (void)step(&p, 10.0, 9.0);
    q = p;
    assert_int_equal(pid_set_gains(&p, &g, PID_RETUNE_ERROR_POSITIONAL), PID_OK);
    assert_int_equal(pid_set_gains(&q, &g, PID_RETUNE_KEEP_INTEGRAL), PID_OK);
    assert_double_near(step(&p, 10.0, 9.2), step(&q, 10.0, 9.2), 1e-12);
}

/* A controller like the plain PID of tank-controller: Kp 2, Ki 1, no D, h = 0.1 s, output 0..100, the
 * integral window derived from the output limits (integral_auto). */
static pid_config_t weighted(double b)
{
    pid_config_t c = bare(2.0, 1.0, 0.0, 0.1);
    c.out_min = 0.0;
    c.out_max = 100.0;
    c.integral_auto = true;
    c.b = b;
    return c;
}

static void test_setpoint_weight_integral_window(void **state)
{
    (void)state;
    pid_controller_t p;
    /* At rest at r = y = 10 with b = 0.5: P = 2 (5 - 10) = -10, so holding u = 95 needs I = 105, beyond
     * the output range: the window is [0 + Kp (1 - b) r, 100 + Kp (1 - b) r] = [10, 110]. */
    pid_config_t c = weighted(0.5);
    assert_int_equal(pid_init(&p, &c), PID_OK);
    assert_int_equal(pid_reset(&p, 10.0, 10.0, 95.0), PID_OK);
    assert_double_near(step(&p, 10.0, 10.0), 95.0, 1e-12);
    assert_double_near(pid_last_terms(&p).i, 105.0, 1e-12);
    /* Windup bound: e = 10 held with the output saturated integrates I up to 110 and no further. */
    for (int k = 0; k < 300; k++) {
        assert_double_near(step(&p, 10.0, 0.0), 100.0, 0.0);
    }
    assert_double_near(pid_last_terms(&p).i, 110.0, 1e-12);
    /* b = 1: the window is the output range, exactly as before the shift existed. */
    c.b = 1.0;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    for (int k = 0; k < 300; k++) {
        (void)step(&p, 10.0, 0.0);
    }
    assert_double_near(pid_last_terms(&p).i, 100.0, 0.0);
    /* pid_track clamps into the shifted window: with b = 0.5 at r = 10 the lowest integral is 10. */
    c.b = 0.5;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    (void)step(&p, 10.0, 10.0);
    assert_int_equal(pid_track(&p, -50.0), PID_OK);
    assert_double_near(pid_last_terms(&p).i, 10.0, 1e-12);
}

static void test_setpoint_step_moves_window_not_integral(void **state)
{
    (void)state;
    pid_controller_t p;
    /* b = 0: P = -Kp y, the setpoint enters through the integral only. At rest at 10 cm with u = 50:
     * I = 50 + 2 * 10 = 70 in the window [20, 120]. */
    pid_config_t c = weighted(0.0);
    assert_int_equal(pid_init(&p, &c), PID_OK);
    assert_int_equal(pid_reset(&p, 10.0, 10.0, 50.0), PID_OK);
    assert_double_near(step(&p, 10.0, 10.0), 50.0, 1e-12);
    /* Step to 40 cm: the window moves to [80, 180], past I. I is not pulled up to 80 (that would kick the
     * output by 10, which b = 0 exists to avoid): it integrates on from 70, u = -20 + 70 + 3 = 53. */
    assert_double_near(step(&p, 40.0, 10.0), 53.0, 1e-12);
    assert_double_near(pid_last_terms(&p).i, 73.0, 1e-12);
    /* Below its window I must not go further down (the output it encodes at zero error, I - 80, is
     * already below out_min): e = -10 would take it to 72; it stays at 73. */
    assert_double_near(step(&p, 40.0, 50.0), 0.0, 0.0);
    assert_double_near(pid_last_terms(&p).i, 73.0, 1e-12);
    /* Back towards the window it moves freely: e = 20 adds 2. */
    assert_double_near(step(&p, 40.0, 20.0), 35.0, 1e-12);
    assert_double_near(pid_last_terms(&p).i, 75.0, 1e-12);
    /* Falling step at rest (b = 0.5, 40 -> 10 cm): the window drops from [40, 140] to [10, 110]; I = 120
     * (u = 100 at 40 cm) stays above it and only comes down. */
    c = weighted(0.5);
    assert_int_equal(pid_init(&p, &c), PID_OK);
    assert_int_equal(pid_reset(&p, 40.0, 40.0, 100.0), PID_OK);
    assert_double_near(step(&p, 40.0, 40.0), 100.0, 1e-12);
    assert_double_near(pid_last_terms(&p).i, 140.0, 1e-12);
    /* P = 2 (5 - 40) = -70, I = 140 - 3 = 137 (not clamped to 110): u = 67. */
    assert_double_near(step(&p, 10.0, 40.0), 67.0, 1e-12);
    assert_double_near(pid_last_terms(&p).i, 137.0, 1e-12);
}

static void test_explicit_integral_limits_are_not_shifted(void **state)
{
    (void)state;
    pid_config_t c = weighted(0.5);
    c.integral_auto = false;
    c.integral_min = -50.0;
    c.integral_max = 50.0;
    pid_controller_t p;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    for (int k = 0; k < 1000; k++) {
        (void)step(&p, 10.0, 0.0);
    }
    assert_double_near(pid_last_terms(&p).i, 50.0, 0.0);
}

/* Table II gains, b = 0.5, the pump range 0..300 cm^3/s, at rest at 12 cm with 110 cm^3/s: the integral is
 * 110 + 83.5 * 0.5 * 12 = 611, beyond the output range. */
static void at_rest_b_half(pid_controller_t *p)
{
    pid_config_t c;
    pid_default_config(&c);
    c.b = 0.5;
    c.kd = 0.0;
    assert_int_equal(pid_init(p, &c), PID_OK);
    assert_int_equal(pid_reset(p, 12.0, 12.0, 110.0), PID_OK);
    assert_double_near(step(p, 12.0, 12.0), 110.0, 1e-9);
}

static void test_gain_change_bumpless_with_setpoint_weight(void **state)
{
    (void)state;
    pid_controller_t p;
    const double kps[] = {20.0, 40.0, 140.0, 300.0};
    for (size_t k = 0; k < sizeof kps / sizeof kps[0]; k++) {
        const pid_gains_t g = {.kp = kps[k], .ki = 14.5, .kd = 0.0};
        /* ERROR_POSITIONAL and BUMPLESS at rest: the output does not move, whatever Kp does to the window
         * (Kp = 300 needs I = 110 + 900 = 1010). */
        at_rest_b_half(&p);
        assert_int_equal(pid_set_gains(&p, &g, PID_RETUNE_ERROR_POSITIONAL), PID_OK);
        assert_double_near(step(&p, 12.0, 12.0), 110.0, 1e-9);
        assert_double_near(pid_last_terms(&p).i, 110.0 + kps[k] * 0.5 * 12.0, 1e-9);
        at_rest_b_half(&p);
        assert_int_equal(pid_set_gains(&p, &g, PID_RETUNE_BUMPLESS), PID_OK);
        assert_double_near(step(&p, 12.0, 12.0), 110.0, 1e-9);
        /* KEEP_INTEGRAL is positional: P's offset jumps by dKp (b - 1) r (limited to the output range). */
        at_rest_b_half(&p);
        assert_int_equal(pid_set_gains(&p, &g, PID_RETUNE_KEEP_INTEGRAL), PID_OK);
        assert_double_near(step(&p, 12.0, 12.0), fmin(fmax(110.0 - (kps[k] - 83.5) * 6.0, 0.0), 300.0), 1e-9);
    }
    /* Off rest (e = 0.5): BUMPLESS keeps P + I + D, so the next output moves by the increment Ki h e only. */
    at_rest_b_half(&p);
    const double u0 = step(&p, 12.0, 11.5);
    const pid_gains_t g = {.kp = 200.0, .ki = 14.5, .kd = 0.0};
    assert_int_equal(pid_set_gains(&p, &g, PID_RETUNE_BUMPLESS), PID_OK);
    assert_double_near(step(&p, 12.0, 11.5), u0 + 14.5 * 0.01 * 0.5, 1e-9);
    /* And the loop goes on integrating in the window of the new gains: rest at 12 cm again settles at
     * I = u + 200 * 0.5 * 12 for whatever u it holds. */
    for (int k = 0; k < 10; k++) {
        (void)step(&p, 12.0, 12.0);
    }
    const pid_terms_t t = pid_last_terms(&p);
    assert_double_near(t.output, t.i - 200.0 * 0.5 * 12.0, 1e-9);
}

/* Back-calculation tracking time in use, from one saturated sample (I(k) = I(k-1) + Ki h e + (h/Tt)(u - v),
 * v = P + I(k-1) + Ki h e + D). */
static double measured_tt(pid_controller_t *p, double ki, double h, double r, double y)
{
    const double i_prev = pid_last_terms(p).i;
    (void)step(p, r, y);
    const pid_terms_t t = pid_last_terms(p);
    assert_true(t.saturated);
    return h * (t.output - t.unlimited) / (t.i - i_prev - ki * h * (r - y));
}

static void test_tracking_time_follows_gains(void **state)
{
    (void)state;
    pid_config_t c = bare(1.0, 1.0, 0.0, 0.1);
    c.out_min = -5.0;
    c.out_max = 5.0;
    c.antiwindup = PID_AW_BACK_CALCULATION;
    c.tt_auto = true;
    c.tt_s = 0.0;
    pid_controller_t p;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    (void)step(&p, 10.0, 0.0);
    /* Automatic Tt = Ti = Kp/Ki = 1 s without D. */
    assert_double_near(measured_tt(&p, 1.0, 0.1, 10.0, 0.0), 1.0, 1e-9);
    /* Kp 4, Kd 16: Ti = 4 s, Td = 4 s, Tt = sqrt(Ti Td) = 4 s from the next sample on, whatever the mode. */
    const pid_retune_t modes[] = {PID_RETUNE_KEEP_INTEGRAL, PID_RETUNE_BUMPLESS, PID_RETUNE_ERROR_POSITIONAL};
    for (size_t k = 0; k < 3; k++) {
        pid_gains_t g = {.kp = 4.0, .ki = 1.0, .kd = 16.0};
        assert_int_equal(pid_set_gains(&p, &g, modes[k]), PID_OK);
        assert_double_near(measured_tt(&p, 1.0, 0.1, 10.0, 0.0), 4.0, 1e-9);
        /* Ki = 0: 1 s; then back to Kp 1, Ki 1 without D: 1 s. */
        g = (pid_gains_t){.kp = 9.0, .ki = 1.0, .kd = 0.0};
        assert_int_equal(pid_set_gains(&p, &g, modes[k]), PID_OK);
        assert_double_near(measured_tt(&p, 1.0, 0.1, 10.0, 0.0), 9.0, 1e-9);
        g = (pid_gains_t){.kp = 1.0, .ki = 1.0, .kd = 0.0};
        assert_int_equal(pid_set_gains(&p, &g, modes[k]), PID_OK);
        assert_double_near(measured_tt(&p, 1.0, 0.1, 10.0, 0.0), 1.0, 1e-9);
    }
    /* A configured Tt is kept whatever the gains. */
    c.tt_auto = false;
    c.tt_s = 2.5;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    (void)step(&p, 10.0, 0.0);
    const pid_gains_t g = {.kp = 4.0, .ki = 1.0, .kd = 16.0};
    assert_int_equal(pid_set_gains(&p, &g, PID_RETUNE_KEEP_INTEGRAL), PID_OK);
    assert_double_near(measured_tt(&p, 1.0, 0.1, 10.0, 0.0), 2.5, 1e-9);
}

/* FNV-1a over the bit patterns of every output and integral of a scripted run. */
static uint64_t fnv_bits(uint64_t h, double x)
{
    uint64_t bits;
    memcpy(&bits, &x, sizeof bits);
    for (int k = 0; k < 8; k++) {
        h ^= (bits >> (8 * k)) & 0xFFu;
        h *= 0x100000001b3u;
    }
    return h;
}

/* Steps 9 -> 12 -> 5 -> 15 -> 9 cm on a first-order lag (gain 0.05 cm per cm^3/s, 20 s), saturating both
 * ways, with tracking, a reset and a manual phase; gain changes every sample when scheduled. */
static uint64_t scripted_run_hash(const pid_config_t *c, bool scheduled, pid_retune_t retune)
{
    pid_controller_t p;
    assert_int_equal(pid_init(&p, c), PID_OK);
    assert_int_equal(pid_reset(&p, 9.0, 9.0, 95.64), PID_OK);
    uint64_t h = 0xcbf29ce484222325u;
    double y = 9.0;
    const double rs[] = {9.0, 12.0, 5.0, 15.0, 9.0};
    for (int k = 0; k < 10000; k++) {
        const double r = rs[k / 2000];
        if (scheduled) {
            const double e = r - y;
            const pid_gains_t g = {
                .kp = 60.0 + 20.0 * tanh(e), .ki = 10.0 + 4.0 * fabs(tanh(e)), .kd = 100.0};
            assert_int_equal(pid_set_gains(&p, &g, retune), PID_OK);
        }
        if (k == 3000) {
            assert_int_equal(pid_track(&p, 0.0), PID_OK);
        }
        if (k == 5000) {
            assert_int_equal(pid_set_mode(&p, PID_MODE_MANUAL), PID_OK);
        }
        if (k == 5200) {
            assert_int_equal(pid_set_mode(&p, PID_MODE_AUTO), PID_OK);
        }
        const double u = step(&p, r, y);
        y += c->dt_s / 20.0 * (0.05 * u + 9.0 - 0.05 * 95.64 - y);
        h = fnv_bits(fnv_bits(h, u), pid_last_terms(&p).i);
    }
    return h;
}

/* b = 1 (the demo's PID) and the fuzzy PID's structure (b = 0.85 with explicit integral limits, gains
 * scheduled every sample) must compute bit for bit what they did before the shifted integral window and
 * the automatic Tt on gain changes existed: the golden telemetry of the demo depends on it. The hashes were
 * recorded with the code before that change. */
static void test_unweighted_paths_bit_identical(void **state)
{
    (void)state;
    pid_config_t c;
    pid_default_config(&c);
    const uint64_t pid_b1 = scripted_run_hash(&c, false, PID_RETUNE_KEEP_INTEGRAL);
    c.antiwindup = PID_AW_CLAMPING;
    const uint64_t pid_b1_clamping = scripted_run_hash(&c, false, PID_RETUNE_KEEP_INTEGRAL);
    pid_default_config(&c);
    c.deriv = PID_DERIV_ON_MEASUREMENT;
    c.filter_tf_s = 0.2;
    c.b = 0.85;
    c.c = 0.0;
    c.integral_auto = false;
    c.integral_min = -1e4;
    c.integral_max = 1e4;
    c.antiwindup = PID_AW_CLAMPING;
    const uint64_t fuzzy_like = scripted_run_hash(&c, true, PID_RETUNE_ERROR_POSITIONAL);
    print_message("hashes: 0x%016llx 0x%016llx 0x%016llx\n", (unsigned long long)pid_b1,
                  (unsigned long long)pid_b1_clamping, (unsigned long long)fuzzy_like);
    assert_true(pid_b1 == PID_B1_HASH);
    assert_true(pid_b1_clamping == PID_B1_CLAMPING_HASH);
    assert_true(fuzzy_like == FUZZY_LIKE_HASH);
}

static void test_reset_and_bad_inputs(void **state)
{
    (void)state;
    pid_config_t c;
    pid_default_config(&c);
    pid_controller_t p;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    assert_int_equal(pid_reset(&p, 9.0, 9.0, 95.64), PID_OK);
    assert_double_near(step(&p, 9.0, 9.0), 95.64, 1e-12);
    c.b = 0.5;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    c.integral_auto = false;
    c.integral_min = -5000.0;
    c.integral_max = 5000.0;
    assert_int_equal(pid_init(&p, &c), PID_OK);
    assert_int_equal(pid_reset(&p, 9.0, 8.5, 120.0), PID_OK);
    assert_double_near(step(&p, 9.0, 8.5), 120.0, 1e-9);
    double u = 0.0;
    assert_int_equal(pid_update(&p, (double)NAN, 9.0, &u), PID_ERR_INPUT);
    assert_double_near(u, 120.0, 1e-9);
    assert_int_equal(pid_update(&p, 9.0, (double)INFINITY, &u), PID_ERR_INPUT);
    assert_int_equal(pid_reset(&p, 9.0, 9.0, (double)NAN), PID_ERR_VALUE);
    assert_int_equal(pid_update(NULL, 9.0, 9.0, &u), PID_ERR_NULL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults_are_table_ii),
        cmocka_unit_test(test_validation_names_field),
        cmocka_unit_test(test_proportional_and_output_limits),
        cmocka_unit_test(test_integral_backward_euler),
        cmocka_unit_test(test_windup_without_antiwindup),
        cmocka_unit_test(test_clamping_antiwindup),
        cmocka_unit_test(test_back_calculation_antiwindup),
        cmocka_unit_test(test_integral_limits),
        cmocka_unit_test(test_derivative_filter_backward_difference),
        cmocka_unit_test(test_derivative_filter_from_n_and_unfiltered),
        cmocka_unit_test(test_setpoint_weights_and_derivative_kick),
        cmocka_unit_test(test_ideal_equals_parallel),
        cmocka_unit_test(test_rate_limit),
        cmocka_unit_test(test_rate_limit_counts_for_clamping),
        cmocka_unit_test(test_bumpless_manual_auto),
        cmocka_unit_test(test_track_external_output),
        cmocka_unit_test(test_gain_change_keeps_integral),
        cmocka_unit_test(test_gain_change_error_positional),
        cmocka_unit_test(test_reset_and_bad_inputs),
        cmocka_unit_test(test_setpoint_weight_integral_window),
        cmocka_unit_test(test_setpoint_step_moves_window_not_integral),
        cmocka_unit_test(test_explicit_integral_limits_are_not_shifted),
        cmocka_unit_test(test_gain_change_bumpless_with_setpoint_weight),
        cmocka_unit_test(test_tracking_time_follows_gains),
        cmocka_unit_test(test_unweighted_paths_bit_identical),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
