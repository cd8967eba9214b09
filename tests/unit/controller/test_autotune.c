/* Relay autotuning and manual mode at controller level: the real controller_t (configured through the
 * "section.key=value" path of --set) closes the loop in lockstep with the real plant model (tank_model,
 * CVODE) on a fake bus, as tank-plant does over CAN:
 *
 *     period k: the controller reads H2(t_k), sends u(k); the plant integrates [t_k, t_k+1] with u(k) (ZOH)
 *
 * so there is no computation delay beyond the sample: the relay switches at the first sample after a
 * crossing (h/2 later on average, h = 10 ms). The sensors have no delay and no noise here.
 *
 * The prediction: the describing function of a relay with hysteresis eps and amplitude d,
 * N(a) = 4d/(pi a) (sqrt(1 - (eps/a)^2) - j eps/a), against the plant linearised at the operating point
 * with the pump lag, G(jw) exp(-jw h/2): the oscillation is where G(jw) exp(-jw h/2) = -1/N(a), i.e.
 * phase = -pi + asin(eps/a) with a = 4 d |G| / pi; Ku = 1/|G|, Tu = 2 pi/w. Nonlinear plant: G = C (jwI -
 * A)^-1 B from the analytic linearisation A (tank_linearize, through loop_design.h) at the steady state,
 * B = (0, 0, 1/Tc), C = (0, 1, 0). Paper plant (linear.num = 0.1251): G = num / (den2 s^2 + den1 s + den0) /
 * (Tc s + 1). Measured and predicted must agree within 5 %. */
#include "loop_design.h"
#include "rig_loop.h"

#include "../test_util.h"

#include <complex.h>
#include <stdlib.h>
#include <string.h>

#ifndef TEST_FIS_PATH
#error "TEST_FIS_PATH must name controller/fis/fuzzy_pid.fis"
#endif

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define PERIOD_S RIG_LOOP_PERIOD_S
#define AGREE 0.05 /* measured vs predicted Ku and Tu */
/* With eps/a = 0.025 the describing function itself is off by more (measured: Ku -5.4 %, Tu +2.8 %): the
 * harmonics of the square wave move the switching instants, and near phase -180 deg that shifts the
 * cycle more than with a larger hysteresis. */
#define AGREE_SMALL_EPS 0.06

/* Plant at rest at H2 = h2_cm (nonlinear, or the paper plant with the consistent numerator around its
 * default operating point), controller with the settings given. */
static rig_loop_t *loop_new(bool paper, double h2_cm, const char *const *sets)
{
    const rig_loop_config_t rig = {.kind = paper ? RIG_LOOP_LINEAR : RIG_LOOP_NONLINEAR,
                                   .lin_num_cm_s_cm3 = 0.1251,
                                   .lin_op = RIG_LOOP_OP_DEFAULT,
                                   .fis_path = TEST_FIS_PATH};
    return rig_loop_new(&rig, h2_cm, sets);
}

/* ---- the prediction ---- */

/* G(jw) of the linearised plant, Qc -> H2, with the extra delay delay_s. */
static double complex plant_response(rig_loop_t *l, bool paper, double w, double delay_s)
{
    const double complex s = CMPLX(0.0, w);
    double complex g;
    if (paper) {
        const tank_model_linear_config_t *c = &l->plant_cfg.linear;
        g = c->num_cm_s_cm3 / (c->den2_s2 * s * s + c->den1_s * s + c->den0) / (l->plant_cfg.tc_s * s + 1.0);
    } else {
        loop_design_plant_t p;
        assert_int_equal(loop_design_linearise(l->plant_cfg.h2_init_cm, l->plant_cfg.tc_s, &p), 0);
        g = loop_design_plant_freq(&p, w);
    }
    return g * cexp(CMPLX(0.0, -w * delay_s));
}

typedef struct {
    double ku, tu_s, a_cm;   /* the relay's oscillation */
    double ku_180, tu_180_s; /* P-only ultimate point of the same linear loop */
} prediction_t;

/* Phase of G unwrapped from 0 at low frequency: the plant is 3 lags (and a delay), so the phase falls
 * monotonically; it is followed from w_lo in small steps. */
