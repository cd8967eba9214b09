/* CMocka tests of the control period: outputs per state on a fake bus, SAFE outputs, setpoint rejection
 * (limits and feasibility), bumpless algorithm switching in a closed loop with the plant emulator's
 * nonlinear model (plant_emulator/model, as tank-plant runs it), events,
 * lockstep completion and the configuration's cross-key checks. */
#include "controller.h"
#include "fis.h"
#include "tank_model.h"

#include "../test_util.h"

#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#ifndef TEST_FIS_PATH
#error "TEST_FIS_PATH must name controller/fis/fuzzy_pid.fis"
#endif

#define PERIOD_US 10000u

typedef struct {
    int pump_cmds;
    double flow;
    bool enable;
    bool safe_mode;
    int syncs;
    uint8_t sync_counter;
    int statuses;
    uint8_t state;
    uint8_t algorithm;
    double setpoint;
    uint32_t faults;
    int emcys;
    uint16_t emcy_code;
    uint32_t emcy_info;
    int heartbeats;
    int fail_sends;                  /* next sends to fail */
    controller_status_t fail_status; /* what a failing send returns */
    char order[16];                  /* first letters of the frames of the last step */
    size_t n_order;
} fake_bus_t;

static void record(fake_bus_t *b, char c)
{
    if (b->n_order + 1 < sizeof b->order) {
        b->order[b->n_order++] = c;
        b->order[b->n_order] = '\0';
    }
}

static controller_status_t result(fake_bus_t *b)
{
    if (b->fail_sends > 0) {
        b->fail_sends--;
        return b->fail_status;
    }
    return CONTROLLER_OK;
}

static controller_status_t fake_pump_cmd(void *user, double flow, bool enable, bool safe_mode)
{
    fake_bus_t *b = user;
    b->pump_cmds++;
    b->flow = flow;
    b->enable = enable;
    b->safe_mode = safe_mode;
    record(b, 'P');
    return result(b);
}

static controller_status_t fake_sync(void *user, uint8_t counter)
{
    fake_bus_t *b = user;
    b->syncs++;
    b->sync_counter = counter;
    record(b, 'S');
    return result(b);
}

static controller_status_t fake_status(void *user, uint8_t state, uint8_t algorithm, double setpoint,
                                       uint32_t faults)
{
    fake_bus_t *b = user;
    b->statuses++;
    b->state = state;
    b->algorithm = algorithm;
    b->setpoint = setpoint;
    b->faults = faults;
    record(b, 'C');
    return result(b);
}

static controller_status_t fake_emcy(void *user, uint16_t code, uint8_t severity, uint32_t info)
{
    fake_bus_t *b = user;
    (void)severity;
    b->emcys++;
    b->emcy_code = code;
    b->emcy_info = info;
    record(b, 'E');
    return result(b);
}

static controller_status_t fake_heartbeat(void *user, uint8_t nmt, bool fault)
{
    fake_bus_t *b = user;
    (void)fault;
    assert_int_equal(nmt, CONTROLLER_NMT_OPERATIONAL);
    b->heartbeats++;
    record(b, 'H');
    return result(b);
}

/* The rig: tank-plant's nonlinear model with its defaults (the corrected eq. (6)/(7), the pump lag of eq.
 * (25), CVODE), started at the steady state H2 = 9 cm, and its state after the last advance. */
typedef struct {
    tank_model_t model;
    tank_model_state_t st;
} plant_t;

static void plant_start(plant_t *p)
{
    tank_model_config_t cfg;
    tank_model_default_config(&cfg);
    cfg.h1_init_cm = 13.5996;
    cfg.h2_init_cm = 9.0;
    cfg.qp_init_cm3s = 95.64;
    tank_error_t err;
    if (tank_model_init(&p->model, &cfg, &err) != TANK_MODEL_OK) {
        fail_msg("tank_model_init: %s", err.message);
    }
    assert_int_equal(tank_model_state(&p->model, &p->st), TANK_MODEL_OK);
}

static void plant_advance(plant_t *p, double u, double dt)
{
    assert_int_equal(tank_model_set_inputs(&p->model, u, 0.0, 0.0, NULL), TANK_MODEL_OK);
    tank_error_t err;
    if (tank_model_advance(&p->model, dt, &err) != TANK_MODEL_OK) {
        fail_msg("tank_model_advance: %s", err.message);
    }
    assert_int_equal(tank_model_state(&p->model, &p->st), TANK_MODEL_OK);
}

typedef struct {
    controller_config_t cfg;
    fuzzy_config_t fis;
    controller_t ctrl;
    fake_bus_t bus;
    plant_t plant;
    uint64_t now_us;
    bool nodes_up;
    bool levels_on;
    double fb_override; /* >= 0: the pump reports this instead of its flow */
} fixture_t;

static fixture_t *fixture_new(void)
{
    fixture_t *f = calloc(1, sizeof *f);
    assert_non_null(f);
    tank_error_t err;
    assert_int_equal(controller_config_defaults(&f->cfg, &err), TANK_CONFIG_OK);
    tank_error_t fe;
    assert_int_equal(fis_load_file(TEST_FIS_PATH, &f->fis, &fe), FIS_OK);
    f->bus.fail_status = CONTROLLER_ERR_SEND;
    plant_start(&f->plant);
    f->nodes_up = true;
    f->levels_on = true;
    f->fb_override = -1.0;
    return f;
}

