/* Setpoint weight b < 1 at controller level: the real controller_t (configured through the same
 * "section.key=value" path as `tank-controller --set` and the [controller] set table of `hil run`) closes
 * the loop with the real nonlinear plant (tank_model, CVODE), in lockstep on a fake bus.
 *
 * With b < 1 the P term does not vanish at zero error (P = Kp e + Kp (b - 1) r), so the integral must carry
 * Kp (1 - b) r on top of the pump flow. An integral limited to the output range (0..300 cm^3/s) cannot,
 * and H2 settles short of the setpoint (issue 10, section 1). These tests fail on that and check that the
 * fix keeps the integral from winding up: disturbance recovery through saturation is as fast as with
 * b = 1, and b < 1 never overshoots more than b = 1. */
#include "controller.h"
#include "fis.h"
#include "tank_analysis.h"
#include "tank_model.h"

#include "../test_util.h"

#include <stdlib.h>
#include <string.h>

#ifndef TEST_FIS_PATH
#error "TEST_FIS_PATH must name controller/fis/fuzzy_pid.fis"
#endif

#define PERIOD_US 10000u
#define PERIOD_S 0.01

/* Steady-state band: max |r - H2| over the last STEADY_WINDOW_S of a run (noise-free plant, so only the
 * integrator's convergence is left; the defect leaves 1 to 10 cm). */
#define STEADY_BAND_CM 0.005
#define STEADY_WINDOW_S 20.0
/* Allowed extra overshoot of b < 1 over b = 1 on the same step, percentage points of the step. */
#define OVERSHOOT_MARGIN_PCT 1.0
/* Allowed extra recovery time of b < 1 over b = 1 after the saturating disturbance. */
#define RECOVERY_MARGIN_S 0.2

typedef struct {
    double flow;
    bool enable;
    uint8_t sync_counter;
    uint8_t state;
} bus_record_t;

static controller_status_t rec_pump_cmd(void *user, double flow, bool enable, bool safe_mode)
{
    bus_record_t *b = user;
    (void)safe_mode;
    b->flow = flow;
    b->enable = enable;
    return CONTROLLER_OK;
}

static controller_status_t rec_sync(void *user, uint8_t counter)
{
    bus_record_t *b = user;
    b->sync_counter = counter;
    return CONTROLLER_OK;
}

static controller_status_t rec_status(void *user, uint8_t state, uint8_t algorithm, double setpoint,
                                      uint32_t faults)
{
    bus_record_t *b = user;
    (void)algorithm;
    (void)setpoint;
    (void)faults;
    b->state = state;
    return CONTROLLER_OK;
}

static controller_status_t rec_emcy(void *user, uint16_t code, uint8_t severity, uint32_t info)
{
    (void)user;
    (void)code;
    (void)severity;
    (void)info;
    return CONTROLLER_OK;
}

static controller_status_t rec_heartbeat(void *user, uint8_t nmt, bool fault)
{
    (void)user;
    (void)nmt;
    (void)fault;
    return CONTROLLER_OK;
}

typedef struct {
    controller_config_t cfg;
    fuzzy_config_t fis;
    controller_t ctrl;
    bus_record_t bus;
    tank_model_t plant; /* must not move after tank_model_init: the loop lives on the heap */
    bool plant_up;
    uint64_t now_us;
    double qd2_cm3s; /* disturbance into tank 2 */
} loop_t;

static void set_key(loop_t *l, const char *assignment)
{
    tank_error_t err;
    if (tank_config_set(controller_config_schema(), &l->cfg, assignment, &err) != TANK_CONFIG_OK) {
        fail_msg("--set %s: %s", assignment, err.message);
    }
}

/* A loop at rest at H2 = h2_cm (plant at its steady state, controller configured with pid.b = b and that
 * setpoint), run until the supervisor is in RUN. */
static loop_t *loop_new(double b, double h2_cm)
{
    loop_t *l = calloc(1, sizeof *l);
    assert_non_null(l);
    tank_error_t err;
    assert_int_equal(controller_config_defaults(&l->cfg, &err), TANK_CONFIG_OK);
    char kv[64];
    (void)snprintf(kv, sizeof kv, "pid.b=%.17g", b);
    set_key(l, kv);
    (void)snprintf(kv, sizeof kv, "setpoint.h2=%.17g", h2_cm);
    set_key(l, kv);
    tank_error_t fe;
    assert_int_equal(fis_load_file(TEST_FIS_PATH, &l->fis, &fe), FIS_OK);

    tank_model_config_t pc;
    tank_model_default_config(&pc);
    double h1 = 0.0;
    double qp = 0.0;
    assert_int_equal(tank_analysis_steady_state(&pc, h2_cm, &h1, &qp), TANK_MODEL_OK);
    pc.h1_init_cm = h1;
    pc.h2_init_cm = h2_cm;
    pc.qp_init_cm3s = qp;
    if (tank_model_init(&l->plant, &pc, &err) != TANK_MODEL_OK) {
        fail_msg("tank_model_init: %s", err.message);
    }
    l->plant_up = true;

    const controller_bus_t bus = {.send_pump_cmd = rec_pump_cmd,
                                  .send_sync = rec_sync,
                                  .send_status = rec_status,
                                  .send_emcy = rec_emcy,
                                  .send_heartbeat = rec_heartbeat,
                                  .user = &l->bus};
    tank_error_t why;
    if (controller_init(&l->ctrl, &l->cfg, &l->fis, &bus, &why) != CONTROLLER_OK) {
        fail_msg("controller_init: %s", why.message);
    }
    return l;
}

