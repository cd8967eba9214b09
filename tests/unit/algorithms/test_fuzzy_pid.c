/* Fuzzy PID: validation, CE filter, scheduling = FIS output, Ki floor, the incremental (bumpless) and
 * positional retune laws, reset/track and bad inputs. */
#include "test_util.h"

#include <string.h>

#include "fis.h"
#include "fuzzy_pid.h"

static fuzzy_config_t g_fis;

static int setup(void **state)
{
    (void)state;
    tank_error_t err;
    if (fis_load_file(TANK_FIS_DIR "/fuzzy_pid.fis", &g_fis, &err) != FIS_OK) {
        char text[TANK_ERROR_MESSAGE_MAX + TANK_ERROR_FILE_MAX + 16];
        fprintf(stderr, "%s\n", tank_error_format(&err, text, sizeof text));
        return -1;
    }
    return 0;
}

static fuzzy_pid_config_t default_cfg(void)
{
    fuzzy_pid_config_t c;
    fuzzy_pid_default_config(&c);
    c.fis = &g_fis;
    return c;
}

static void expect_init(const fuzzy_pid_config_t *c, fuzzy_pid_status_t want)
{
    static fuzzy_pid_t f;
    tank_error_t err;
    assert_int_equal(fuzzy_pid_init(&f, c, &err), want);
    /* Failures the fuzzy_pid layer finds itself carry its fixed text; success leaves no message. */
    assert_string_equal(err.message, want == FUZZY_PID_OK ? "" : fuzzy_pid_strerror(want));
}

static void test_validation(void **state)
{
    (void)state;
    static fuzzy_pid_t f;
    fuzzy_pid_config_t c = default_cfg();
    expect_init(&c, FUZZY_PID_OK);
    c.fis = NULL;
    expect_init(&c, FUZZY_PID_ERR_NULL);
    c = default_cfg();
    c.ge = 0.0;
    expect_init(&c, FUZZY_PID_ERR_SCALING);
    c = default_cfg();
    c.gce = (double)INFINITY;
    expect_init(&c, FUZZY_PID_ERR_SCALING);
    c = default_cfg();
    c.ce_filter_tf_s = -1.0;
    expect_init(&c, FUZZY_PID_ERR_CE_FILTER);
    c = default_cfg();
    c.ki_min = 0.0; /* integral action may never be switched off */
    expect_init(&c, FUZZY_PID_ERR_KI_MIN);
    c = default_cfg();
    c.pid.dt_s = 0.0;
    tank_error_t err;
    assert_int_equal(fuzzy_pid_init(&f, &c, &err), FUZZY_PID_ERR_PID);
    assert_string_equal(err.message, pid_strerror(PID_ERR_DT));
    c = default_cfg();
    c.retune = (pid_retune_t)3;
    assert_int_equal(fuzzy_pid_init(&f, &c, &err), FUZZY_PID_ERR_PID);
    assert_non_null(strstr(err.message, "retune = 3"));

    static fuzzy_config_t bad;
    bad = g_fis;
    bad.num_outputs = 2;
    c = default_cfg();
    c.fis = &bad;
    expect_init(&c, FUZZY_PID_ERR_SHAPE);
    bad = g_fis;
    bad.outputs[1].min = -1.0; /* Ki range admitting negative gains */
    expect_init(&c, FUZZY_PID_ERR_GAINS);
    /* Gains the pump range cannot use (issue 11: a Kp range up to 1.7e308 loaded and ran bang-bang). */
    bad = g_fis;
    bad.outputs[0].max = 1e6;
    assert_int_equal(fuzzy_pid_init(&f, &c, &err), FUZZY_PID_ERR_GAINS);
    assert_string_equal(err.message,
                        "[Output1] 'Kp' Range=[28 1e+06]: above 3000, the most the pump range (0 .. 300 "
                        "cm^3/s) can use (it would swing the whole range on a 0.1 cm error); allowed: "
                        "max <= 3000");
    bad.outputs[0].max = 3000.0; /* the bound itself is allowed */
    expect_init(&c, FUZZY_PID_OK);
    bad = g_fis;
    bad.outputs[2].max = 3001.0;
    assert_int_equal(fuzzy_pid_init(&f, &c, &err), FUZZY_PID_ERR_GAINS);
    assert_non_null(strstr(err.message, "[Output3] 'Kd'"));
    /* A narrower pump range lowers the bounds: Ki 10.5 is the most 1.05 cm^3/s can use. */
    bad = g_fis;
    c.pid.out_max = 1.0;
    assert_int_equal(fuzzy_pid_init(&f, &c, &err), FUZZY_PID_ERR_GAINS);
    assert_non_null(strstr(err.message, "[Output1] 'Kp' Range=[28 140]: above 10,"));
    c = default_cfg();
    c.fis = &bad;
    c.gains_mode = FUZZY_PID_GAINS_RELATIVE; /* factors: at most FUZZY_PID_FACTOR_MAX */
    assert_int_equal(fuzzy_pid_init(&f, &c, &err), FUZZY_PID_ERR_GAINS);
    assert_string_equal(
        err.message, "[Output1] 'Kp' Range=[28 140]: a factor on the base gain above 10; allowed: max <= 10");
    c = default_cfg();
    c.fis = &bad;
    bad = g_fis;
    bad.rules[3].consequent[2] = 9;
    assert_int_equal(fuzzy_pid_init(&f, &c, &err), FUZZY_PID_ERR_FIS);
    assert_non_null(strstr(err.message, "rule 4"));
    /* Success clears what the last failure left. */
    assert_int_equal(fuzzy_pid_init(&f, &(fuzzy_pid_config_t){.fis = NULL}, &err), FUZZY_PID_ERR_NULL);
    c = default_cfg();
    assert_int_equal(fuzzy_pid_init(&f, &c, &err), FUZZY_PID_OK);
    assert_string_equal(err.message, "");
}