static void fixture_start(fixture_t *f)
{
    const controller_bus_t bus = {.send_pump_cmd = fake_pump_cmd,
                                  .send_sync = fake_sync,
                                  .send_status = fake_status,
                                  .send_emcy = fake_emcy,
                                  .send_heartbeat = fake_heartbeat,
                                  .user = &f->bus};
    tank_error_t err;
    if (controller_init(&f->ctrl, &f->cfg, &f->fis, &bus, &err) != CONTROLLER_OK) {
        fail_msg("controller_init: %s", err.message);
    }
}

static int setup(void **state)
{
    fixture_t *f = fixture_new();
    fixture_start(f);
    *state = f;
    return 0;
}

static void fixture_free(fixture_t *f)
{
    tank_model_destroy(&f->plant.model);
    free(f);
}

static int teardown(void **state)
{
    fixture_free(*state);
    return 0;
}

/* One period in lockstep fashion: step (sends SYNC n), the plant advances with the command just sent and
 * answers with heartbeats (every 100 ms), levels and PUMP_FB echoing n. */
static void period(fixture_t *f)
{
    f->bus.n_order = 0;
    assert_int_equal(controller_step(&f->ctrl, f->now_us), CONTROLLER_OK);
    const double u = f->bus.enable ? f->bus.flow : 0.0;
    plant_advance(&f->plant, u, 0.01);
    f->now_us += PERIOD_US;
    if (f->nodes_up && f->now_us % 100000u == 0) {
        controller_on_heartbeat(&f->ctrl, SUPERVISOR_NODE_PUMP, 5, false, f->now_us);
        controller_on_heartbeat(&f->ctrl, SUPERVISOR_NODE_LEVEL1, 5, false, f->now_us);
        controller_on_heartbeat(&f->ctrl, SUPERVISOR_NODE_LEVEL2, 5, false, f->now_us);
        controller_on_heartbeat(&f->ctrl, SUPERVISOR_NODE_SWITCH, 5, false, f->now_us);
    }
    if (f->nodes_up) {
        (void)supervisor_on_level_switch(&f->ctrl.sup, SUPERVISOR_SWITCH_HEALTHY, SUPERVISOR_SWITCH_HEALTHY,
                                         false, E2E_OK, f->now_us);
    }
    if (f->nodes_up && f->levels_on) {
        controller_on_level(&f->ctrl, 1, f->plant.st.h1_cm, 0, E2E_OK, f->now_us);
        controller_on_level(&f->ctrl, 2, f->plant.st.h2_cm, 0, E2E_OK, f->now_us);
    }
    if (f->nodes_up) {
        const double fb = f->fb_override >= 0.0 ? f->fb_override : f->plant.st.qp_cm3s;
        controller_on_pump_fb(&f->ctrl, fb, 1, 0, f->bus.sync_counter, E2E_OK, f->now_us);
    }
}

static void periods(fixture_t *f, int n)
{
    for (int i = 0; i < n; i++) {
        period(f);
    }
}

static void heartbeat_now(fixture_t *f)
{
    controller_on_heartbeat(&f->ctrl, SUPERVISOR_NODE_PUMP, 5, false, f->now_us);
    controller_on_heartbeat(&f->ctrl, SUPERVISOR_NODE_LEVEL1, 5, false, f->now_us);
    controller_on_heartbeat(&f->ctrl, SUPERVISOR_NODE_LEVEL2, 5, false, f->now_us);
    controller_on_heartbeat(&f->ctrl, SUPERVISOR_NODE_SWITCH, 5, false, f->now_us);
}

static void test_wait_outputs_and_frame_order(void **state)
{
    fixture_t *f = *state;
    f->nodes_up = false;
    period(f);
    assert_string_equal(f->bus.order, "PCHS");
    assert_int_equal(f->bus.state, SUPERVISOR_WAIT_FOR_NODES);
    assert_double_near(f->bus.flow, 0.0, 0.0);
    assert_false(f->bus.enable);
    assert_false(f->bus.safe_mode);
    periods(f, 199);
    assert_int_equal(f->bus.state, SUPERVISOR_WAIT_FOR_NODES);
    assert_int_equal(f->bus.syncs, 200);
    assert_int_equal(f->bus.sync_counter, 199);
    assert_int_equal(f->bus.pump_cmds, 200);
    assert_int_equal(f->bus.heartbeats, 4); /* every 500 ms, the DBC cycle */
    assert_int_equal(f->bus.emcys, 0);
    periods(f, 100);
    assert_int_equal(f->bus.sync_counter, (299 & 0xFF)); /* wraps like CANopen SYNC */
    assert_true(isnan(controller_telemetry(&f->ctrl)->h2_cm));
}