static double phase_at(rig_loop_t *l, bool paper, double w, double delay_s)
{
    const int n = 400;
    double ph = 0.0;
    double complex prev = plant_response(l, paper, 1e-4, delay_s);
    for (int i = 1; i <= n; i++) {
        const double wi = 1e-4 * pow(w / 1e-4, (double)i / n);
        const double complex g = plant_response(l, paper, wi, delay_s);
        ph += carg(g / prev);
        prev = g;
    }
    return ph + carg(plant_response(l, paper, 1e-4, delay_s));
}

static prediction_t predict(rig_loop_t *l, bool paper, double d, double eps, double delay_s)
{
    prediction_t p = {0};
    /* Oscillation: f(w) = phase(w) + pi - asin(eps / a(w)), a = 4 d |G| / pi; f > 0 at low w. */
    double lo = 0.01;
    double hi = 10.0;
    for (int it = 0; it < 60; it++) {
        const double w = sqrt(lo * hi);
        const double a = 4.0 * d * cabs(plant_response(l, paper, w, delay_s)) / M_PI;
        const double f = eps >= a ? -1.0 : phase_at(l, paper, w, delay_s) + M_PI - asin(eps / a);
        if (f > 0.0) {
            lo = w;
        } else {
            hi = w;
        }
    }
    double w = sqrt(lo * hi);
    p.ku = 1.0 / cabs(plant_response(l, paper, w, delay_s));
    p.tu_s = 2.0 * M_PI / w;
    p.a_cm = 4.0 * d / (M_PI * p.ku);
    lo = 0.01;
    hi = 10.0;
    for (int it = 0; it < 60; it++) {
        w = sqrt(lo * hi);
        if (phase_at(l, paper, w, delay_s) + M_PI > 0.0) {
            lo = w;
        } else {
            hi = w;
        }
    }
    w = sqrt(lo * hi);
    p.ku_180 = 1.0 / cabs(plant_response(l, paper, w, delay_s));
    p.tu_180_s = 2.0 * M_PI / w;
    return p;
}

/* Runs the autotune mode from rest at h2_cm and returns the finished test. */
static const relay_tune_result_t *run_autotune(rig_loop_t *l)
{
    rig_loop_start(l);
    assert_int_equal(controller_telemetry(&l->ctrl)->mode, CONTROLLER_MODE_AUTOTUNE);
    for (int i = 0; i < 200000 && controller_telemetry(&l->ctrl)->tune_ends == 0; i++) {
        (void)rig_loop_period(l);
        assert_int_equal(l->bus.state, SUPERVISOR_RUN);
    }
    if (relay_tune_phase(controller_autotune(&l->ctrl)) != RELAY_TUNE_DONE) {
        fail_msg("autotune did not finish: %s", controller_autotune_why(&l->ctrl));
    }
    return relay_tune_result(controller_autotune(&l->ctrl));
}

