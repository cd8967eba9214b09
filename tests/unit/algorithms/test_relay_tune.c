/* relay_tune against limit cycles computed by hand (controller/algorithms/relay_tune.h has the method). */
#include "test_util.h"

#include <stdlib.h>
#include <string.h>

#include "relay_tune.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static relay_tune_config_t base(void)
{
    relay_tune_config_t c;
    relay_tune_default_config(&c);
    c.dt_s = 0.01;
    c.y0_cm = 9.0;
    c.bias_cm3s = 50.0;
    c.d_cm3s = 20.0;
    c.hysteresis_cm = 0.1;
    c.cycles = 3;
    c.tolerance = 0.01;
    c.timeout_s = 100.0;
    return c;
}

static relay_tune_t *tuner(const relay_tune_config_t *c)
{
    relay_tune_t *t = calloc(1, sizeof *t);
    assert_non_null(t);
    tank_error_t err;
    if (relay_tune_init(t, c, &err) != RELAY_TUNE_OK) {
        fail_msg("relay_tune_init: %s", err.message);
    }
    return t;
}

/* Integrator with a dead time n steps, y(k+1) = y(k) + dt k_int (u(k-n) - bias), against the relay. By
 * hand (kd = k_int d = 1 cm/s, L = 1 s, eps = 0.1 cm, dt = 0.01 s): the relay switches one sample after
 * e crosses -+eps, and the level keeps moving for L after it, so each half cycle the level travels
 * 2 (eps + kd (L + dt)): peak P = eps + kd (L + dt) = 1.11 cm, period 4 P / kd = 4.44 s (444 samples).
 * The wave is a triangle of peak P: fundamental 8 P / pi^2 = 0.899747 cm, Ku = 4 d / (pi a) = pi d / (2 P)
 * = 28.30216 cm^3/s per cm. */
typedef struct {
    double y;
    double hist[512];
    unsigned n;
    unsigned head;
    double k_int;
    double bias;
} integrator_t;

static void integrator_init(integrator_t *p, double y, double bias, double k_int, unsigned n)
{
    memset(p, 0, sizeof *p);
    p->y = y;
    p->bias = bias;
    p->k_int = k_int;
    p->n = n;
    for (unsigned i = 0; i < n; i++) {
        p->hist[i] = bias;
    }
}

/* Applies u for one step and returns the new level. */
static double integrator_step(integrator_t *p, double u, double dt)
{
    const double delayed = p->n == 0 ? u : p->hist[p->head];
    if (p->n > 0) {
        p->hist[p->head] = u;
        p->head = (p->head + 1) % p->n;
    }
    p->y += dt * p->k_int * (delayed - p->bias);
    return p->y;
}

static void run_integrator(relay_tune_t *t, integrator_t *p, int max_steps)
{
    double y = p->y;
    for (int i = 0; i < max_steps && relay_tune_phase(t) == RELAY_TUNE_RUNNING; i++) {
        double u = 0.0;
        tank_error_t err;
        const relay_tune_status_t st = relay_tune_update(t, y, &u, &err);
        if (st != RELAY_TUNE_OK) {
            fail_msg("relay_tune_update at step %d: %s", i, err.message);
        }
        y = integrator_step(p, u, 0.01);
    }
}

static void test_integrator_with_dead_time(void **state)
{
    (void)state;
    relay_tune_config_t c = base();
    c.adapt_bias = false;
    relay_tune_t *t = tuner(&c);
    integrator_t p;
    integrator_init(&p, 9.0, 50.0, 0.05, 100);
    run_integrator(t, &p, 100000);
    assert_int_equal(relay_tune_phase(t), RELAY_TUNE_DONE);
    const relay_tune_result_t *r = relay_tune_result(t);
    assert_int_equal(r->status, RELAY_TUNE_OK);
    assert_double_near(r->tu_s, 4.44, 1e-9);
    assert_double_near(r->peak_cm, 1.11, 1e-9);
    /* the sampled triangle's fundamental differs from 8P/pi^2 by the rectangle rule only */
    assert_double_near(r->amplitude_cm, 0.899747, 2e-4);
    assert_double_near(r->ku, 28.30216, 0.01);
    assert_double_near(r->phi_rad, asin(0.1 / r->amplitude_cm), 1e-12);
    assert_double_near(r->bias_cm3s, 50.0, 1e-9);
    assert_double_near(r->d_cm3s, 20.0, 0.0);
    /* the first full cycle starts at the first switch to +1 (sample 333), the 3 agreeing ones end at
     * 333 + 3 * 444 = 1665 */
    assert_int_equal(r->cycles_seen, 3);
    assert_double_near(r->duration_s, 16.65, 1e-9);
    /* after the end the pump goes back to the bias */
    double u = 0.0;
    assert_int_equal(relay_tune_update(t, 9.5, &u, NULL), RELAY_TUNE_OK);
    assert_double_near(u, 50.0, 1e-9);
    free(t);
}