static void test_run_starts_bumpless_at_steady_flow(void **state)
{
    fixture_t *f = *state;
    heartbeat_now(f);
    period(f); /* INIT -> WAIT */
    period(f); /* WAIT -> RUN */
    assert_int_equal(f->bus.state, SUPERVISOR_RUN);
    assert_true(f->bus.enable);
    assert_false(f->bus.safe_mode);
    /* At the operating point (H2 = 9 cm, setpoint 9 cm) the first output is the steady flow 95.64 cm^3/s. */
    assert_double_near(f->bus.flow, 95.64, 0.05);
    periods(f, 3000);
    assert_int_equal(f->bus.state, SUPERVISOR_RUN);
    assert_double_near(f->plant.st.h2_cm, 9.0, 0.01);
    const controller_telemetry_t *t = controller_telemetry(&f->ctrl);
    assert_double_near(t->gains.kp, 83.5, 1e-9);
    assert_double_near(t->q_cmd_cm3s, f->bus.flow, 0.0);
    assert_true(t->pump_enable);
    assert_double_near(t->h1_cm, 13.6, 0.01);
}

static void test_levels_stop_gives_safe_outputs(void **state)
{
    fixture_t *f = *state;
    heartbeat_now(f);
    periods(f, 100);
    assert_int_equal(f->bus.state, SUPERVISOR_RUN);
    f->levels_on = false;
    int n = 0;
    while (f->bus.state == SUPERVISOR_RUN && n < 100) {
        period(f);
        n++;
    }
    /* Last level at the start of the loop (t0); SAFE in the period more than level_timeout (100 ms) later,
     * the 12th step (t0 + 110 ms). */
    assert_int_equal(n, 12);
    assert_int_equal(f->bus.state, SUPERVISOR_SAFE);
    assert_string_equal(f->bus.order, "PECS");
    assert_double_near(f->bus.flow, 0.0, 0.0);
    assert_false(f->bus.enable);
    assert_true(f->bus.safe_mode);
    assert_int_equal(f->bus.emcys, 1);
    assert_int_equal(f->bus.emcy_code, SUPERVISOR_EMCY_E2E_FAILURE);
    assert_int_equal(f->bus.emcy_info, CTRL_FAULT_LEVEL1_TIMEOUT);
    assert_true((f->bus.faults & CTRL_FAULT_LEVEL1_TIMEOUT) != 0);
    const controller_telemetry_t *t = controller_telemetry(&f->ctrl);
    assert_int_equal(t->safe_cause, CTRL_FAULT_LEVEL1_TIMEOUT);
    assert_false(t->pump_enable);
    periods(f, 50);
    assert_int_equal(f->bus.emcys, 1);
    assert_true(f->bus.safe_mode);
}

static void test_reset_via_event_and_command(void **state)
{
    fixture_t *f = *state;
    controller_report_t done;
    tank_error_t why;
    heartbeat_now(f);
    periods(f, 50);
    f->levels_on = false;
    periods(f, 20);
    assert_int_equal(f->bus.state, SUPERVISOR_SAFE);
    assert_int_equal(controller_request_reset(&f->ctrl, f->now_us, &done, &why), CONTROLLER_ERR_RESET);
    assert_string_equal(done.text, "");
    assert_string_equal(why.message,
                        "reset refused: faults persist: LEVEL1_TIMEOUT, LEVEL2_TIMEOUT (SAFE cause: "
                        "LEVEL1_TIMEOUT)");
    f->levels_on = true;
    periods(f, 2);
    assert_int_equal(f->bus.state, SUPERVISOR_SAFE);
    /* supervisor.reset through an events file. */
    tank_config_event_t storage[2];
    tank_config_events_t ev;
    tank_config_events_init(&ev, storage, 2);
    tank_error_t err;
    assert_int_equal(
        tank_config_events_load_string(&ev, controller_config_schema(), "ev", "0 supervisor.reset 1\n", &err),
        TANK_CONFIG_OK);
    const tank_config_event_t *e = tank_config_events_due(&ev, f->now_us);
    assert_non_null(e);
    assert_int_equal(controller_apply_event(&f->ctrl, e, f->now_us, &done, &why), CONTROLLER_OK);
    assert_string_equal(done.text, "reset accepted: SAFE (cause LEVEL1_TIMEOUT) -> WAIT_FOR_NODES");
    assert_string_equal(why.message, "");
    period(f);
    assert_int_equal(f->bus.state, SUPERVISOR_RUN);
    assert_int_equal(f->bus.emcys, 2);
    assert_int_equal(f->bus.emcy_code, SUPERVISOR_EMCY_NO_ERROR);
    /* The restart is bumpless from the steady flow of the measured H2, not from 0. */
    assert_true(f->bus.enable);
    assert_true(f->bus.flow > 50.0);
}

