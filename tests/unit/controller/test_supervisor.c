/* CMocka tests of the supervisor: every transition, each watchdog, the high-high interlock and resets,
 * driven with explicit controller times (the fake clock) and decoded frames. */
#include "supervisor.h"

#include "../test_util.h"

#include <string.h>

#include "supervisor_fixture.h"

#define PERIOD_US 10000u

typedef struct {
    supervisor_t sup;
    uint64_t now_us;
    double h1_cm;
    double h2_cm;
    double pump_flow_cm3s; /* what the fake pump reports */
    bool send_level1;
    bool send_level2;
    bool send_pump_fb;
    bool send_switch;
    uint8_t switch_state[2]; /* SUPERVISOR_SWITCH_* of tank 1 and 2 */
    bool switch_not_ready;
    bool send_hb[SUPERVISOR_NODE_COUNT];
    uint8_t nmt[SUPERVISOR_NODE_COUNT];
    uint8_t level_flags[2];
    uint8_t pump_faults;
    supervisor_output_t out;
} rig_t;

/* A rig at the operating point (13.6 cm, 9 cm) whose nodes all send and are OPERATIONAL, at time 0, its
 * supervisor on c. */
static void rig_start(rig_t *r, const supervisor_config_t *c)
{
    memset(r, 0, sizeof *r);
    assert_int_equal(supervisor_init(&r->sup, c), SUPERVISOR_OK);
    r->h1_cm = 13.6;
    r->h2_cm = 9.0;
    r->send_level1 = r->send_level2 = r->send_pump_fb = r->send_switch = true;
    for (int i = 0; i < SUPERVISOR_NODE_COUNT; i++) {
        r->send_hb[i] = true;
        r->nmt[i] = SUPERVISOR_NMT_OPERATIONAL;
    }
}

static int setup(void **state)
{
    static rig_t rig;
    const supervisor_config_t c = supervisor_fixture_config();
    rig_start(&rig, &c);
    *state = &rig;
    return 0;
}

/* One period: the frames the fake nodes send (heartbeats every 100 ms), then the supervisor step, then
 * the command (the fake pump follows its lag exactly as the supervisor's filter, unless told otherwise). */
static void period(rig_t *r, double q_cmd)
{
    if (r->now_us % 100000u == 0) {
        for (int i = 0; i < SUPERVISOR_NODE_COUNT; i++) {
            if (r->send_hb[i]) {
                supervisor_on_heartbeat(&r->sup, (supervisor_node_t)i, r->nmt[i], false, r->now_us);
            }
        }
    }
    if (r->send_level1) {
        (void)supervisor_on_level(&r->sup, 1, r->h1_cm, r->level_flags[0], E2E_OK, r->now_us);
    }
    if (r->send_level2) {
        (void)supervisor_on_level(&r->sup, 2, r->h2_cm, r->level_flags[1], E2E_OK, r->now_us);
    }
    if (r->send_switch) {
        (void)supervisor_on_level_switch(&r->sup, r->switch_state[0], r->switch_state[1], r->switch_not_ready,
                                         E2E_OK, r->now_us);
    }
    if (r->send_pump_fb) {
        (void)supervisor_on_pump_fb(&r->sup, r->pump_flow_cm3s, 1, r->pump_faults, E2E_OK, r->now_us);
    }
    supervisor_step(&r->sup, r->now_us, &r->out);
    supervisor_commanded(&r->sup, q_cmd);
    r->now_us += PERIOD_US;
}

static void periods(rig_t *r, int n, double q_cmd)
{
    for (int i = 0; i < n; i++) {
        period(r, q_cmd);
    }
}

static void to_run(rig_t *r)
{
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_WAIT_FOR_NODES);
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_RUN);
    assert_true(r->out.entered_run);
    assert_true(r->out.pump_allowed);
}

static void test_init_rejects_bad_config(void **state)
{
    (void)state;
    supervisor_t s;
    supervisor_config_t c = supervisor_fixture_config();
    c.level_timeout_us = 0;
    assert_int_equal(supervisor_init(&s, &c), SUPERVISOR_ERR_CONFIG);
    assert_non_null(strstr(supervisor_strerror(SUPERVISOR_ERR_CONFIG), "configuration"));
    c = supervisor_fixture_config();
    c.e2e_error_limit = 0;
    assert_int_equal(supervisor_init(&s, &c), SUPERVISOR_ERR_CONFIG);
    c = supervisor_fixture_config();
    c.hh_hysteresis_cm = 28.0;
    assert_int_equal(supervisor_init(&s, &c), SUPERVISOR_ERR_CONFIG);
    c = supervisor_fixture_config();
    c.e2e_error_budget = 0;
    assert_int_equal(supervisor_init(&s, &c), SUPERVISOR_ERR_CONFIG);
    c = supervisor_fixture_config();
    c.e2e_leak_per_s = -1.0;
    assert_int_equal(supervisor_init(&s, &c), SUPERVISOR_ERR_CONFIG);
    c = supervisor_fixture_config();
    c.duplicate_limit = 0;
    assert_int_equal(supervisor_init(&s, &c), SUPERVISOR_ERR_CONFIG);
    c = supervisor_fixture_config();
    c.rate_window_us = 0;
    assert_int_equal(supervisor_init(&s, &c), SUPERVISOR_ERR_CONFIG);
    c = supervisor_fixture_config();
    c.max_frames_per_period = 0.0;
    assert_int_equal(supervisor_init(&s, &c), SUPERVISOR_ERR_CONFIG);
    c = supervisor_fixture_config();
    c.pump_lag_s = -1.0;
    assert_int_equal(supervisor_init(&s, &c), SUPERVISOR_ERR_CONFIG);
}