/* A sinusoid that does not depend on u: e = A sin(w t), A = 0.5 cm, T = 10 s. Its fundamental is A, so
 * Ku = 4 * 40 / (pi * 0.5) = 101.859164, phi = asin(0.1/0.5) = 0.201358 rad. The relay is +1 from
 * sin > 0.2 to sin < -0.2, exactly half a period, so the mean flow is the bias. FOPDT with
 * K = 2 * 9 / 95.64 = 0.188206 (from the bias), w = 0.628319 1/s: tau = sqrt((K Ku)^2 - 1)/w = 30.4692 s,
 * theta = (pi - phi - atan(w tau))/w = 2.26259 s, its phase -180 deg point Ku = 115.800, Tu = 8.7934 s. */
static void sine_run(relay_tune_t *t, double amplitude, double period, int steps)
{
    for (int i = 0; i < steps && relay_tune_phase(t) == RELAY_TUNE_RUNNING; i++) {
        const double y = 9.0 - amplitude * sin(2.0 * M_PI * (double)i * 0.01 / period);
        double u = 0.0;
        assert_int_equal(relay_tune_update(t, y, &u, NULL), RELAY_TUNE_OK);
    }
}

static void test_synthetic_sine_and_rules(void **state)
{
    (void)state;
    relay_tune_config_t c = base();
    c.bias_cm3s = 95.64;
    c.d_cm3s = 40.0;
    relay_tune_t *t = tuner(&c);
    sine_run(t, 0.5, 10.0, 100000);
    assert_int_equal(relay_tune_phase(t), RELAY_TUNE_DONE);
    const relay_tune_result_t *r = relay_tune_result(t);
    assert_double_near(r->tu_s, 10.0, 1e-9);
    assert_double_near(r->amplitude_cm, 0.5, 1e-9);
    assert_double_near(r->peak_cm, 0.5, 1e-4);
    assert_double_near(r->ku, 101.859164, 1e-5);
    assert_double_near(r->phi_rad, 0.201358, 1e-6);
    assert_double_near(r->bias_cm3s, 95.64, 1e-9);
    assert_true(r->fopdt_valid);
    assert_double_near(r->gain_k, 0.188206, 1e-6);
    assert_double_near(r->tau_s, 30.4692, 1e-3);
    assert_double_near(r->theta_s, 2.26259, 1e-4);
    assert_double_near(r->ku_180, 115.800, 1e-2);
    assert_double_near(r->tu_180_s, 8.7934, 1e-3);

    relay_tune_gains_t g;
    /* ZN: Kp = 0.6 Ku = 61.1155, Ki = Kp / (T/2) = 12.2231, Kd = Kp T / 8 = 76.3944 */
    assert_int_equal(relay_tune_gains(t, RELAY_TUNE_RULE_ZN, &g), RELAY_TUNE_OK);
    assert_double_near(g.kp, 61.1155, 1e-3);
    assert_double_near(g.ki, 12.2231, 1e-3);
    assert_double_near(g.kd, 76.3944, 1e-3);
    /* TL: Kp = Ku / 2.2 = 46.2996, Ki = Kp / (2.2 T) = 2.10453, Kd = Kp T / 6.3 = 73.4915 */
    assert_int_equal(relay_tune_gains(t, RELAY_TUNE_RULE_TL, &g), RELAY_TUNE_OK);
    assert_double_near(g.kp, 46.2996, 1e-3);
    assert_double_near(g.ki, 2.10453, 1e-4);
    assert_double_near(g.kd, 73.4915, 1e-3);
    /* SIMC, tau_c = theta: Kp = tau / (K 2 theta) = 35.7761, Ti = min(tau, 8 theta) = 18.1007 s */
    assert_int_equal(relay_tune_gains(t, RELAY_TUNE_RULE_SIMC, &g), RELAY_TUNE_OK);
    assert_double_near(g.kp, 35.7761, 1e-3);
    assert_double_near(g.ki, 1.97650, 1e-4);
    assert_double_near(g.kd, 0.0, 0.0);
    free(t);
}

