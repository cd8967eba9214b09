/* Setpoint weight b < 1 at controller level: the real controller_t (configured through the same
 * "section.key=value" path as `tank-controller --set` and the [controller] set table of `hil run`) closes
 * the loop with the real nonlinear plant (tank_model, CVODE), in lockstep on a fake bus.
 *
 * With b < 1 the P term does not vanish at zero error (P = Kp e + Kp (b - 1) r), so the integral must carry
 * Kp (1 - b) r on top of the pump flow. An integral limited to the output range (0..300 cm^3/s) cannot,
 * and H2 settles short of the setpoint (issue 10, section 1). These tests fail on that and check that the
 * fix keeps the integral from winding up: disturbance recovery through saturation is as fast as with
 * b = 1, and b < 1 never overshoots more than b = 1. */
#include "rig_loop.h"

#include "../test_util.h"

#include <stdlib.h>
#include <string.h>

#ifndef TEST_FIS_PATH
#error "TEST_FIS_PATH must name controller/fis/fuzzy_pid.fis"
#endif

#define PERIOD_S RIG_LOOP_PERIOD_S

/* Steady-state band: max |r - H2| over the last STEADY_WINDOW_S of a run (noise-free plant, so only the
 * integrator's convergence is left; the defect leaves 1 to 10 cm). */
#define STEADY_BAND_CM 0.005
#define STEADY_WINDOW_S 20.0
/* Allowed extra overshoot of b < 1 over b = 1 on the same step, percentage points of the step. */
#define OVERSHOOT_MARGIN_PCT 1.0
/* Allowed extra recovery time of b < 1 over b = 1 after the saturating disturbance. */
#define RECOVERY_MARGIN_S 0.2

/* A loop at rest at H2 = h2_cm (nonlinear plant at its steady state, controller configured with pid.b = b
 * and that setpoint), run until the supervisor is in RUN. */
static rig_loop_t *loop_new(double b, double h2_cm)
{
    static const rig_loop_config_t rig = {.kind = RIG_LOOP_NONLINEAR, .fis_path = TEST_FIS_PATH};
    char kv[64];
    (void)snprintf(kv, sizeof kv, "pid.b=%.17g", b);
    /* The saturating disturbance below (120 cm^3/s into tank 2) is far beyond the plausibility allowance
     * (plausibility.disturbance2, 30 cm^3/s) and trips MODEL_RESIDUAL, as it should; this file is about the
     * PID's windup, so the residual check is off here. */
    const char *const sets[] = {kv, "plausibility.residual=false", "plausibility.disturbance2=130", NULL};
    rig_loop_t *l = rig_loop_new(&rig, h2_cm, sets);
    rig_loop_start(l);
    return l;
}

typedef struct {
    double sse_cm;        /* max |r - H2| over the last STEADY_WINDOW_S */
    double overshoot_pct; /* beyond the new setpoint, in the step's direction, % of the step */
    double settle_s;      /* last time |r - H2| > 2 % of the step, from the step */
    double q_sat_s;       /* time the pump command sat on a limit (0 or q_max) */
    bool left_run;        /* the supervisor left RUN (interlock trip or fault) */
} step_result_t;

/* b, H2 from -> to: 10 s at rest, the setpoint step (controller_request_setpoint, as a CAN/LCM command
 * takes), then run_s seconds. */
static step_result_t run_step(double b, double from_cm, double to_cm, double run_s)
{
    rig_loop_t *l = loop_new(b, from_cm);
    for (int i = 0; i < 1000; i++) {
        (void)rig_loop_period(l);
    }
    tank_error_t why;
    if (controller_request_setpoint(&l->ctrl, to_cm, NULL, &why) != CONTROLLER_OK) {
        fail_msg("setpoint %.3g: %s", to_cm, why.message);
    }
    const double step = to_cm - from_cm;
    const double dir = step > 0.0 ? 1.0 : -1.0;
    const int n = (int)lround(run_s / PERIOD_S);
    const int window = (int)lround(STEADY_WINDOW_S / PERIOD_S);
    step_result_t res = {0};
    double peak = 0.0;
    for (int i = 1; i <= n; i++) {
        const double h2 = rig_loop_period(l).h2_cm;
        const double e = to_cm - h2;
        peak = fmax(peak, -dir * e);
        if (fabs(e) > 0.02 * fabs(step)) {
            res.settle_s = i * PERIOD_S;
        }
        if (i > n - window) {
            res.sse_cm = fmax(res.sse_cm, fabs(e));
        }
        const double q = controller_telemetry(&l->ctrl)->q_cmd_cm3s;
        if (q <= 0.0 || q >= l->cfg.pump.q_max_cm3s) {
            res.q_sat_s += PERIOD_S;
        }
        if (l->bus.state != SUPERVISOR_RUN) {
            res.left_run = true;
        }
    }
    res.overshoot_pct = 100.0 * peak / fabs(step);
    rig_loop_free(l);
    return res;
}

static const struct {
    double from, to;
} steps[] = {{9.0, 12.0}, {12.0, 9.0}, {5.0, 15.0}, {15.0, 5.0}};
#define N_STEPS (sizeof steps / sizeof steps[0])
#define STEP_RUN_S 240.0

static step_result_t reference[N_STEPS]; /* b = 1, filled by the first test */
static bool have_reference;