static void test_stays_waiting_without_nodes(void **state)
{
    rig_t *r = *state;
    r->send_level1 = r->send_level2 = r->send_pump_fb = r->send_switch = false;
    for (int i = 0; i < SUPERVISOR_NODE_COUNT; i++) {
        r->send_hb[i] = false;
    }
    assert_int_equal(supervisor_state(&r->sup), SUPERVISOR_INIT);
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_WAIT_FOR_NODES);
    periods(r, 500, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_WAIT_FOR_NODES);
    assert_false(r->out.pump_allowed);
    const uint32_t expect = CTRL_FAULT_LEVEL1_TIMEOUT | CTRL_FAULT_LEVEL2_TIMEOUT |
                            CTRL_FAULT_PUMP_FB_TIMEOUT | CTRL_FAULT_HB_PUMP | CTRL_FAULT_HB_LEVEL1 |
                            CTRL_FAULT_HB_LEVEL2 | CTRL_FAULT_HH_SWITCH;
    assert_int_equal(r->out.fault_bits, expect);
    assert_int_equal(r->out.safe_cause, 0);
}

static void test_wait_needs_every_node_and_stream(void **state)
{
    rig_t *r = *state;
    r->send_pump_fb = false;
    periods(r, 50, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_WAIT_FOR_NODES);
    assert_int_equal(r->out.fault_bits, CTRL_FAULT_PUMP_FB_TIMEOUT);
    r->send_pump_fb = true;
    r->nmt[SUPERVISOR_NODE_LEVEL2] = 127; /* pre-operational */
    periods(r, 50, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_WAIT_FOR_NODES);
    assert_int_equal(r->out.fault_bits, CTRL_FAULT_HB_LEVEL2);
    r->nmt[SUPERVISOR_NODE_LEVEL2] = SUPERVISOR_NMT_OPERATIONAL;
    /* The next heartbeat (on the 100 ms grid) is operational: RUN in that period. */
    while (r->now_us % 100000u != 0) {
        period(r, 0.0);
    }
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_RUN);
    assert_true(r->out.entered_run);
    period(r, 0.0);
    assert_false(r->out.entered_run);
}

static void test_not_ready_sensor_blocks_run(void **state)
{
    rig_t *r = *state;
    r->level_flags[1] = SUPERVISOR_LEVEL_NOT_READY;
    periods(r, 50, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_WAIT_FOR_NODES);
    assert_int_equal(r->out.fault_bits, CTRL_FAULT_LEVEL2_TIMEOUT);
    r->level_flags[1] = 0;
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_RUN);
}

static void test_level_timeout_trips_at_the_timeout(void **state)
{
    rig_t *r = *state;
    to_run(r);
    const uint64_t last_us = r->now_us;
    period(r, 0.0);
    r->send_level2 = false;
    /* Last valid level at last_us; the fault appears when more than 100 ms have passed. */
    while (r->now_us <= last_us + 100000u) {
        period(r, 0.0);
        assert_int_equal(r->out.state, SUPERVISOR_RUN);
    }
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_SAFE);
    assert_true(r->out.entered_safe);
    assert_false(r->out.pump_allowed);
    assert_int_equal(r->out.safe_cause, CTRL_FAULT_LEVEL2_TIMEOUT);
    assert_true((r->out.fault_bits & CTRL_FAULT_LEVEL2_TIMEOUT) != 0);
    assert_true(r->out.emcy.pending);
    assert_int_equal(r->out.emcy.code, SUPERVISOR_EMCY_E2E_FAILURE);
    assert_int_equal(r->out.emcy.severity, SUPERVISOR_EMCY_SEVERITY_CRITICAL);
    assert_int_equal(r->out.emcy.info, CTRL_FAULT_LEVEL2_TIMEOUT);
    /* The EMCY is sent once; SAFE is kept even when the data comes back. */
    r->send_level2 = true;
    periods(r, 100, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_SAFE);
    assert_false(r->out.emcy.pending);
    assert_int_equal(r->out.safe_cause, CTRL_FAULT_LEVEL2_TIMEOUT);
    assert_int_equal(r->out.fault_bits, CTRL_FAULT_LEVEL2_TIMEOUT);
}

static void test_pump_fb_timeout_trips(void **state)
{
    rig_t *r = *state;
    to_run(r);
    r->send_pump_fb = false;
    periods(r, 12, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_SAFE);
    assert_int_equal(r->out.safe_cause, CTRL_FAULT_PUMP_FB_TIMEOUT);
}

/* The controller itself stalls for 300 ms (no steps, so no SYNC to answer): the frames that arrive when it
 * runs again are fresh and the pump is not blamed for the SYNCs that were never sent. */
static void test_stalled_controller_does_not_blame_the_pump(void **state)
{
    rig_t *r = *state;
    to_run(r);
    r->now_us += 300000u;
    supervisor_on_heartbeat(&r->sup, SUPERVISOR_NODE_PUMP, 5, false, r->now_us);
    supervisor_on_heartbeat(&r->sup, SUPERVISOR_NODE_LEVEL1, 5, false, r->now_us);
    supervisor_on_heartbeat(&r->sup, SUPERVISOR_NODE_LEVEL2, 5, false, r->now_us);
    supervisor_on_heartbeat(&r->sup, SUPERVISOR_NODE_SWITCH, 5, false, r->now_us);
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_RUN);
    assert_int_equal(r->out.fault_bits, 0);
    /* Ten periods without an answer are tolerated, the eleventh is PUMP_FB_TIMEOUT. */
    r->send_pump_fb = false;
    periods(r, 10, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_RUN);
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_SAFE);
    assert_int_equal(r->out.safe_cause, CTRL_FAULT_PUMP_FB_TIMEOUT);
}