static void check_against_prediction(bool paper, double h2_cm, const char *const *sets, double agree)
{
    rig_loop_t *l = loop_new(paper, h2_cm, sets);
    const relay_tune_result_t *r = run_autotune(l);
    const prediction_t p = predict(l, paper, r->d_cm3s, r->hysteresis_cm, PERIOD_S / 2.0);
    relay_tune_gains_t zn;
    assert_int_equal(relay_tune_gains(controller_autotune(&l->ctrl), RELAY_TUNE_RULE_ZN, &zn), RELAY_TUNE_OK);
    print_message(
        "%s H2 = %.0f cm, d = %.4g cm^3/s, eps = %.3g cm (eps/a = %.3f): relay Ku %.2f (predicted "
        "%.2f, %+.2f %%), Tu %.3f s (%.3f, %+.2f %%), a %.4f cm (peak %.4f; predicted %.4f); "
        "bias %.3f cm^3/s; P-only ultimate of the linear loop Ku %.2f, Tu %.3f s; FOPDT K %.4f tau "
        "%.2f s theta %.2f s -> its ultimate Ku %.2f Tu %.3f s; ZN Kp %.2f Ki %.2f Kd %.1f; %.0f s\n",
        paper ? "paper plant (num 0.1251)," : "nonlinear rig,", h2_cm, r->d_cm3s, r->hysteresis_cm,
        r->hysteresis_cm / r->amplitude_cm, r->ku, p.ku, 100.0 * (r->ku / p.ku - 1.0), r->tu_s, p.tu_s,
        100.0 * (r->tu_s / p.tu_s - 1.0), r->amplitude_cm, r->peak_cm, p.a_cm, r->bias_cm3s, p.ku_180,
        p.tu_180_s, r->gain_k, r->tau_s, r->theta_s, r->ku_180, r->tu_180_s, zn.kp, zn.ki, zn.kd,
        r->duration_s);
    if (!(fabs(r->ku / p.ku - 1.0) <= agree && fabs(r->tu_s / p.tu_s - 1.0) <= agree)) {
        fail_msg("H2 = %.1f: Ku %.3f / Tu %.3f s measured, %.3f / %.3f s predicted: more than %.0f %% apart",
                 h2_cm, r->ku, r->tu_s, p.ku, p.tu_s, 100.0 * agree);
    }
    /* hand-over: manual at the bias, which holds the level */
    assert_int_equal(controller_telemetry(&l->ctrl)->mode, CONTROLLER_MODE_MANUAL);
    assert_double_near(controller_telemetry(&l->ctrl)->q_cmd_cm3s, r->bias_cm3s, 1e-9);
    rig_loop_free(l);
}

static const char *const tune_sets[] = {"control.mode=autotune", NULL};

static void test_rig_h2_9(void **state)
{
    (void)state;
    check_against_prediction(false, 9.0, tune_sets, AGREE);
}

static void test_rig_h2_5(void **state)
{
    (void)state;
    check_against_prediction(false, 5.0, tune_sets, AGREE);
}

static void test_rig_h2_15(void **state)
{
    (void)state;
    check_against_prediction(false, 15.0, tune_sets, AGREE);
}

/* The paper's design plant with the consistent numerator: K = num/den0 is given (its gain is not the
 * square-root law's). */
static const char *const paper_sets[] = {"control.mode=autotune", "autotune.gain=given",
                                         "autotune.process_gain=0.191592", NULL};

static void test_paper_plant(void **state)
{
    (void)state;
    check_against_prediction(true, 9.0, paper_sets, AGREE);
}

/* The same plant with a hysteresis of 0.01 cm (eps/a = 0.018; the in-process sensors have no noise): the
 * relay point is near the P-only ultimate point, which is what the paper's Ku = 142.9, Tu = 11.29 s are. */
static const char *const paper_small_eps_sets[] = {"control.mode=autotune", "autotune.gain=given",
                                                   "autotune.process_gain=0.191592",
                                                   "autotune.hysteresis=0.01", NULL};

static void test_paper_plant_small_hysteresis(void **state)
{
    (void)state;
    check_against_prediction(true, 9.0, paper_small_eps_sets, AGREE_SMALL_EPS);
}

/* after = pid: the PID takes over with the ZN gains, bumpless from the bias, and holds the setpoint. */
static void test_hand_over_to_pid(void **state)
{
    (void)state;
    static const char *const sets[] = {"control.mode=autotune", "autotune.after=pid", "autotune.rule=zn",
                                       NULL};
    rig_loop_t *l = loop_new(false, 9.0, sets);
    const relay_tune_result_t *r = run_autotune(l);
    relay_tune_gains_t zn;
    assert_int_equal(relay_tune_gains(controller_autotune(&l->ctrl), RELAY_TUNE_RULE_ZN, &zn), RELAY_TUNE_OK);
    const controller_telemetry_t *t = controller_telemetry(&l->ctrl);
    assert_int_equal(t->mode, CONTROLLER_MODE_AUTO);
    assert_int_equal(t->algorithm, CONTROLLER_ALGORITHM_PID);
    assert_double_near(t->q_cmd_cm3s, r->bias_cm3s, 1e-9);
    double h2 = 0.0;
    for (int i = 0; i < 6000; i++) {
        h2 = rig_loop_period(l).h2_cm;
    }
    assert_double_near(pid_get_gains(&l->ctrl.pid).kp, zn.kp, 1e-12);
    assert_double_near(h2, 9.0, 0.05);
    rig_loop_free(l);
}