static void test_schedule_is_fis_output_and_ce_filter(void **state)
{
    (void)state;
    static fuzzy_pid_t f;
    static fuzzy_t ref;
    fuzzy_pid_config_t c = default_cfg();
    assert_int_equal(fuzzy_pid_init(&f, &c, NULL), FUZZY_PID_OK);
    assert_int_equal(fuzzy_init(&ref, &g_fis, NULL), FUZZY_OK);
    double u = 0.0;
    fuzzy_pid_info_t info;
    assert_int_equal(fuzzy_pid_update(&f, 10.0, 9.6, &u, &info), FUZZY_PID_OK);
    assert_double_near(info.e_cm, 0.4, 1e-12);
    assert_double_near(info.ce_cm_s, 0.0, 0.0); /* first sample: no history */
    /* y rises 1 mm, then 1 mm more. Two backward-Euler stages, Tf = 0.5 s, h = 10 ms: the level stage
     * yf = (0.5 yf + 0.01 y)/0.51 moves 0.01/0.51 of each step, the difference stage
     * ce = 0.5/0.51 ce - dyf/0.51 takes that. */
    assert_int_equal(fuzzy_pid_update(&f, 10.0, 9.601, &u, &info), FUZZY_PID_OK);
    const double yf1 = (0.5 * 9.6 + 0.01 * 9.601) / 0.51;
    const double ce1 = -(yf1 - 9.6) / 0.51;
    assert_double_near(ce1, -0.001 * 0.01 / (0.51 * 0.51), 1e-12); /* 9.6 - yf1 cancels digits */
    assert_double_near(info.ce_cm_s, ce1, 1e-12);
    assert_int_equal(fuzzy_pid_update(&f, 10.0, 9.602, &u, &info), FUZZY_PID_OK);
    const double yf2 = (0.5 * yf1 + 0.01 * 9.602) / 0.51;
    const double ce2 = 0.5 / 0.51 * ce1 - (yf2 - yf1) / 0.51;
    assert_double_near(info.ce_cm_s, ce2, 1e-12);
    const double x[2] = {10.0 - 9.602, ce2};
    fuzzy_result_t r;
    assert_int_equal(fuzzy_evaluate(&ref, x, 2, &r), FUZZY_OK);
    assert_double_near(info.gains.kp, r.outputs[0], 1e-9);
    assert_double_near(info.gains.ki, r.outputs[1], 1e-9);
    assert_double_near(info.gains.kd, r.outputs[2], 1e-9);
    assert_double_near(pid_get_gains(&f.pid).kp, r.outputs[0], 1e-9);
    /* Input scaling: ge = 2 doubles E before the FIS. */
    c.ge = 2.0;
    assert_int_equal(fuzzy_pid_init(&f, &c, NULL), FUZZY_PID_OK);
    assert_int_equal(fuzzy_pid_update(&f, 10.0, 9.8, &u, &info), FUZZY_PID_OK);
    const double x2[2] = {0.4, 0.0};
    assert_int_equal(fuzzy_evaluate(&ref, x2, 2, &r), FUZZY_OK);
    assert_double_near(info.gains.kp, r.outputs[0], 1e-9);
    /* E beyond the universe is clamped and counted. */
    assert_int_equal(fuzzy_pid_update(&f, 14.0, 9.8, &u, &info), FUZZY_PID_OK);
    assert_int_equal(info.fuzzy.clamped_mask, 1u);
    assert_int_equal(f.stats.inputs_clamped, 1);
    assert_int_equal(f.stats.updates, 2);
}