static void test_setpoint_limits_and_feasibility(void **state)
{
    fixture_t *f = *state;
    controller_report_t done;
    tank_error_t why;
    heartbeat_now(f);
    periods(f, 10);
    assert_int_equal(controller_request_setpoint(&f->ctrl, 25.0, &done, &why), CONTROLLER_ERR_SETPOINT);
    assert_string_equal(
        why.message, "setpoint rejected, keeping 9 cm: setpoint 25 cm is outside the limits setpoint.min .. "
                     "setpoint.max; allowed: 0.5 .. 20 cm");
    assert_int_equal(controller_request_setpoint(&f->ctrl, 0.2, &done, NULL), CONTROLLER_ERR_SETPOINT);
    /* 18 cm needs H1 = 18 * (1 + (14.3/20)^2) = 27.2 cm > h1_max = 26 cm. */
    assert_int_equal(controller_request_setpoint(&f->ctrl, 18.0, &done, &why), CONTROLLER_ERR_SETPOINT);
    assert_string_equal(
        why.message, "setpoint rejected, keeping 9 cm: setpoint 18 cm needs a steady tank-1 level H1 = H2 (1 "
                     "+ (a2/a3)^2) = 27.2 cm above setpoint.h1_max = 26 cm; allowed: H2 <= 17.2 cm");
    assert_int_equal(controller_request_setpoint(&f->ctrl, NAN, NULL, &why), CONTROLLER_ERR_SETPOINT);
    assert_string_equal(why.message,
                        "setpoint rejected, keeping 9 cm: setpoint is not a number; allowed: 0.5 .. 20 cm");
    period(f);
    assert_double_near(f->bus.setpoint, 9.0, 0.0);
    assert_true((f->bus.faults & CTRL_FAULT_SETPOINT_REJECTED) != 0);
    assert_int_equal(f->bus.state, SUPERVISOR_RUN);
    assert_int_equal(controller_request_setpoint(&f->ctrl, 14.0, &done, &why), CONTROLLER_OK);
    assert_string_equal(done.text, "setpoint 9 cm -> 14 cm");
    assert_string_equal(why.message, "");
    period(f);
    assert_double_near(f->bus.setpoint, 14.0, 0.0);
    assert_int_equal(f->bus.faults & CTRL_FAULT_SETPOINT_REJECTED, 0);
    assert_int_equal(f->ctrl.stats.setpoints_rejected, 4);
    assert_int_equal(f->ctrl.stats.setpoints_accepted, 1);
}

static void test_setpoint_beyond_pump_capacity(void **state)
{
    fixture_t *f = *state;
    tank_error_t why;
    f->cfg.pump.q_max_cm3s = 100.0;
    /* H2 = 10 cm needs 14.3 sqrt(15.11) + 14.3 sqrt(10) = 100.8 cm^3/s. */
    assert_int_equal(controller_setpoint_check(&f->cfg, 10.0, &why), CONTROLLER_CONFIG_ERR_SETPOINT_FLOW);
    assert_string_equal(
        why.message, "setpoint 10 cm needs a steady pump flow a1 sqrt(H1) + a2 sqrt(H2) = 100.8 cm^3/s above "
                     "pump.q_max = 100 cm^3/s; allowed: H2 <= 9.84 cm");
    assert_int_equal(controller_setpoint_check(&f->cfg, 9.8, &why), CONTROLLER_CONFIG_OK);
    assert_string_equal(why.message, "");
    assert_int_equal(controller_setpoint_check(&f->cfg, NAN, NULL), CONTROLLER_CONFIG_ERR_SETPOINT_NAN);
    assert_int_equal(controller_setpoint_check(&f->cfg, 0.1, NULL), CONTROLLER_CONFIG_ERR_SETPOINT_OUT);
    assert_int_equal(controller_setpoint_check(&f->cfg, 18.0, NULL), CONTROLLER_CONFIG_ERR_SETPOINT_H1);
    assert_non_null(strstr(controller_config_strerror(CONTROLLER_CONFIG_ERR_SETPOINT_FLOW), "pump.q_max"));
}

static controller_status_t setpoint_frame(fixture_t *f, double h2_cm, e2e_verdict_t verdict,
                                          tank_error_t *why)
{
    const controller_command_t cmd = {.kind = CONTROLLER_CMD_SETPOINT, .setpoint_cm = h2_cm};
    controller_report_t done;
    return controller_on_command_frame(&f->ctrl, &cmd, verdict, f->now_us, &done, why);
}

static void test_setpoint_frame_verdicts(void **state)
{
    fixture_t *f = *state;
    tank_error_t why;
    assert_int_equal(setpoint_frame(f, 10.0, E2E_CRC_ERROR, &why), CONTROLLER_ERR_DROPPED);
    assert_string_equal(why.message, "dropped: E2E CRC_ERROR");
    assert_int_equal(setpoint_frame(f, 10.0, E2E_REPEATED, &why), CONTROLLER_ERR_DROPPED);
    assert_string_equal(why.message, "dropped: E2E REPEATED");
    assert_int_equal(setpoint_frame(f, 10.0, E2E_NONE, &why), CONTROLLER_ERR_DROPPED);
    assert_int_equal(f->ctrl.stats.setpoints_accepted, 0);
    assert_int_equal(setpoint_frame(f, 10.0, E2E_WRONG_SEQUENCE, &why), CONTROLLER_OK);
    assert_int_equal(setpoint_frame(f, 11.0, E2E_OK, &why), CONTROLLER_OK);
    assert_int_equal(setpoint_frame(f, 30.0, E2E_OK, &why), CONTROLLER_ERR_SETPOINT);
    period(f);
    assert_double_near(f->bus.setpoint, 11.0, 0.0);
}

/* CTRL_CMD over CAN takes the same path as the LCM command: reset refused while the cause persists,
 * accepted once it is gone; a duplicate (REPEATED) does nothing; SET_ALGORITHM switches. */