static void loop_free(loop_t *l)
{
    if (l != NULL && l->plant_up) {
        tank_model_destroy(&l->plant);
    }
    free(l);
}

static void nodes_report(loop_t *l)
{
    tank_model_state_t st;
    assert_int_equal(tank_model_state(&l->plant, &st), TANK_MODEL_OK);
    if (l->now_us % 100000u == 0) {
        controller_on_heartbeat(&l->ctrl, SUPERVISOR_NODE_PUMP, 5, false, l->now_us);
        controller_on_heartbeat(&l->ctrl, SUPERVISOR_NODE_LEVEL1, 5, false, l->now_us);
        controller_on_heartbeat(&l->ctrl, SUPERVISOR_NODE_LEVEL2, 5, false, l->now_us);
    }
    controller_on_level(&l->ctrl, 1, st.h1_cm, 0, E2E_OK, l->now_us);
    controller_on_level(&l->ctrl, 2, st.h2_cm, 0, E2E_OK, l->now_us);
    controller_on_pump_fb(&l->ctrl, st.qp_cm3s, 1, 0, l->bus.sync_counter, E2E_OK, l->now_us);
}

/* One lockstep period: the controller steps, the plant advances 10 ms with the command just sent and the
 * nodes answer. Returns H2 after the period. */
static double loop_period(loop_t *l)
{
    assert_int_equal(controller_step(&l->ctrl, l->now_us), CONTROLLER_OK);
    const double u = l->bus.enable ? l->bus.flow : 0.0;
    tank_error_t err;
    if (tank_model_set_inputs(&l->plant, u, 0.0, l->qd2_cm3s, &err) != TANK_MODEL_OK ||
        tank_model_advance(&l->plant, PERIOD_S, &err) != TANK_MODEL_OK) {
        fail_msg("plant: %s", err.message);
    }
    l->now_us += PERIOD_US;
    nodes_report(l);
    tank_model_state_t st;
    assert_int_equal(tank_model_state(&l->plant, &st), TANK_MODEL_OK);
    return st.h2_cm;
}

static void loop_start(loop_t *l)
{
    controller_on_heartbeat(&l->ctrl, SUPERVISOR_NODE_PUMP, 5, false, l->now_us);
    controller_on_heartbeat(&l->ctrl, SUPERVISOR_NODE_LEVEL1, 5, false, l->now_us);
    controller_on_heartbeat(&l->ctrl, SUPERVISOR_NODE_LEVEL2, 5, false, l->now_us);
    nodes_report(l);
    for (int i = 0; i < 10 && l->bus.state != SUPERVISOR_RUN; i++) {
        (void)loop_period(l);
    }
    assert_int_equal(l->bus.state, SUPERVISOR_RUN);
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
    loop_t *l = loop_new(b, from_cm);
    loop_start(l);
    for (int i = 0; i < 1000; i++) {
        (void)loop_period(l);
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
        const double h2 = loop_period(l);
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
    loop_free(l);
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
    loop_t *l = loop_new(b, 9.0);
    loop_start(l);
    for (int i = 0; i < 1000; i++) {
        (void)loop_period(l);
    }
    recovery_t res = {0};
    l->qd2_cm3s = 120.0;
    for (int i = 0; i < 4000; i++) {
        (void)loop_period(l);
        if (controller_telemetry(&l->ctrl)->q_cmd_cm3s <= 0.0) {
            res.q_zero_s += PERIOD_S;
        }
    }
    l->qd2_cm3s = 0.0;
    for (int i = 1; i <= 20000; i++) {
        const double e = 9.0 - loop_period(l);
        res.undershoot_cm = fmax(res.undershoot_cm, e);
        if (fabs(e) > 0.05) {
            res.recovery_s = i * PERIOD_S;
        }
    }
    assert_int_equal(l->bus.state, SUPERVISOR_RUN);
    loop_free(l);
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