/* Sensor noise (the plant emulator's default, Gaussian sigma = 0.02 cm at h = 10 ms) at a constant level:
 * the second-order CE filter leaves a standard deviation of about sigma sqrt(h/(4 Tf^3)) = 0.0028 cm/s
 * (a first-order one would leave sigma/Tf = 0.04 cm/s, nearly one CE membership spacing). */
static void test_ce_filter_rejects_sensor_noise(void **state)
{
    (void)state;
    static fuzzy_pid_t f;
    const fuzzy_pid_config_t c = default_cfg();
    assert_int_equal(fuzzy_pid_init(&f, &c, NULL), FUZZY_PID_OK);
    assert_int_equal(fuzzy_pid_reset(&f, 9.0, 9.0, 95.64), FUZZY_PID_OK);
    uint64_t rng = 0x9E3779B97F4A7C15u;
    double sum2 = 0.0;
    size_t n = 0;
    for (size_t k = 0; k < 60000; k++) {
        double uni[2];
        for (size_t j = 0; j < 2; j++) {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            uni[j] = (double)(rng >> 11) * 0x1.0p-53;
        }
        const double noise = 0.02 * sqrt(-2.0 * log(1.0 - uni[0])) * cos(6.283185307179586 * uni[1]);
        double u = 0.0;
        fuzzy_pid_info_t info;
        assert_int_equal(fuzzy_pid_update(&f, 9.0, 9.0 + noise, &u, &info), FUZZY_PID_OK);
        if (k >= 1000) { /* past the filter's start-up */
            sum2 += info.ce_cm_s * info.ce_cm_s;
            n++;
        }
    }
    const double std = sqrt(sum2 / (double)n);
    const double predicted = 0.02 * sqrt(0.01 / (4.0 * 0.5 * 0.5 * 0.5));
    print_message("CE noise: std %.5f cm/s (predicted %.5f)\n", std, predicted);
    assert_true(std > 0.8 * predicted && std < 1.2 * predicted);
}

static void test_ki_floor(void **state)
{
    (void)state;
    static fuzzy_config_t low;
    low = g_fis;
    low.outputs[1].min = 0.0; /* a user FIS that can schedule Ki near 0 */
    for (size_t m = 0; m < low.outputs[1].num_mfs; m++) {
        for (size_t p = 0; p < 3; p++) {
            low.outputs[1].mfs[m].params[p] -= 3.0;
        }
    }
    fuzzy_pid_config_t c = default_cfg();
    c.fis = &low;
    c.ki_min = 2.0;
    static fuzzy_pid_t f;
    assert_int_equal(fuzzy_pid_init(&f, &c, NULL), FUZZY_PID_OK);
    double u = 0.0;
    fuzzy_pid_info_t info;
    /* E = PB: the table says Ki = S, centroid about 0.9 here; the floor lifts it to 2. */
    assert_int_equal(fuzzy_pid_update(&f, 10.0, 9.0, &u, &info), FUZZY_PID_OK);
    assert_double_near(info.gains.ki, 2.0, 0.0);
    assert_true(info.fuzzy.outputs[1] < 2.0);
    assert_int_equal(f.stats.ki_floor_hits, 1);
    /* E = Z: Ki = B, no floor. */
    assert_int_equal(fuzzy_pid_update(&f, 10.0, 10.0, &u, &info), FUZZY_PID_OK);
    assert_true(info.gains.ki > 2.0);
    assert_int_equal(f.stats.ki_floor_hits, 1);
}