static void test_consecutive_e2e_errors_trip(void **state)
{
    rig_t *r = *state;
    to_run(r);
    r->send_level1 = false;
    /* Two errors, then a good frame: only the warning. */
    assert_false(supervisor_on_level(&r->sup, 1, 13.6, 0, E2E_CRC_ERROR, r->now_us));
    assert_false(supervisor_on_level(&r->sup, 1, 13.6, 0, E2E_WRONG_SEQUENCE, r->now_us));
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_RUN);
    assert_int_equal(r->out.fault_bits, CTRL_FAULT_E2E_ERRORS);
    assert_true(supervisor_on_level(&r->sup, 1, 13.6, 0, E2E_OK, r->now_us));
    assert_false(supervisor_on_level(&r->sup, 1, 13.6, 0, E2E_REPEATED, r->now_us));
    supervisor_on_bad_frame(&r->sup, SUPERVISOR_STREAM_LEVEL1);
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_RUN);
    /* A third consecutive one trips. */
    assert_false(supervisor_on_level(&r->sup, 1, 13.6, 0, E2E_CRC_ERROR, r->now_us));
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_SAFE);
    assert_int_equal(r->out.safe_cause, CTRL_FAULT_E2E_LEVEL1);
    assert_int_equal(r->out.emcy.code, SUPERVISOR_EMCY_E2E_FAILURE);
    assert_int_equal(r->sup.stats.e2e_errors[SUPERVISOR_STREAM_LEVEL1], 5);
}

/* Defect 3 of issue 11: every second LEVEL2 frame corrupted used to give RUN with a warning only, because a
 * good frame reset the consecutive count. The leaky bucket (budget 10, leak 2 errors/s) trips it: 50
 * errors/s against a leak of 2/s reach the budget after about 11 errors, 0.21 s at 100 Hz. */
static void test_every_second_frame_corrupted_trips(void **state)
{
    rig_t *r = *state;
    to_run(r);
    r->send_level2 = false;
    int n = 0;
    for (; n < 1000 && r->out.state == SUPERVISOR_RUN; n++) {
        if (n % 2 == 0) {
            assert_true(supervisor_on_level(&r->sup, 2, 9.0, 0, E2E_OK, r->now_us));
        } else {
            assert_false(supervisor_on_level(&r->sup, 2, 9.0, 0, E2E_CRC_ERROR, r->now_us));
        }
        period(r, 0.0);
    }
    assert_int_equal(r->out.state, SUPERVISOR_SAFE);
    assert_int_equal(r->out.safe_cause, CTRL_FAULT_E2E_LEVEL2);
    assert_in_range(n, 20, 24);
    /* The cause is still present just after: the bucket drains at 2 errors/s, so a reset is refused... */
    r->send_level2 = true;
    tank_error_t err;
    assert_int_equal(supervisor_request_reset(&r->sup, r->now_us, &err), SUPERVISOR_ERR_FAULTS_PERSIST);
    assert_non_null(strstr(err.message, "E2E_LEVEL2"));
    /* ... and accepted once the errors stopped long enough. */
    periods(r, 100, 0.0);
    assert_int_equal(supervisor_request_reset(&r->sup, r->now_us, &err), SUPERVISOR_OK);
}

/* A rare error (1 in 100 frames, like CAN noise) drains faster than it fills: never a trip. */
static void test_rare_e2e_errors_never_trip(void **state)
{
    rig_t *r = *state;
    to_run(r);
    r->send_level1 = false;
    for (int n = 0; n < 60000; n++) {
        const e2e_verdict_t v = n % 100 == 50 ? E2E_CRC_ERROR : E2E_OK;
        (void)supervisor_on_level(&r->sup, 1, 13.6, 0, v, r->now_us);
        period(r, 0.0);
        assert_int_equal(r->out.state, SUPERVISOR_RUN);
    }
    assert_int_equal(r->sup.stats.e2e_errors[SUPERVISOR_STREAM_LEVEL1], 600);
}

/* A second sender on LEVEL2 (a duplicate node, or a forger computing our public CRC) sending right after
 * each genuine frame with the next counter: its frame is OK, the genuine one REPEATED. Two frames in one
 * period, one of them a sequence error: DUPLICATE_NODE after duplicate_limit such periods. */
static void test_forger_after_each_frame_is_a_duplicate_node(void **state)
{
    rig_t *r = *state;
    to_run(r);
    r->send_level2 = false;
    int n = 0;
    for (; n < 100 && r->out.state == SUPERVISOR_RUN; n++) {
        const bool genuine =
            supervisor_on_level(&r->sup, 2, 9.0, 0, n == 0 ? E2E_OK : E2E_REPEATED, r->now_us);
        assert_true(genuine == (n == 0));
        assert_true(supervisor_on_level(&r->sup, 2, 0.0, 0, E2E_OK, r->now_us)); /* the forger's */
        period(r, 0.0);
    }
    assert_int_equal(r->out.state, SUPERVISOR_SAFE);
    assert_true((r->out.fault_bits & CTRL_FAULT_DUPLICATE_NODE) != 0);
    /* The first period has no error; the buckets leak after each step, so the limit of 3 is reached in
     * the fourth interleaved period (40 ms). */
    assert_int_equal(n, 5);
}