/* The paper's figures: ZN from Ku = 142.9, Tu = 11.29 s gives Kp = 85.74, Ki = 15.19, Kd = 121.0 (Table II:
 * 83.5, 14.5, 120 with Kp = Ku/1.7). */
static void test_rules_on_paper_numbers(void **state)
{
    (void)state;
    relay_tune_gains_t g;
    assert_int_equal(relay_tune_rule_gains(RELAY_TUNE_RULE_ZN, 142.9, 11.29, 0, 0, 0, 0, &g), RELAY_TUNE_OK);
    assert_double_near(g.kp, 85.74, 1e-9);
    assert_double_near(g.ki, 85.74 / 5.645, 1e-9);
    assert_double_near(g.kd, 85.74 * 11.29 / 8.0, 1e-9);
    assert_int_equal(relay_tune_rule_gains(RELAY_TUNE_RULE_ZN, -1.0, 11.29, 0, 0, 0, 0, &g), RELAY_TUNE_ERR_RULE);
    assert_int_equal(relay_tune_rule_gains(RELAY_TUNE_RULE_SIMC, 1.0, 1.0, 0.2, 30.0, 0.0, 0.0, &g),
                     RELAY_TUNE_ERR_RULE);
    assert_int_equal(relay_tune_rule_gains((relay_tune_rule_t)7, 1.0, 1.0, 0, 0, 0, 0, &g), RELAY_TUNE_ERR_RULE);
    assert_string_equal(relay_tune_rule_name(RELAY_TUNE_RULE_SIMC), "simc");
}

/* A wrong initial bias: the level is centred on y0 by the relay, the duty cycle is not 1/2, and the mean
 * flow of a cycle is the flow that holds y0 (here the integrator's 50): after adaptation the result's
 * bias is 50 although the test started at 55. */
static void test_bias_adapts(void **state)
{
    (void)state;
    relay_tune_config_t c = base();
    c.bias_cm3s = 55.0;
    relay_tune_t *t = tuner(&c);
    integrator_t p;
    integrator_init(&p, 9.0, 50.0, 0.05, 100);
    run_integrator(t, &p, 100000);
    assert_int_equal(relay_tune_phase(t), RELAY_TUNE_DONE);
    const relay_tune_result_t *r = relay_tune_result(t);
    assert_double_near(r->bias_cm3s, 50.0, 0.05);
    assert_double_near(r->tu_s, 4.44, 0.03); /* the bias settles to +-0.05 cm^3/s: within 1 % */
    free(t);
}

/* No cycle: a level that never crosses y0 - eps after the first push. The test ends at the timeout with
 * the cause and the pump back at the bias. */
static void test_no_cycle_times_out(void **state)
{
    (void)state;
    relay_tune_config_t c = base();
    c.timeout_s = 5.0;
    relay_tune_t *t = tuner(&c);
    double u = 0.0;
    tank_error_t err;
    int i = 0;
    relay_tune_status_t st = RELAY_TUNE_OK;
    for (; i < 1000 && st == RELAY_TUNE_OK; i++) {
        st = relay_tune_update(t, 9.0, &u, &err);
        if (st == RELAY_TUNE_OK) {
            assert_double_near(u, 70.0, 0.0); /* bias + d all along */
        }
    }
    assert_int_equal(st, RELAY_TUNE_ERR_TIMEOUT);
    assert_int_equal(i, 501); /* samples at t = 0 .. 4.99 s run, the one at 5 s ends it */
    assert_non_null(strstr(err.message, "without a limit cycle"));
    assert_int_equal(relay_tune_phase(t), RELAY_TUNE_FAILED);
    assert_int_equal(relay_tune_result(t)->status, RELAY_TUNE_ERR_TIMEOUT);
    assert_double_near(u, 50.0, 0.0);
    relay_tune_gains_t g;
    assert_int_equal(relay_tune_gains(t, RELAY_TUNE_RULE_ZN, &g), RELAY_TUNE_ERR_NO_RESULT);
    free(t);
}