static void test_ctrl_cmd_frame_reset_and_algorithm(void **state)
{
    fixture_t *f = *state;
    controller_report_t done;
    tank_error_t why;
    const controller_command_t reset = {.kind = CONTROLLER_CMD_RESET};
    heartbeat_now(f);
    periods(f, 50);
    assert_int_equal(f->bus.state, SUPERVISOR_RUN);
    f->levels_on = false;
    periods(f, 20);
    assert_int_equal(f->bus.state, SUPERVISOR_SAFE);
    assert_int_equal(controller_on_command_frame(&f->ctrl, &reset, E2E_INITIAL, f->now_us, &done, &why),
                     CONTROLLER_ERR_RESET);
    assert_non_null(strstr(why.message, "reset refused: faults persist: LEVEL1_TIMEOUT"));
    f->levels_on = true;
    periods(f, 2);
    assert_int_equal(f->bus.state, SUPERVISOR_SAFE); /* never by itself */
    assert_int_equal(controller_on_command_frame(&f->ctrl, &reset, E2E_REPEATED, f->now_us, &done, &why),
                     CONTROLLER_ERR_DROPPED);
    assert_string_equal(why.message, "dropped: E2E REPEATED");
    periods(f, 2);
    assert_int_equal(f->bus.state, SUPERVISOR_SAFE);
    assert_int_equal(controller_on_command_frame(&f->ctrl, &reset, E2E_OK, f->now_us, &done, &why),
                     CONTROLLER_OK);
    assert_string_equal(done.text, "reset accepted: SAFE (cause LEVEL1_TIMEOUT) -> WAIT_FOR_NODES");
    period(f);
    assert_int_equal(f->bus.state, SUPERVISOR_RUN);
    assert_int_equal(f->bus.emcy_code, SUPERVISOR_EMCY_NO_ERROR);
    const controller_command_t fuzzy = {.kind = CONTROLLER_CMD_ALGORITHM,
                                        .algorithm = CONTROLLER_ALGORITHM_FUZZY};
    assert_int_equal(controller_on_command_frame(&f->ctrl, &fuzzy, E2E_INITIAL, f->now_us, &done, &why),
                     CONTROLLER_OK);
    period(f);
    assert_int_equal(f->bus.algorithm, CONTROLLER_ALGORITHM_FUZZY);
    const controller_command_t bad = {.kind = CONTROLLER_CMD_ALGORITHM, .algorithm = 5};
    assert_int_equal(controller_on_command_frame(&f->ctrl, &bad, E2E_OK, f->now_us, &done, &why),
                     CONTROLLER_ERR_ALGORITHM);
    assert_string_equal(why.message, "unknown algorithm 5; allowed: 0 (pid), 1 (fuzzy), 2 (scheduled_pid)");
    assert_string_equal(done.text, "");
    const controller_command_t odd = {.kind = (controller_command_kind_t)9};
    assert_int_equal(controller_command(&f->ctrl, &odd, f->now_us, &done, &why), CONTROLLER_ERR_COMMAND);
    assert_string_equal(why.message, "unknown command kind 9");
    assert_int_equal(f->ctrl.stats.algorithm_switches, 1);
}

/* Switching PID -> fuzzy -> PID in the middle of a transient: the command is continuous. */
static void test_algorithm_switch_is_bumpless(void **state)
{
    fixture_t *f = *state;
    controller_report_t done;
    tank_error_t why;
    heartbeat_now(f);
    periods(f, 10);
    assert_int_equal(controller_request_setpoint(&f->ctrl, 12.0, &done, &why), CONTROLLER_OK);
    periods(f, 800); /* 8 s into the step response: the output is moving */
    double prev = f->bus.flow;
    period(f);
    const double slope = fabs(f->bus.flow - prev);
    prev = f->bus.flow;
    assert_int_equal(controller_request_algorithm(&f->ctrl, CONTROLLER_ALGORITHM_FUZZY, &done, &why),
                     CONTROLLER_OK);
    assert_non_null(strstr(done.text, "algorithm pid -> fuzzy (bumpless, from "));
    period(f);
    assert_int_equal(f->bus.algorithm, CONTROLLER_ALGORITHM_FUZZY);
    /* The jump at the switch is no larger than the ordinary change per period plus a small margin. */
    assert_true(fabs(f->bus.flow - prev) <= slope + 2.0);
    periods(f, 500);
    prev = f->bus.flow;
    period(f);
    const double slope2 = fabs(f->bus.flow - prev);
    prev = f->bus.flow;
    assert_int_equal(controller_request_algorithm(&f->ctrl, CONTROLLER_ALGORITHM_PID, &done, &why),
                     CONTROLLER_OK);
    period(f);
    assert_int_equal(f->bus.algorithm, CONTROLLER_ALGORITHM_PID);
    assert_true(fabs(f->bus.flow - prev) <= slope2 + 2.0);
    assert_int_equal(f->ctrl.stats.algorithm_switches, 2);
    assert_int_equal(controller_request_algorithm(&f->ctrl, 7, &done, &why), CONTROLLER_ERR_ALGORITHM);
    assert_string_equal(why.message, "unknown algorithm 7; allowed: 0 (pid), 1 (fuzzy), 2 (scheduled_pid)");
    assert_int_equal(controller_request_algorithm(&f->ctrl, CONTROLLER_ALGORITHM_PID, &done, &why),
                     CONTROLLER_OK);
    assert_string_equal(done.text, "algorithm pid already active");
    assert_int_equal(f->ctrl.stats.algorithm_switches, 2);
    /* Both settle at the setpoint. */
    periods(f, 6000);
    assert_double_near(f->plant.st.h2_cm, 12.0, 0.05);
}