/* Two senders with independent counters (a duplicate node): WRONG_SEQUENCE interleaved with OK. */
static void test_interleaved_wrong_sequence_is_a_duplicate_node(void **state)
{
    rig_t *r = *state;
    to_run(r);
    r->send_pump_fb = false;
    for (int n = 0; n < 4; n++) {
        assert_int_equal(r->out.state, SUPERVISOR_RUN);
        (void)supervisor_on_pump_fb(&r->sup, 0.0, 1, 0, E2E_OK, r->now_us);
        (void)supervisor_on_pump_fb(&r->sup, 0.0, 1, 0, E2E_WRONG_SEQUENCE, r->now_us);
        period(r, 0.0);
    }
    assert_int_equal(r->out.state, SUPERVISOR_SAFE);
    assert_int_equal(r->out.safe_cause, CTRL_FAULT_DUPLICATE_NODE);
}

/* Frame loss (one frame per period or fewer, a WRONG_SEQUENCE after two lost ones) is no duplicate. */
static void test_frame_loss_is_no_duplicate_node(void **state)
{
    rig_t *r = *state;
    to_run(r);
    r->send_level1 = false;
    for (int n = 0; n < 6000; n++) {
        /* 10 of 100 periods without a frame (10 % loss), the frame after two lost ones a WRONG_SEQUENCE
         * once a second (random 10 % loss gives about 0.9 per second; below the leak: no E2E trip). */
        const int k = n % 100;
        if (k % 10 != 5 && k != 24) {
            const e2e_verdict_t v = k == 26 ? E2E_WRONG_SEQUENCE : E2E_OK;
            (void)supervisor_on_level(&r->sup, 1, 13.6, 0, v, r->now_us);
        }
        period(r, 0.0);
        if (r->out.state != SUPERVISOR_RUN) {
            char names[128];
            fail_msg("period %d: %s", n, supervisor_fault_names(r->out.fault_bits, names, sizeof names));
        }
        assert_false((r->out.fault_bits & CTRL_FAULT_DUPLICATE_NODE) != 0);
    }
}

/* A forger that gets every counter right still adds frames: a stream with more than
 * max_frames_per_period frames per period over the rate window is a duplicate, even with no E2E error. */
static void test_stream_above_its_rate_is_a_duplicate_node(void **state)
{
    rig_t *r = *state;
    to_run(r);
    r->send_level1 = false;
    /* Nominal: 1.4 frames per period on average (a sensor slightly faster than the controller) passes. */
    for (int n = 0; n < 300; n++) {
        (void)supervisor_on_level(&r->sup, 1, 13.6, 0, E2E_OK, r->now_us);
        if (n % 5 < 2) {
            (void)supervisor_on_level(&r->sup, 1, 13.6, 0, E2E_OK, r->now_us);
        }
        period(r, 0.0);
        assert_int_equal(r->out.state, SUPERVISOR_RUN);
    }
    /* Two frames every period: tripped at the end of the next full window (at most two windows). */
    int n = 0;
    for (; n < 300 && r->out.state == SUPERVISOR_RUN; n++) {
        (void)supervisor_on_level(&r->sup, 1, 13.6, 0, E2E_OK, r->now_us);
        (void)supervisor_on_level(&r->sup, 1, 13.6, 0, E2E_OK, r->now_us);
        period(r, 0.0);
    }
    assert_int_equal(r->out.state, SUPERVISOR_SAFE);
    assert_int_equal(r->out.safe_cause, CTRL_FAULT_DUPLICATE_NODE);
    assert_in_range(n, 90, 201);
}

static void test_heartbeat_loss_trips(void **state)
{
    rig_t *r = *state;
    to_run(r);
    r->send_hb[SUPERVISOR_NODE_PUMP] = false;
    int n = 0;
    while (r->out.state == SUPERVISOR_RUN && n < 100) {
        period(r, 0.0);
        n++;
    }
    assert_int_equal(r->out.state, SUPERVISOR_SAFE);
    assert_int_equal(r->out.safe_cause, CTRL_FAULT_HB_PUMP);
    assert_int_equal(r->out.emcy.code, SUPERVISOR_EMCY_HEARTBEAT_TIMEOUT);
    /* Last heartbeat at 0 ms (to_run's first period); > 350 ms later: the period at 360 ms. */
    assert_int_equal(r->now_us - PERIOD_US, 360000u);
}

static void test_node_leaving_operational_trips(void **state)
{
    rig_t *r = *state;
    to_run(r);
    supervisor_on_heartbeat(&r->sup, SUPERVISOR_NODE_LEVEL1, 4, false, r->now_us); /* STOPPED */
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_SAFE);
    assert_int_equal(r->out.safe_cause, CTRL_FAULT_HB_LEVEL1);
}

/* The fake pump follows Tc dq/dt = u - q exactly (backward Euler, as the real drive within its
 * quantisation): no fault even for a large step, because the supervisor compares through the same lag. */
static void test_pump_following_its_lag_is_no_fault(void **state)
{
    rig_t *r = *state;
    to_run(r);
    double q = 0.0;
    for (int k = 0; k < 600; k++) {
        const double u = k < 300 ? 200.0 : 20.0;
        r->pump_flow_cm3s = q;
        period(r, u);
        q += 0.01 / (1.0 + 0.01) * (u - q);
        assert_int_equal(r->out.state, SUPERVISOR_RUN);
    }
    assert_int_equal(r->out.fault_bits & CTRL_FAULT_PUMP_FEEDBACK, 0);
}