/* Cycles that never agree (periods 6 s and 9 s alternating) also time out, with the cycles counted. */
static void test_disagreeing_cycles_time_out(void **state)
{
    (void)state;
    relay_tune_config_t c = base();
    c.timeout_s = 60.0;
    relay_tune_t *t = tuner(&c);
    double phase = 0.0;
    relay_tune_status_t st = RELAY_TUNE_OK;
    for (int i = 0; i < 10000 && st == RELAY_TUNE_OK; i++) {
        const double period = sin(phase) >= 0.0 && fmod(phase, 4.0 * M_PI) < 2.0 * M_PI ? 6.0 : 9.0;
        phase += 2.0 * M_PI * 0.01 / period;
        double u = 0.0;
        st = relay_tune_update(t, 9.0 - 0.5 * sin(phase), &u, NULL);
    }
    assert_int_equal(st, RELAY_TUNE_ERR_TIMEOUT);
    assert_true(relay_tune_result(t)->cycles_seen >= 6);
    free(t);
}

/* The pump range limits d: bias 15 in 0..300 leaves d = 15 of the 20 asked for. */
static void test_pump_range_limits_amplitude(void **state)
{
    (void)state;
    relay_tune_config_t c = base();
    c.bias_cm3s = 15.0;
    relay_tune_t *t = tuner(&c);
    double u = 0.0;
    assert_int_equal(relay_tune_update(t, 9.0, &u, NULL), RELAY_TUNE_OK);
    assert_double_near(u, 30.0, 0.0);
    assert_int_equal(relay_tune_update(t, 9.2, &u, NULL), RELAY_TUNE_OK);
    assert_double_near(u, 0.0, 0.0);
    free(t);
}

/* The level amplitude is limited: with d = 40 the integrator above peaks at 0.1 + 2 * 1.01 = 2.12 cm, over
 * amplitude_max = 1 cm. The first full cycle scales d by 0.8 * 1 / 2.12 (-> 15.09 cm^3/s), the next one
 * is a transient (not measured), the cycles then agree at peak 0.1 + 0.7547 * 1.01 = 0.862 cm <= 1 cm. */
static void test_level_amplitude_limit(void **state)
{
    (void)state;
    relay_tune_config_t c = base();
    c.d_cm3s = 40.0;
    c.amplitude_max_cm = 1.0;
    c.adapt_bias = false;
    relay_tune_t *t = tuner(&c);
    integrator_t p;
    integrator_init(&p, 9.0, 50.0, 0.05, 100);
    run_integrator(t, &p, 100000);
    assert_int_equal(relay_tune_phase(t), RELAY_TUNE_DONE);
    const relay_tune_result_t *r = relay_tune_result(t);
    assert_double_near(r->d_cm3s, 40.0 * 0.8 / 2.12, 1e-9);
    assert_true(r->peak_cm <= 1.0);
    assert_double_near(r->peak_cm, 0.1 + r->d_cm3s * 0.05 * 1.01, 0.002);
    /* the amplitude_max is also held to half the room to a level limit: 1.5 cm below y0 -> 0.75 cm; d = 20
     * peaks at 1.11 cm (inside the band, over 0.75) and is scaled to 20 * 0.8 * 0.75 / 1.11 */
    c.level_min_cm = 7.5;
    c.d_cm3s = 20.0;
    relay_tune_t *t2 = tuner(&c);
    integrator_init(&p, 9.0, 50.0, 0.05, 100);
    run_integrator(t2, &p, 100000);
    assert_int_equal(relay_tune_phase(t2), RELAY_TUNE_DONE);
    assert_true(relay_tune_result(t2)->peak_cm <= 0.75);
    assert_double_near(relay_tune_result(t2)->d_cm3s, 20.0 * 0.8 * 0.75 / 1.11, 1e-9);
    free(t2);
    free(t);
}