static void test_fuzzy_from_start_reaches_setpoint(void **state)
{
    fixture_t *f = fixture_new();
    f->cfg.control.algorithm = CONTROLLER_ALGORITHM_FUZZY;
    f->cfg.setpoint.h2_cm = 10.0;
    fixture_start(f);
    *state = f;
    heartbeat_now(f);
    periods(f, 15000);
    assert_int_equal(f->bus.state, SUPERVISOR_RUN);
    assert_int_equal(f->bus.algorithm, CONTROLLER_ALGORITHM_FUZZY);
    assert_double_near(f->plant.st.h2_cm, 10.0, 0.05);
    const controller_telemetry_t *t = controller_telemetry(&f->ctrl);
    assert_true(t->gains.kp > 0.0);
}

static void test_high_high_interlock_forces_pump_off(void **state)
{
    fixture_t *f = *state;
    heartbeat_now(f);
    periods(f, 10);
    assert_true(f->bus.enable);
    /* A level sensor says tank 1 is at 28.5 cm: the next period's command is off whatever the PID wants. The
     * jump from 13.6 cm in one period is what the rate check of the level monitor exists for; this test is
     * about the interlock alone. */
    f->ctrl.monitor.cfg.rate = false;
    f->levels_on = false;
    controller_on_level(&f->ctrl, 1, 28.5, 0, E2E_OK, f->now_us);
    controller_on_level(&f->ctrl, 2, 9.0, 0, E2E_OK, f->now_us);
    f->bus.n_order = 0;
    assert_int_equal(controller_step(&f->ctrl, f->now_us), CONTROLLER_OK);
    assert_int_equal(f->bus.state, SUPERVISOR_RUN);
    assert_false(f->bus.enable);
    assert_double_near(f->bus.flow, 0.0, 0.0);
    assert_true((f->bus.faults & CTRL_FAULT_HIGH_HIGH) != 0);
    f->levels_on = true;
    periods(f, 200);
    assert_true(f->bus.enable);
    assert_int_equal(f->bus.faults & CTRL_FAULT_HIGH_HIGH, 0);
}

static void test_dead_pump_goes_safe(void **state)
{
    fixture_t *f = *state;
    heartbeat_now(f);
    periods(f, 10);
    f->fb_override = 0.0;
    periods(f, 300);
    assert_int_equal(f->bus.state, SUPERVISOR_SAFE);
    assert_int_equal(controller_telemetry(&f->ctrl)->safe_cause, CTRL_FAULT_PUMP_FEEDBACK);
}

static void test_events_drive_setpoint_and_algorithm(void **state)
{
    fixture_t *f = *state;
    tank_config_event_t storage[4];
    tank_config_events_t ev;
    tank_config_events_init(&ev, storage, 4);
    tank_error_t err;
    const char *text = "0.5 setpoint.h2 10\n1.0 control.algorithm fuzzy\n1.5 setpoint.h2 19\n";
    assert_int_equal(tank_config_events_load_string(&ev, controller_config_schema(), "s.ev", text, &err),
                     TANK_CONFIG_OK);
    heartbeat_now(f);
    controller_report_t done;
    tank_error_t why;
    int applied = 0;
    int accepted = 0;
    for (int k = 0; k < 200; k++) {
        const tank_config_event_t *e;
        while ((e = tank_config_events_due(&ev, f->now_us)) != NULL) {
            applied++;
            const controller_status_t st = controller_apply_event(&f->ctrl, e, f->now_us, &done, &why);
            accepted += st == CONTROLLER_OK ? 1 : 0;
            if (f->now_us == 500000u) {
                assert_string_equal(controller_outcome(st, &done, &why), "setpoint 9 cm -> 10 cm");
            }
            if (f->now_us == 1500000u) {
                assert_int_equal(st, CONTROLLER_ERR_SETPOINT);
                assert_non_null(
                    strstr(controller_outcome(st, &done, &why), "setpoint rejected, keeping 10 cm"));
            }
        }
        period(f);
    }
    assert_int_equal(applied, 3);
    assert_int_equal(accepted, 2); /* 19 cm is infeasible with h1_max = 26 cm */
    assert_double_near(f->bus.setpoint, 10.0, 0.0);
    assert_int_equal(f->bus.algorithm, CONTROLLER_ALGORITHM_FUZZY);
    /* The events file is validated against the same table: a start-time key is refused. */
    tank_config_events_init(&ev, storage, 4);
    assert_int_equal(
        tank_config_events_load_string(&ev, controller_config_schema(), "s.ev", "1 pid.kp 50\n", &err),
        TANK_CONFIG_ERR_NOT_RUNTIME);
    assert_string_equal(err.file, "s.ev");
    assert_int_equal(err.line, 1);
    assert_string_equal(
        err.message,
        "[pid] kp = '50': not a run-time key; allowed: setpoint.h2, "
        "control.algorithm, control.mode, supervisor.reset, hmi.setpoint, hmi.reset, inject.stall, manual.q");
}