static void test_dead_pump_is_a_feedback_fault(void **state)
{
    rig_t *r = *state;
    to_run(r);
    r->pump_flow_cm3s = 0.0; /* DEAD: delivers nothing */
    int n = 0;
    while (r->out.state == SUPERVISOR_RUN && n < 1000) {
        period(r, 100.0);
        n++;
    }
    assert_int_equal(r->out.state, SUPERVISOR_SAFE);
    assert_int_equal(r->out.safe_cause, CTRL_FAULT_PUMP_FEEDBACK);
    assert_int_equal(r->out.emcy.code, SUPERVISOR_EMCY_HARDWARE);
    /* The lagged command passes 10 cm^3/s after ~0.11 s; then fb_time = 1 s. */
    assert_true(n >= 110 && n <= 115);
}

static void test_pump_fault_bits_trip(void **state)
{
    rig_t *r = *state;
    to_run(r);
    r->pump_faults = SUPERVISOR_PUMP_FAULT_OVER_TEMP;
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_SAFE);
    assert_int_equal(r->out.safe_cause, CTRL_FAULT_PUMP_FAULT);
}

static void test_sensor_fault_trips(void **state)
{
    rig_t *r = *state;
    to_run(r);
    r->level_flags[0] = SUPERVISOR_LEVEL_SENSOR_FAULT;
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_SAFE);
    assert_int_equal(r->out.safe_cause, CTRL_FAULT_SENSOR1_FAULT);
    assert_int_equal(r->out.emcy.code, SUPERVISOR_EMCY_SENSOR);
}

static void test_high_high_interlock_with_hysteresis(void **state)
{
    rig_t *r = *state;
    to_run(r);
    r->h1_cm = 28.0;
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_RUN);
    assert_true(r->out.interlock);
    assert_false(r->out.pump_allowed);
    assert_int_equal(r->out.fault_bits, CTRL_FAULT_HIGH_HIGH);
    r->h1_cm = 27.1; /* below HH but not below HH - hysteresis: still held */
    periods(r, 10, 0.0);
    assert_true(r->out.interlock);
    r->h1_cm = 26.9;
    period(r, 0.0);
    assert_false(r->out.interlock);
    assert_true(r->out.pump_allowed);
    assert_int_equal(r->out.fault_bits, 0);
    /* Tank 2 over-range counts as high-high too. */
    r->level_flags[1] = SUPERVISOR_LEVEL_OVER_RANGE;
    period(r, 0.0);
    assert_true(r->out.interlock);
    r->level_flags[1] = 0;
    period(r, 0.0);
    assert_false(r->out.interlock);
}

static void test_high_high_persisting_goes_safe(void **state)
{
    rig_t *r = *state;
    to_run(r);
    r->h2_cm = 29.0;
    period(r, 0.0);
    const uint64_t since = r->now_us - PERIOD_US;
    while (r->out.state == SUPERVISOR_RUN) {
        period(r, 0.0);
    }
    assert_int_equal(r->now_us - PERIOD_US - since, 2000000u);
    assert_int_equal(r->out.safe_cause, CTRL_FAULT_HIGH_HIGH_PERSIST);
    assert_int_equal(r->out.emcy.code, SUPERVISOR_EMCY_LEVEL_HIGH_HIGH);
    assert_true((r->out.fault_bits & CTRL_FAULT_HIGH_HIGH) != 0);
}

static void test_low_low1_is_a_warning(void **state)
{
    rig_t *r = *state;
    to_run(r);
    r->h1_cm = 0.5;
    periods(r, 100, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_RUN);
    assert_true(r->out.pump_allowed);
    assert_int_equal(r->out.fault_bits, CTRL_FAULT_LOW_LOW1);
}

static void test_reset_refused_while_cause_persists_then_accepted(void **state)
{
    rig_t *r = *state;
    tank_error_t err;
    to_run(r);
    assert_int_equal(supervisor_request_reset(&r->sup, r->now_us, &err), SUPERVISOR_ERR_NOT_SAFE);
    assert_string_equal(err.message, "reset ignored: the controller is in RUN, not SAFE");
    r->send_level2 = false;
    r->send_hb[SUPERVISOR_NODE_LEVEL2] = false;
    periods(r, 40, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_SAFE);
    periods(r, 40, 0.0);
    assert_int_equal(supervisor_request_reset(&r->sup, r->now_us, &err), SUPERVISOR_ERR_FAULTS_PERSIST);
    assert_string_equal(
        err.message, "reset refused: faults persist: LEVEL2_TIMEOUT, HB_LEVEL2 (SAFE cause: LEVEL2_TIMEOUT)");
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_SAFE);
    /* The sensor comes back: the reset is accepted, queues an EMCY error reset and leads to WAIT, then RUN.
     */
    r->send_level2 = true;
    r->send_hb[SUPERVISOR_NODE_LEVEL2] = true;
    while (r->now_us % 100000u != 0) {
        period(r, 0.0);
    }
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_SAFE); /* never by itself */
    assert_int_equal(supervisor_request_reset(&r->sup, r->now_us, &err), SUPERVISOR_OK);
    assert_string_equal(err.message, "");
    assert_int_equal(supervisor_state(&r->sup), SUPERVISOR_WAIT_FOR_NODES);
    assert_int_equal(r->sup.safe_cause, 0);
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_RUN);
    assert_true(r->out.entered_run);
    assert_true(r->out.emcy.pending);
    assert_int_equal(r->out.emcy.code, SUPERVISOR_EMCY_NO_ERROR);
    assert_int_equal(r->out.safe_cause, 0);
    assert_int_equal(r->sup.stats.resets_refused, 2);
    assert_int_equal(r->sup.stats.resets_accepted, 1);
}