/* A level trajectory that sweeps E and CE through several rules. */
static double traj(int k)
{
    return 9.3 + 0.5 * sin(0.01 * k) + 0.05 * sin(0.13 * k);
}

static void test_bumpless_retune_is_incremental_form(void **state)
{
    (void)state;
    fuzzy_pid_config_t c = default_cfg();
    c.retune = PID_RETUNE_BUMPLESS;
    c.pid.out_min = -1e6;
    c.pid.out_max = 1e6;
    static fuzzy_pid_t f;
    assert_int_equal(fuzzy_pid_init(&f, &c, NULL), FUZZY_PID_OK);
    assert_int_equal(fuzzy_pid_reset(&f, 10.0, traj(0), 95.64), FUZZY_PID_OK);
    double u_prev = 0.0;
    assert_int_equal(fuzzy_pid_update(&f, 10.0, traj(0), &u_prev, NULL), FUZZY_PID_OK);
    assert_double_near(u_prev, 95.64, 1e-9); /* reset is exact for the same r, y */
    double psig_prev = f.pid.p_sig;
    double d_prev = f.pid.d_filt;
    double max_gain_change = 0.0;
    double kp_prev = pid_get_gains(&f.pid).kp;
    for (int k = 1; k < 2000; k++) {
        double u = 0.0;
        fuzzy_pid_info_t info;
        const double r = 10.0;
        assert_int_equal(fuzzy_pid_update(&f, r, traj(k), &u, &info), FUZZY_PID_OK);
        /* u(k) - u(k-1) = Kp(k) dP + Ki(k) h e(k) + Kd(k) dD: gain changes alone never move the output. */
        const pid_gains_t g = info.gains;
        const double want =
            g.kp * (f.pid.p_sig - psig_prev) + g.ki * 0.01 * info.e_cm + g.kd * (f.pid.d_filt - d_prev);
        assert_double_near(u - u_prev, want, 1e-9);
        max_gain_change = fmax(max_gain_change, fabs(g.kp - kp_prev));
        kp_prev = g.kp;
        u_prev = u;
        psig_prev = f.pid.p_sig;
        d_prev = f.pid.d_filt;
    }
    assert_true(max_gain_change > 0.1); /* the schedule really moved */
}

static void test_error_positional_retune_default(void **state)
{
    (void)state;
    fuzzy_pid_config_t c = default_cfg();
    assert_int_equal(c.retune, PID_RETUNE_ERROR_POSITIONAL);
    c.pid.out_min = -1e6;
    c.pid.out_max = 1e6;
    static fuzzy_pid_t f;
    assert_int_equal(fuzzy_pid_init(&f, &c, NULL), FUZZY_PID_OK);
    assert_int_equal(fuzzy_pid_reset(&f, 10.0, traj(0), 95.64), FUZZY_PID_OK);
    /* u = Kp(k) e(k) + J(k) + Kd(k) d(k), where J = I + Kp (b - 1) r collects what does not scale with the
     * current gains: J(k) = J(k-1) + Ki(k) h e(k). So gain changes act on the error like a positional PID and
     * the b < 1 offset never jumps. */
    const double b = c.pid.b;
    double j_prev = f.pid.integral + pid_get_gains(&f.pid).kp * (b - 1.0) * 10.0;
    for (int k = 0; k < 1000; k++) {
        double u = 0.0;
        fuzzy_pid_info_t info;
        assert_int_equal(fuzzy_pid_update(&f, 10.0, traj(k), &u, &info), FUZZY_PID_OK);
        const pid_gains_t g = info.gains;
        const double j = j_prev + g.ki * 0.01 * info.e_cm;
        assert_double_near(u, g.kp * info.e_cm + j + g.kd * f.pid.d_filt, 1e-8);
        j_prev = j;
    }
}