static void test_lockstep_done_and_shutdown(void **state)
{
    fixture_t *f = *state;
    assert_false(controller_lockstep_done(&f->ctrl));
    assert_int_equal(controller_step(&f->ctrl, 0), CONTROLLER_OK);
    assert_false(controller_lockstep_done(&f->ctrl));
    controller_on_pump_fb(&f->ctrl, 0.0, 0, 0, 0, E2E_CRC_ERROR, 10000);
    assert_false(controller_lockstep_done(&f->ctrl));
    controller_on_pump_fb(&f->ctrl, 0.0, 0, 0, 0, E2E_OK, 10000);
    assert_true(controller_lockstep_done(&f->ctrl));
    assert_int_equal(controller_step(&f->ctrl, 10000), CONTROLLER_OK);
    assert_false(controller_lockstep_done(&f->ctrl));
    controller_note_lockstep_timeout(&f->ctrl);
    assert_int_equal(controller_step(&f->ctrl, 20000), CONTROLLER_OK);
    assert_true((f->bus.faults & CTRL_FAULT_LOCKSTEP_TIMEOUT) != 0);
    assert_int_equal(controller_shutdown(&f->ctrl), CONTROLLER_OK);
    assert_double_near(f->bus.flow, 0.0, 0.0);
    assert_false(f->bus.enable);
    assert_true(f->bus.safe_mode);
}

/* The SYNC counter has 8 bits: with the plant gone, the last echo (counter 0) matches the counter again 256
 * periods later, which must not count as an answer to a SYNC sent after it. */
static void test_stale_echo_does_not_complete_a_period_after_the_counter_wraps(void **state)
{
    fixture_t *f = *state;
    assert_int_equal(controller_step(&f->ctrl, 0), CONTROLLER_OK);
    controller_on_pump_fb(&f->ctrl, 0.0, 0, 0, 0, E2E_OK, 0);
    assert_true(controller_lockstep_done(&f->ctrl));
    for (uint64_t k = 1; k <= 256; k++) {
        controller_note_lockstep_timeout(&f->ctrl);
        assert_int_equal(controller_step(&f->ctrl, k * 10000u), CONTROLLER_OK);
        assert_false(controller_lockstep_done(&f->ctrl));
    }
}

static void test_tx_errors_are_counted_and_shown(void **state)
{
    fixture_t *f = *state;
    f->bus.fail_sends = 1;
    assert_int_equal(controller_step(&f->ctrl, 0), CONTROLLER_OK); /* a lost frame is not the bus gone */
    assert_int_equal(f->ctrl.stats.tx_errors, 1);
    assert_int_equal(controller_step(&f->ctrl, 10000), CONTROLLER_OK);
    assert_true((f->bus.faults & CTRL_FAULT_TX_ERROR) != 0);
    assert_int_equal(controller_step(&f->ctrl, 20000), CONTROLLER_OK);
    assert_int_equal(f->bus.faults & CTRL_FAULT_TX_ERROR, 0);
    /* The bus gone: the step still attempts every frame of the period, then says so. */
    f->bus.fail_status = CONTROLLER_ERR_BUS;
    f->bus.fail_sends = 1;
    f->bus.n_order = 0;
    const int syncs = f->bus.syncs;
    assert_int_equal(controller_step(&f->ctrl, 30000), CONTROLLER_ERR_BUS);
    assert_int_equal(f->bus.syncs, syncs + 1);
    assert_int_equal(f->ctrl.stats.tx_errors, 2);
    f->bus.fail_sends = 1;
    assert_int_equal(controller_shutdown(&f->ctrl), CONTROLLER_ERR_BUS);
}

static void test_config_cross_checks(void **state)
{
    (void)state;
    controller_config_t c;
    tank_error_t derr;
    assert_int_equal(controller_config_defaults(&c, &derr), TANK_CONFIG_OK);
    tank_error_t err;
    assert_int_equal(controller_config_check(&c, &err), CONTROLLER_CONFIG_OK);
    assert_string_equal(err.message, "");
    assert_double_near(controller_config_steady_h1_cm(&c.rig, 9.0), 13.60, 0.002);
    assert_double_near(controller_config_steady_flow_cm3s(&c.rig, 9.0), 95.64, 0.01);
    controller_config_t bad = c;
    bad.setpoint.min_cm = 20.0;
    assert_int_equal(controller_config_check(&bad, &err), CONTROLLER_CONFIG_ERR_LIMITS);
    assert_string_equal(err.message, "setpoint.min = 20 cm must be below setpoint.max = 20 cm");
    bad = c;
    bad.setpoint.h1_max_cm = 27.5;
    assert_int_equal(controller_config_check(&bad, &err), CONTROLLER_CONFIG_ERR_H1_MAX);
    assert_string_equal(err.message,
                        "setpoint.h1_max = 27.5 cm must be below supervisor.high_high - "
                        "supervisor.hh_hysteresis = 27 cm, or a reachable setpoint would run into the "
                        "high-high interlock");
    bad = c;
    bad.time.period_s = 0.2;
    assert_int_equal(controller_config_check(&bad, &err), CONTROLLER_CONFIG_ERR_TIMEOUT);
    assert_string_equal(err.message,
                        "supervisor.level_timeout = 0.1 s is shorter than time.period = 0.2 s; allowed: >= "
                        "one period");
    bad = c;
    bad.setpoint.h2_cm = 18.0;
    assert_int_equal(controller_config_check(&bad, &err), CONTROLLER_CONFIG_ERR_SETPOINT_H1);
    assert_true(strncmp(err.message, "setpoint.h2: setpoint 18 cm needs a steady tank-1 level", 55) == 0);
    /* controller_init refuses the same configuration. */
    fixture_t *f = fixture_new();
    f->cfg = bad;
    const controller_bus_t bus = {.send_pump_cmd = fake_pump_cmd,
                                  .send_sync = fake_sync,
                                  .send_status = fake_status,
                                  .send_emcy = fake_emcy,
                                  .send_heartbeat = fake_heartbeat,
                                  .user = &f->bus};
    tank_error_t why;
    assert_int_equal(controller_init(&f->ctrl, &f->cfg, &f->fis, &bus, &why), CONTROLLER_ERR_CONFIG);
    assert_string_equal(why.message, err.message);
    const controller_bus_t incomplete = {.send_pump_cmd = fake_pump_cmd, .user = &f->bus};
    assert_int_equal(controller_init(&f->ctrl, &c, &f->fis, &incomplete, &why), CONTROLLER_ERR_CONFIG);
    assert_non_null(strstr(why.message, "every send function is required"));
    assert_int_equal(controller_init(&f->ctrl, &c, NULL, &bus, &why), CONTROLLER_ERR_CONFIG);
    assert_string_equal(why.message, "no fuzzy system loaded (fuzzy.fis)");
    /* An algorithm that refuses its configuration is named. */
    controller_config_t neg = c;
    neg.pid.kp = -1.0;
    assert_int_equal(controller_init(&f->ctrl, &neg, &f->fis, &bus, &why), CONTROLLER_ERR_CONFIG);
    assert_true(strncmp(why.message, "[pid]: ", 7) == 0);
    assert_int_equal(controller_init(&f->ctrl, &c, &f->fis, &bus, &why), CONTROLLER_OK);
    assert_string_equal(why.message, "");
    assert_string_equal(controller_strerror(CONTROLLER_ERR_BUS), "the bus is gone");
    fixture_free(f);
}