static void test_forced_trip_is_cleared_by_reset(void **state)
{
    rig_t *r = *state;
    to_run(r);
    supervisor_trip(&r->sup, CTRL_FAULT_ALGORITHM);
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_SAFE);
    assert_int_equal(r->out.safe_cause, CTRL_FAULT_ALGORITHM);
    assert_int_equal(r->out.emcy.code, SUPERVISOR_EMCY_SOFTWARE);
    assert_int_equal(supervisor_request_reset(&r->sup, r->now_us, NULL), SUPERVISOR_OK);
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_RUN);
}

static void test_lowest_bit_is_the_cause(void **state)
{
    rig_t *r = *state;
    to_run(r);
    r->pump_faults = SUPERVISOR_PUMP_FAULT_WATCHDOG;
    r->level_flags[1] = SUPERVISOR_LEVEL_SENSOR_FAULT;
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_SAFE);
    assert_int_equal(r->out.safe_cause, CTRL_FAULT_PUMP_FAULT);
    assert_int_equal(r->out.fault_bits, CTRL_FAULT_PUMP_FAULT | CTRL_FAULT_SENSOR2_FAULT);
}

/* A stall leaves the level frames stale: the timeouts appear in the same period as the STALL the node forces,
 * and the diagnosis, not its symptom, must be the cause (the lowest bit would be LEVEL1_TIMEOUT). */
static void test_forced_trip_is_the_cause_before_its_symptoms(void **state)
{
    rig_t *r = *state;
    to_run(r);
    r->send_level1 = r->send_level2 = false;
    r->now_us += 10u * 1000000u;
    supervisor_trip(&r->sup, CTRL_FAULT_STALL);
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_SAFE);
    assert_true((r->out.fault_bits & CTRL_FAULT_LEVEL1_TIMEOUT) != 0);
    assert_int_equal(r->out.safe_cause, CTRL_FAULT_STALL);
    assert_int_equal(r->out.emcy.info, CTRL_FAULT_STALL);
}

static void test_names(void **state)
{
    (void)state;
    char buf[128];
    assert_string_equal(supervisor_fault_names(CTRL_FAULT_HB_PUMP | CTRL_FAULT_TX_ERROR, buf, sizeof buf),
                        "HB_PUMP, TX_ERROR");
    assert_string_equal(supervisor_fault_names(0, buf, sizeof buf), "");
    assert_string_equal(supervisor_fault_names(1u << 31, buf, sizeof buf), "UNKNOWN");
    assert_string_equal(supervisor_state_name(SUPERVISOR_WAIT_FOR_NODES), "WAIT_FOR_NODES");
    assert_string_equal(supervisor_state_name((supervisor_state_t)9), "INVALID");
}

/* The independent high-high switch: TRIPPED in RUN is the trip HH_SWITCH with EMCY LEVEL_HIGH_HIGH, though
 * the level sensors read a normal 13.6 / 9 cm; the reset is refused while the switch is tripped. */
static void test_switch_trip_is_hh_switch(void **state)
{
    rig_t *r = *state;
    to_run(r);
    r->switch_state[0] = SUPERVISOR_SWITCH_TRIPPED;
    period(r, 50.0);
    assert_int_equal(r->out.state, SUPERVISOR_SAFE);
    assert_int_equal(r->out.safe_cause, CTRL_FAULT_HH_SWITCH);
    assert_false(r->out.pump_allowed);
    assert_true(r->out.emcy.pending);
    assert_int_equal(r->out.emcy.code, SUPERVISOR_EMCY_LEVEL_HIGH_HIGH);
    tank_error_t err;
    assert_int_equal(supervisor_request_reset(&r->sup, r->now_us, &err), SUPERVISOR_ERR_FAULTS_PERSIST);
    assert_non_null(strstr(err.message, "HH_SWITCH"));
    /* Released: the reset is accepted and RUN comes back. */
    r->switch_state[0] = SUPERVISOR_SWITCH_HEALTHY;
    period(r, 0.0);
    assert_int_equal(supervisor_request_reset(&r->sup, r->now_us, &err), SUPERVISOR_OK);
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_RUN);
}

/* A switch FAULT (wire break) is HH_SWITCH too, with EMCY SENSOR; a NotReady frame is not used. */
static void test_switch_fault_and_not_ready(void **state)
{
    rig_t *r = *state;
    r->switch_not_ready = true;
    periods(r, 20, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_WAIT_FOR_NODES);
    assert_int_equal(r->out.fault_bits, CTRL_FAULT_HH_SWITCH);
    r->switch_not_ready = false;
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_RUN);
    r->switch_state[1] = SUPERVISOR_SWITCH_FAULT;
    period(r, 0.0);
    assert_int_equal(r->out.state, SUPERVISOR_SAFE);
    assert_int_equal(r->out.safe_cause, CTRL_FAULT_HH_SWITCH);
    assert_int_equal(r->out.emcy.code, SUPERVISOR_EMCY_SENSOR);
}

/* The switch node falls silent: its frame stream times out after level_timeout (E2E_FAILURE); only its
 * heartbeat missing is HH_SWITCH after heartbeat_timeout (HEARTBEAT_TIMEOUT); a not-OPERATIONAL heartbeat
 * keeps the supervisor waiting. */