static void fill_reference(void)
{
    if (have_reference) {
        return;
    }
    for (size_t k = 0; k < N_STEPS; k++) {
        reference[k] = run_step(1.0, steps[k].from, steps[k].to, STEP_RUN_S);
    }
    have_reference = true;
}

/* Every step for one b: zero steady-state error, the supervisor stays in RUN, and no more overshoot than
 * b = 1 (setpoint weighting exists to reduce it; a wound-up integral would add to it). */
/* is_reference: b is 1, whose runs fill_reference() has made already. */
static void check_b(double b, bool is_reference)
{
    fill_reference();
    for (size_t k = 0; k < N_STEPS; k++) {
        const step_result_t r =
            is_reference ? reference[k] : run_step(b, steps[k].from, steps[k].to, STEP_RUN_S);
        print_message("b = %.2f, %4.1f -> %4.1f cm: steady-state error %.2e cm, overshoot %.2f %% (b = 1: "
                      "%.2f %%), settling 2 %% %.1f s, pump saturated %.1f s\n",
                      b, steps[k].from, steps[k].to, r.sse_cm, r.overshoot_pct, reference[k].overshoot_pct,
                      r.settle_s, r.q_sat_s);
        assert_false(r.left_run);
        if (!(r.sse_cm <= STEADY_BAND_CM)) {
            fail_msg("b = %.2f, %.1f -> %.1f cm: H2 is %.3g cm off the setpoint after %.0f s (band %.3g cm)",
                     b, steps[k].from, steps[k].to, r.sse_cm, STEP_RUN_S, STEADY_BAND_CM);
        }
        if (!(r.overshoot_pct <= reference[k].overshoot_pct + OVERSHOOT_MARGIN_PCT)) {
            fail_msg("b = %.2f, %.1f -> %.1f cm: overshoot %.2f %% > b = 1's %.2f %% + %.1f", b,
                     steps[k].from, steps[k].to, r.overshoot_pct, reference[k].overshoot_pct,
                     OVERSHOOT_MARGIN_PCT);
        }
    }
}

static void test_b_1_reference(void **state)
{
    (void)state;
    check_b(1.0, true);
}

static void test_b_0_85(void **state)
{
    (void)state;
    check_b(0.85, false);
}

static void test_b_0_5(void **state)
{
    (void)state;
    check_b(0.5, false);
}

static void test_b_0(void **state)
{
    (void)state;
    check_b(0.0, false);
}

typedef struct {
    double recovery_s; /* from the disturbance's end until |e| stays <= 0.05 cm */
    double q_zero_s;   /* time the pump command sat at 0 during the disturbance */
    double undershoot_cm;
} recovery_t;

/* Integral windup through saturation: at H2 = 9 cm, an inflow of 120 cm^3/s into tank 2 for 40 s (more
 * than tank 2 drains at 9 cm even with the pump off: the command sits at 0 and the integral is driven
 * down), then the inflow stops. A controller whose integral wound down further than the output range
 * needs recovers late. */
static recovery_t run_saturating_disturbance(double b)
{
    rig_loop_t *l = loop_new(b, 9.0);
    for (int i = 0; i < 1000; i++) {
        (void)rig_loop_period(l);
    }
    recovery_t res = {0};
    l->qd2_cm3s = 120.0;
    for (int i = 0; i < 4000; i++) {
        (void)rig_loop_period(l);
        if (controller_telemetry(&l->ctrl)->q_cmd_cm3s <= 0.0) {
            res.q_zero_s += PERIOD_S;
        }
    }
    l->qd2_cm3s = 0.0;
    for (int i = 1; i <= 20000; i++) {
        const double e = 9.0 - rig_loop_period(l).h2_cm;
        res.undershoot_cm = fmax(res.undershoot_cm, e);
        if (fabs(e) > 0.05) {
            res.recovery_s = i * PERIOD_S;
        }
    }
    assert_int_equal(l->bus.state, SUPERVISOR_RUN);
    rig_loop_free(l);
    return res;
}

static void test_recovery_from_saturation(void **state)
{
    (void)state;
    const recovery_t ref = run_saturating_disturbance(1.0);
    print_message("b = 1.00: pump at 0 for %.1f s of the 40 s inflow, recovery %.2f s, undershoot %.3f cm\n",
                  ref.q_zero_s, ref.recovery_s, ref.undershoot_cm);
    /* The scenario must really saturate, or it tests nothing. */
    assert_true(ref.q_zero_s > 30.0);
    const double bs[] = {0.0, 0.5, 0.85};
    for (size_t k = 0; k < sizeof bs / sizeof bs[0]; k++) {
        const recovery_t r = run_saturating_disturbance(bs[k]);
        print_message("b = %.2f: pump at 0 for %.1f s, recovery %.2f s, undershoot %.3f cm\n", bs[k],
                      r.q_zero_s, r.recovery_s, r.undershoot_cm);
        if (!(r.recovery_s <= ref.recovery_s + RECOVERY_MARGIN_S)) {
            fail_msg("b = %.2f: recovery %.2f s, b = 1 takes %.2f s (margin %.1f s)", bs[k], r.recovery_s,
                     ref.recovery_s, RECOVERY_MARGIN_S);
        }
        assert_double_near(r.undershoot_cm, ref.undershoot_cm, 0.02);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_b_1_reference),
        cmocka_unit_test(test_b_0_85),
        cmocka_unit_test(test_b_0_5),
        cmocka_unit_test(test_b_0),
        cmocka_unit_test(test_recovery_from_saturation),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