/* Manual mode: open loop at manual.q; a step of manual.q moves the level to the new steady state; the
 * switch back to auto is bumpless (the first PID output is the last manual flow). */
static void test_manual_mode_bump(void **state)
{
    (void)state;
    static const char *const sets[] = {"control.mode=manual", "manual.q=95.64", NULL};
    rig_loop_t *l = loop_new(false, 9.0, sets);
    rig_loop_start(l);
    for (int i = 0; i < 100; i++) {
        (void)rig_loop_period(l);
        assert_double_near(controller_telemetry(&l->ctrl)->q_cmd_cm3s, 95.64, 0.0);
    }
    tank_error_t err;
    controller_report_t done;
    assert_int_equal(controller_request_manual_flow(&l->ctrl, 105.0, &done, &err), CONTROLLER_OK);
    assert_int_equal(controller_request_manual_flow(&l->ctrl, 400.0, &done, &err), CONTROLLER_ERR_MANUAL_Q);
    assert_non_null(strstr(err.message, "allowed 0 .. 300"));
    double h2 = 0.0;
    for (int i = 0; i < 40000; i++) {
        h2 = rig_loop_period(l).h2_cm;
    }
    /* open loop: sqrt(H2) = Qp / (a2 + a1 sqrt(1 + (a2/a3)^2)) = 105 / 31.8805 -> H2 = 10.848 cm */
    assert_double_near(h2, pow(105.0 / (14.3 + 14.3 * sqrt(1.0 + (14.3 / 20.0) * (14.3 / 20.0))), 2.0), 0.01);
    assert_int_equal(controller_request_mode(&l->ctrl, CONTROLLER_MODE_AUTO, &done, &err), CONTROLLER_OK);
    (void)rig_loop_period(l);
    /* PID at rest after the switch: r = 9, y = 10.85 -> P pulls the flow down, but from 105 (I was set so
     * that P + I + D = 105 at the switch, with no D kick) */
    const double u1 = controller_telemetry(&l->ctrl)->q_cmd_cm3s;
    assert_double_near(u1, 105.0, 1.0);
    assert_int_equal(controller_request_mode(&l->ctrl, 7, &done, &err), CONTROLLER_ERR_MODE);
    rig_loop_free(l);
}

/* The supervisor acts during a test: an interlock (the high-high level) or SAFE ends it without a result
 * and the pump is off as always. Here the high-high limit sits just above the relay's peak. */
static void test_interlock_ends_test(void **state)
{
    (void)state;
    static const char *const sets[] = {"control.mode=autotune", "supervisor.high_high=13.8",
                                       "supervisor.hh_hysteresis=0.1", "setpoint.h1_max=13.65", NULL};
    rig_loop_t *l = loop_new(false, 9.0, sets);
    rig_loop_start(l);
    bool off = false;
    for (int i = 0; i < 20000 && controller_telemetry(&l->ctrl)->tune_ends == 0; i++) {
        (void)rig_loop_period(l);
        off = off || !l->bus.enable;
    }
    assert_true(off);
    assert_int_equal(relay_tune_phase(controller_autotune(&l->ctrl)), RELAY_TUNE_FAILED);
    assert_non_null(strstr(controller_autotune_why(&l->ctrl), "interlock"));
    assert_int_equal(controller_telemetry(&l->ctrl)->mode, CONTROLLER_MODE_MANUAL);
    rig_loop_free(l);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_rig_h2_9),
        cmocka_unit_test(test_rig_h2_5),
        cmocka_unit_test(test_rig_h2_15),
        cmocka_unit_test(test_paper_plant),
        cmocka_unit_test(test_paper_plant_small_hysteresis),
        cmocka_unit_test(test_hand_over_to_pid),
        cmocka_unit_test(test_manual_mode_bump),
        cmocka_unit_test(test_interlock_ends_test),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