static void test_switch_silent_or_not_operational(void **state)
{
    rig_t *r = *state;
    to_run(r);
    r->send_switch = false;
    r->send_hb[SUPERVISOR_NODE_SWITCH] = false;
    const uint64_t t0 = r->now_us;
    while (r->out.state == SUPERVISOR_RUN) {
        period(r, 0.0);
    }
    assert_int_equal(r->out.safe_cause, CTRL_FAULT_HH_SWITCH);
    assert_int_equal(r->out.emcy.code, SUPERVISOR_EMCY_E2E_FAILURE);
    assert_true(r->now_us - t0 <= 200000u + 2u * PERIOD_US);

    rig_t fresh;
    memcpy(&fresh, r, sizeof fresh);
    const supervisor_config_t c = supervisor_fixture_config();
    assert_int_equal(supervisor_init(&fresh.sup, &c), SUPERVISOR_OK);
    fresh.now_us = 0;
    fresh.send_switch = true;
    fresh.send_hb[SUPERVISOR_NODE_SWITCH] = true;
    to_run(&fresh);
    fresh.send_hb[SUPERVISOR_NODE_SWITCH] = false;
    while (fresh.out.state == SUPERVISOR_RUN) {
        period(&fresh, 0.0);
    }
    assert_int_equal(fresh.out.safe_cause, CTRL_FAULT_HH_SWITCH);
    assert_int_equal(fresh.out.emcy.code, SUPERVISOR_EMCY_HEARTBEAT_TIMEOUT);
    /* The last switch heartbeat was at t = 0: SAFE in the first period more than 0.35 s later. */
    assert_true(fresh.now_us > 350000u && fresh.now_us <= 350000u + 2u * PERIOD_US);

    assert_int_equal(supervisor_init(&fresh.sup, &c), SUPERVISOR_OK);
    fresh.now_us = 0;
    fresh.send_hb[SUPERVISOR_NODE_SWITCH] = true;
    fresh.nmt[SUPERVISOR_NODE_SWITCH] = 127; /* pre-operational */
    periods(&fresh, 30, 0.0);
    assert_int_equal(fresh.out.state, SUPERVISOR_WAIT_FOR_NODES);
    assert_int_equal(fresh.out.fault_bits, CTRL_FAULT_HH_SWITCH);
}

/* A drive off its nominal model under a square-wave command: it delivers gain times the command through a
 * first-order lag of tc_s (the supervisor's filter is pump_lag_s = 1 s, gain 1), and reports that flow. */
typedef struct {
    double fb_lag_uncertainty, fb_gain_uncertainty; /* the supervisor's envelope */
    double tc_s, gain;                              /* the drive */
    double u_high_cm3s, u_low_cm3s;                 /* the command's two levels */
    int half_periods;                               /* periods at each level */
} off_drive_t;

/* Whether PUMP_FEEDBACK trips within 20 s of running the drive d (nothing else may trip). */
static bool off_drive_trips(const off_drive_t *d)
{
    rig_t r;
    supervisor_config_t c = supervisor_fixture_config();
    c.fb_lag_uncertainty = d->fb_lag_uncertainty;
    c.fb_gain_uncertainty = d->fb_gain_uncertainty;
    rig_start(&r, &c);
    to_run(&r);
    double q = 0.0;
    for (int k = 0; k < 2000; k++) {
        const double u = (k / d->half_periods) % 2 == 0 ? d->u_high_cm3s : d->u_low_cm3s;
        r.pump_flow_cm3s = q;
        period(&r, u);
        q += 0.01 / (d->tc_s + 0.01) * (d->gain * u - q);
        if (r.out.state != SUPERVISOR_RUN) {
            assert_int_equal(r.out.safe_cause, CTRL_FAULT_PUMP_FEEDBACK);
            return true;
        }
    }
    return false;
}

/* A drive whose lag is 20 % longer than pump.lag, under fast command changes (the fuzzy PID's): no
 * PUMP_FEEDBACK with the lag envelope (fb_lag_uncertainty 0.25); compared with the nominal lag alone it
 * trips (the first round's finding: the test of a 20 % lag error needed fb_tolerance = 150). */
static void test_pump_lag_within_its_uncertainty_is_no_fault(void **state)
{
    (void)state;
    off_drive_t slow = {
        .tc_s = 1.2, .gain = 1.0, .u_high_cm3s = 250.0, .u_low_cm3s = 0.0, .half_periods = 300};
    assert_true(off_drive_trips(&slow));
    slow.fb_lag_uncertainty = 0.25;
    assert_false(off_drive_trips(&slow));
}

/* A drive that delivers 0.8 times its command (a pump-gain error of the off-nominal plants): compared with
 * the lagged command alone it trips PUMP_FEEDBACK (the campaign's off-nominal rows went SAFE at 1.8 s),
 * within fb_gain_uncertainty 0.25 it does not; a dead drive still trips (below). */
static void test_pump_gain_within_its_uncertainty_is_no_fault(void **state)
{
    (void)state;
    off_drive_t weak = {.fb_lag_uncertainty = 0.25,
                        .tc_s = 1.0,
                        .gain = 0.8,
                        .u_high_cm3s = 120.0,
                        .u_low_cm3s = 60.0,
                        .half_periods = 500};
    assert_true(off_drive_trips(&weak));
    weak.fb_gain_uncertainty = 0.25;
    assert_false(off_drive_trips(&weak));
}