/* A level outside the band ends the test at once. */
static void test_level_limit_ends_test(void **state)
{
    (void)state;
    relay_tune_config_t c = base();
    c.level_max_cm = 12.0;
    relay_tune_t *t = tuner(&c);
    double u = 0.0;
    tank_error_t err;
    assert_int_equal(relay_tune_update(t, 11.9, &u, &err), RELAY_TUNE_OK);
    assert_int_equal(relay_tune_update(t, 12.1, &u, &err), RELAY_TUNE_ERR_LEVEL_LIMIT);
    assert_non_null(strstr(err.message, "left the band"));
    assert_double_near(u, 50.0, 0.0);
    assert_int_equal(relay_tune_result(t)->status, RELAY_TUNE_ERR_LEVEL_LIMIT);
    free(t);
}

/* Stop: no result, pump at the bias; a NaN level holds the output without ending the test. */
static void test_stop_and_bad_input(void **state)
{
    (void)state;
    relay_tune_config_t c = base();
    relay_tune_t *t = tuner(&c);
    double u = 0.0;
    assert_int_equal(relay_tune_update(t, 9.0, &u, NULL), RELAY_TUNE_OK);
    assert_int_equal(relay_tune_update(t, (double)NAN, &u, NULL), RELAY_TUNE_ERR_INPUT);
    assert_double_near(u, 70.0, 0.0);
    assert_int_equal(relay_tune_phase(t), RELAY_TUNE_RUNNING);
    assert_int_equal(relay_tune_stop(t), RELAY_TUNE_OK);
    assert_int_equal(relay_tune_phase(t), RELAY_TUNE_FAILED);
    assert_int_equal(relay_tune_result(t)->status, RELAY_TUNE_ERR_STOPPED);
    assert_int_equal(relay_tune_update(t, 9.0, &u, NULL), RELAY_TUNE_OK);
    assert_double_near(u, 50.0, 0.0);
    free(t);
}

static void expect_refused(relay_tune_config_t c, relay_tune_status_t want, const char *words)
{
    relay_tune_t *t = calloc(1, sizeof *t);
    assert_non_null(t);
    tank_error_t err;
    assert_int_equal(relay_tune_init(t, &c, &err), want);
    if (strstr(err.message, words) == NULL) {
        fail_msg("message '%s' lacks '%s'", err.message, words);
    }
    assert_non_null(relay_tune_strerror(want));
    free(t);
}

static void test_bad_config(void **state)
{
    (void)state;
    relay_tune_config_t c = base();
    c.dt_s = 0.0;
    expect_refused(c, RELAY_TUNE_ERR_DT, "dt_s");
    c = base();
    c.d_cm3s = -1.0;
    expect_refused(c, RELAY_TUNE_ERR_AMPLITUDE, "d = -1");
    c = base();
    c.bias_cm3s = 300.0;
    expect_refused(c, RELAY_TUNE_ERR_BIAS, "strictly inside the pump range");
    c = base();
    c.y0_cm = 29.0;
    expect_refused(c, RELAY_TUNE_ERR_LEVELS, "level band");
    c = base();
    c.hysteresis_cm = 0.8;
    c.level_min_cm = 8.0; /* room 1 cm below: amplitude at most 0.5 cm */
    expect_refused(c, RELAY_TUNE_ERR_HYSTERESIS, "below the allowed amplitude 0.5");
    c = base();
    c.cycles = 1;
    expect_refused(c, RELAY_TUNE_ERR_CYCLES, "2 .. 20");
    c = base();
    c.tolerance = 0.0;
    expect_refused(c, RELAY_TUNE_ERR_TOLERANCE, "tolerance");
    c = base();
    c.gain_from_bias = false;
    c.process_gain = (double)NAN;
    expect_refused(c, RELAY_TUNE_ERR_GAIN, "process_gain");
    assert_int_equal(relay_tune_init(NULL, &c, NULL), RELAY_TUNE_ERR_NULL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_integrator_with_dead_time),
        cmocka_unit_test(test_synthetic_sine_and_rules),
        cmocka_unit_test(test_rules_on_paper_numbers),
        cmocka_unit_test(test_bias_adapts),
        cmocka_unit_test(test_no_cycle_times_out),
        cmocka_unit_test(test_disagreeing_cycles_time_out),
        cmocka_unit_test(test_pump_range_limits_amplitude),
        cmocka_unit_test(test_level_amplitude_limit),
        cmocka_unit_test(test_level_limit_ends_test),
        cmocka_unit_test(test_stop_and_bad_input),
        cmocka_unit_test(test_bad_config),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