/* The shipped .fis files are found from any directory through the source tree, and a file that cannot be
 * read is reported with the key that names it and the path tried. */
static void test_load_fis_through_the_source_tree(void **state)
{
    (void)state;
    controller_config_t cfg;
    tank_error_t err;
    assert_int_equal(controller_config_defaults(&cfg, &err), TANK_CONFIG_OK);
    static fuzzy_config_t fis;
    assert_int_equal(chdir("/"), 0);
    assert_int_not_equal(controller_config_load_fis(&cfg, NULL, &fis, &err), FIS_OK);
    assert_non_null(strstr(err.message, "fuzzy.fis = 'controller/fis/fuzzy_pid.fis': line 0: "));
    assert_int_equal(err.line, 0);
    assert_int_equal(controller_config_load_fis(&cfg, TEST_REPO_DIR, &fis, &err), FIS_OK);
    cfg.fuzzy.rule_base = CONTROLLER_RULE_BASE_IMPROVED;
    assert_int_equal(controller_config_load_fis(&cfg, TEST_REPO_DIR, &fis, &err), FIS_OK);
    (void)snprintf(cfg.fuzzy.improved_fis, sizeof cfg.fuzzy.improved_fis, "%s", "missing.fis");
    assert_int_not_equal(controller_config_load_fis(&cfg, TEST_REPO_DIR, &fis, &err), FIS_OK);
    assert_non_null(strstr(err.message, "fuzzy.improved_fis = 'missing.fis': line 0: "));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(test_wait_outputs_and_frame_order, setup, teardown),
        cmocka_unit_test_setup_teardown(test_run_starts_bumpless_at_steady_flow, setup, teardown),
        cmocka_unit_test_setup_teardown(test_levels_stop_gives_safe_outputs, setup, teardown),
        cmocka_unit_test_setup_teardown(test_reset_via_event_and_command, setup, teardown),
        cmocka_unit_test_setup_teardown(test_setpoint_limits_and_feasibility, setup, teardown),
        cmocka_unit_test_setup_teardown(test_setpoint_beyond_pump_capacity, setup, teardown),
        cmocka_unit_test_setup_teardown(test_ctrl_cmd_frame_reset_and_algorithm, setup, teardown),
        cmocka_unit_test_setup_teardown(test_setpoint_frame_verdicts, setup, teardown),
        cmocka_unit_test_setup_teardown(test_algorithm_switch_is_bumpless, setup, teardown),
        cmocka_unit_test_teardown(test_fuzzy_from_start_reaches_setpoint, teardown),
        cmocka_unit_test_setup_teardown(test_high_high_interlock_forces_pump_off, setup, teardown),
        cmocka_unit_test_setup_teardown(test_dead_pump_goes_safe, setup, teardown),
        cmocka_unit_test_setup_teardown(test_events_drive_setpoint_and_algorithm, setup, teardown),
        cmocka_unit_test_setup_teardown(test_lockstep_done_and_shutdown, setup, teardown),
        cmocka_unit_test_setup_teardown(test_stale_echo_does_not_complete_a_period_after_the_counter_wraps,
                                        setup, teardown),
        cmocka_unit_test_setup_teardown(test_tx_errors_are_counted_and_shown, setup, teardown),
        cmocka_unit_test(test_config_cross_checks),
        cmocka_unit_test(test_load_fis_through_the_source_tree), /* last: it leaves the process in / */
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