/* The envelope keeps the pump faults the check is for: a dead drive and one stuck at its flow. */
static void test_dead_and_stuck_pump_trip_with_the_lag_envelope(void **state)
{
    rig_t *r = *state;
    r->sup.cfg.fb_lag_uncertainty = 0.25;
    r->sup.cfg.fb_gain_uncertainty = 0.25;
    to_run(r);
    r->pump_flow_cm3s = 0.0; /* dead */
    int n = 0;
    while (r->out.state == SUPERVISOR_RUN && n < 1000) {
        period(r, 100.0);
        n++;
    }
    assert_int_equal(r->out.safe_cause, CTRL_FAULT_PUMP_FEEDBACK);
    assert_true(n <= 120);

    rig_t s;
    memset(&s, 0, sizeof s);
    s = *r;
    supervisor_config_t c = supervisor_fixture_config();
    c.fb_lag_uncertainty = 0.25;
    assert_int_equal(supervisor_init(&s.sup, &c), SUPERVISOR_OK);
    s.now_us = 0;
    s.pump_flow_cm3s = 95.64; /* stuck at the steady flow while the command goes to 200 */
    period(&s, 95.64);
    period(&s, 95.64);
    assert_int_equal(s.out.state, SUPERVISOR_RUN);
    n = 0;
    while (s.out.state == SUPERVISOR_RUN && n < 1000) {
        period(&s, 200.0);
        n++;
    }
    assert_int_equal(s.out.safe_cause, CTRL_FAULT_PUMP_FEEDBACK);
    assert_true(n <= 120);
}

/* Predictive high-high: H1 = 26.5 cm, below the 28 cm level, but 280 cm^3/s in the pump lag would carry it
 * past: the interlock engages now. The same level with the flow that holds it (q = outflow) does not, nor
 * with the prediction off (before: the interlock waited for 28 cm and H1 overshot by up to 1.1 cm). */
static bool interlock_at(bool predict, double h1_cm, double q_cm3s)
{
    rig_t r;
    supervisor_config_t c = supervisor_fixture_config();
    c.hh_predict = predict;
    c.hh_uncertainty = 0.25;
    c.area1_cm2 = 32.0;
    c.a1 = 14.3;
    c.a3 = 20.0;
    rig_start(&r, &c);
    r.h1_cm = h1_cm;
    r.pump_flow_cm3s = q_cm3s;
    periods(&r, 3, q_cm3s);
    return r.out.interlock;
}

static void test_predictive_high_high(void **state)
{
    (void)state;
    assert_true(interlock_at(true, 26.5, 280.0));
    assert_false(interlock_at(false, 26.5, 280.0));
    /* a1 sqrt(26.5) + a3 sqrt(17.5) = 157.3 cm^3/s holds H1: nothing left to fill with */
    assert_false(interlock_at(true, 26.5, 100.0));
    assert_false(interlock_at(true, 20.0, 280.0));
    assert_true(interlock_at(true, 28.0, 0.0));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_init_rejects_bad_config),
        cmocka_unit_test(test_pump_lag_within_its_uncertainty_is_no_fault),
        cmocka_unit_test(test_pump_gain_within_its_uncertainty_is_no_fault),
        cmocka_unit_test_setup(test_dead_and_stuck_pump_trip_with_the_lag_envelope, setup),
        cmocka_unit_test(test_predictive_high_high),
        cmocka_unit_test_setup(test_stays_waiting_without_nodes, setup),
        cmocka_unit_test_setup(test_wait_needs_every_node_and_stream, setup),
        cmocka_unit_test_setup(test_not_ready_sensor_blocks_run, setup),
        cmocka_unit_test_setup(test_level_timeout_trips_at_the_timeout, setup),
        cmocka_unit_test_setup(test_pump_fb_timeout_trips, setup),
        cmocka_unit_test_setup(test_stalled_controller_does_not_blame_the_pump, setup),
        cmocka_unit_test_setup(test_consecutive_e2e_errors_trip, setup),
        cmocka_unit_test_setup(test_every_second_frame_corrupted_trips, setup),
        cmocka_unit_test_setup(test_rare_e2e_errors_never_trip, setup),
        cmocka_unit_test_setup(test_forger_after_each_frame_is_a_duplicate_node, setup),
        cmocka_unit_test_setup(test_interleaved_wrong_sequence_is_a_duplicate_node, setup),
        cmocka_unit_test_setup(test_frame_loss_is_no_duplicate_node, setup),
        cmocka_unit_test_setup(test_stream_above_its_rate_is_a_duplicate_node, setup),
        cmocka_unit_test_setup(test_heartbeat_loss_trips, setup),
        cmocka_unit_test_setup(test_node_leaving_operational_trips, setup),
        cmocka_unit_test_setup(test_pump_following_its_lag_is_no_fault, setup),
        cmocka_unit_test_setup(test_dead_pump_is_a_feedback_fault, setup),
        cmocka_unit_test_setup(test_pump_fault_bits_trip, setup),
        cmocka_unit_test_setup(test_sensor_fault_trips, setup),
        cmocka_unit_test_setup(test_high_high_interlock_with_hysteresis, setup),
        cmocka_unit_test_setup(test_high_high_persisting_goes_safe, setup),
        cmocka_unit_test_setup(test_low_low1_is_a_warning, setup),
        cmocka_unit_test_setup(test_reset_refused_while_cause_persists_then_accepted, setup),
        cmocka_unit_test_setup(test_forced_trip_is_cleared_by_reset, setup),
        cmocka_unit_test_setup(test_lowest_bit_is_the_cause, setup),
        cmocka_unit_test_setup(test_forced_trip_is_the_cause_before_its_symptoms, setup),
        cmocka_unit_test_setup(test_switch_trip_is_hh_switch, setup),
        cmocka_unit_test_setup(test_switch_fault_and_not_ready, setup),
        cmocka_unit_test_setup(test_switch_silent_or_not_operational, setup),
        cmocka_unit_test(test_names),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