static void test_positional_retune(void **state)
{
    (void)state;
    fuzzy_pid_config_t c = default_cfg();
    c.retune = PID_RETUNE_KEEP_INTEGRAL;
    c.pid.b = 1.0;
    c.pid.out_min = -1e6;
    c.pid.out_max = 1e6;
    static fuzzy_pid_t f;
    assert_int_equal(fuzzy_pid_init(&f, &c, NULL), FUZZY_PID_OK);
    assert_int_equal(fuzzy_pid_reset(&f, 10.0, traj(0), 95.64), FUZZY_PID_OK);
    double i_prev = f.pid.integral;
    for (int k = 1; k < 500; k++) {
        double u = 0.0;
        fuzzy_pid_info_t info;
        assert_int_equal(fuzzy_pid_update(&f, 10.0, traj(k), &u, &info), FUZZY_PID_OK);
        /* Positional: u = Kp e + I + Kd d with I(k) = I(k-1) + Ki(k) h e(k) (integral kept as output). */
        const pid_gains_t g = info.gains;
        assert_double_near(f.pid.integral, i_prev + g.ki * 0.01 * info.e_cm, 1e-9);
        assert_double_near(u, g.kp * info.e_cm + f.pid.integral + g.kd * f.pid.d_filt, 1e-9);
        i_prev = f.pid.integral;
    }
}

static void test_reset_track_and_bad_input(void **state)
{
    (void)state;
    fuzzy_pid_config_t c = default_cfg();
    static fuzzy_pid_t f;
    assert_int_equal(fuzzy_pid_init(&f, &c, NULL), FUZZY_PID_OK);
    assert_int_equal(fuzzy_pid_reset(&f, 9.0, 9.0, 95.64), FUZZY_PID_OK);
    double u = 0.0;
    assert_int_equal(fuzzy_pid_update(&f, 9.0, 9.0, &u, NULL), FUZZY_PID_OK);
    assert_double_near(u, 95.64, 1e-9); /* gains jumped from the PID defaults to the FIS, output did not */
    assert_int_equal(fuzzy_pid_track(&f, 50.0), FUZZY_PID_OK);
    fuzzy_pid_info_t info;
    assert_int_equal(fuzzy_pid_update(&f, 9.5, 9.0, &u, &info), FUZZY_PID_OK);
    /* From 50: + Kp b dr (b = 0.85, dr = 0.5) + Ki h e; the setpoint-weight offset moved into the integral
     * when Kp changed, and the derivative on measurement sees no change. */
    assert_double_near(u, 50.0 + info.gains.kp * 0.85 * 0.5 + info.gains.ki * 0.01 * 0.5, 1e-9);
    const double held = u;
    assert_int_equal(fuzzy_pid_update(&f, (double)NAN, 9.0, &u, NULL), FUZZY_PID_ERR_INPUT);
    assert_double_near(u, held, 0.0);
    assert_int_equal(fuzzy_pid_reset(&f, 9.0, (double)NAN, 1.0), FUZZY_PID_ERR_INPUT);
    assert_int_equal(fuzzy_pid_track(&f, (double)INFINITY), FUZZY_PID_ERR_INPUT);
    assert_int_equal(fuzzy_pid_update(NULL, 9.0, 9.0, &u, NULL), FUZZY_PID_ERR_NULL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_validation),
        cmocka_unit_test(test_schedule_is_fis_output_and_ce_filter),
        cmocka_unit_test(test_ce_filter_rejects_sensor_noise),
        cmocka_unit_test(test_ki_floor),
        cmocka_unit_test(test_bumpless_retune_is_incremental_form),
        cmocka_unit_test(test_error_positional_retune_default),
        cmocka_unit_test(test_positional_retune),
        cmocka_unit_test(test_reset_track_and_bad_input),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
