/* Command following, drive watchdog, feedback and injected faults of pump_node. */
#include "test_util.h"

#include "pump_node.h"

#define MS 1000u

static void init_default(pump_node_t *p)
{
    const pump_node_config_t cfg = {.watchdog_s = 0.5, .qmax_cm3s = 300.0, .gain = 1.0};
    assert_int_equal(pump_node_init(p, &cfg), PUMP_NODE_OK);
}

static void test_config_errors(void **state)
{
    (void)state;
    pump_node_t p;
    pump_node_config_t cfg = {.watchdog_s = 0.0, .qmax_cm3s = 300.0, .gain = 1.0};
    assert_int_equal(pump_node_init(&p, &cfg), PUMP_NODE_ERR_WATCHDOG);
    cfg.watchdog_s = 0.5;
    cfg.qmax_cm3s = -1.0;
    assert_int_equal(pump_node_init(&p, &cfg), PUMP_NODE_ERR_QMAX);
    cfg.qmax_cm3s = 300.0;
    cfg.gain = 0.0;
    assert_int_equal(pump_node_init(&p, &cfg), PUMP_NODE_ERR_GAIN);
    /* An off-nominal drive delivers gain times the command, up to its limit. */
    cfg.gain = 1.2;
    assert_int_equal(pump_node_init(&p, &cfg), PUMP_NODE_OK);
    assert_int_equal(pump_node_command(&p, 0, 100.0, true, PUMP_NODE_MODE_AUTO), PUMP_NODE_OK);
    assert_double_near(pump_node_qc(&p), 120.0, 1e-12);
    assert_int_equal(pump_node_command(&p, 0, 290.0, true, PUMP_NODE_MODE_AUTO), PUMP_NODE_OK);
    assert_double_near(pump_node_qc(&p), 300.0, 0.0);
    assert_string_equal(pump_node_strerror(PUMP_NODE_ERR_WATCHDOG), "watchdog time must be in [0.001, 60] s");
}

static void test_follows_valid_commands(void **state)
{
    (void)state;
    pump_node_t p;
    init_default(&p);
    /* Nothing commanded yet: no flow, not enabled, and the watchdog is not armed. */
    assert_int_equal(pump_node_update(&p, 5000 * MS), PUMP_NODE_EVENT_NONE);
    assert_double_near(pump_node_qc(&p), 0.0, 0.0);
    assert_int_equal(pump_node_command(&p, 0, 95.64, true, 0), PUMP_NODE_OK);
    assert_double_near(pump_node_qc(&p), 95.64, 0.0);
    assert_int_equal(pump_node_command(&p, 10 * MS, 400.0, true, 0), PUMP_NODE_OK);
    assert_double_near(pump_node_qc(&p), 300.0, 0.0);
    assert_int_equal(pump_node_command(&p, 20 * MS, -5.0, true, 0), PUMP_NODE_OK);
    assert_double_near(pump_node_qc(&p), 0.0, 0.0);
    assert_int_equal(pump_node_command(&p, 30 * MS, 50.0, false, 0), PUMP_NODE_OK);
    assert_double_near(pump_node_qc(&p), 0.0, 0.0);
    assert_int_equal(pump_node_command(&p, 40 * MS, NAN, true, 0), PUMP_NODE_ERR_COMMAND);
    assert_double_near(pump_node_qc(&p), 0.0, 0.0);
    assert_int_equal(pump_node_command(&p, 50 * MS, 70.0, true, 2), PUMP_NODE_ERR_COMMAND);
    assert_double_near(pump_node_qc(&p), 0.0, 0.0);
    assert_int_equal(p.valid_commands, 4);
    /* SAFE: enabled but the flow command is ignored. */
    assert_int_equal(pump_node_command(&p, 60 * MS, 70.0, true, PUMP_NODE_MODE_SAFE), PUMP_NODE_OK);
    assert_double_near(pump_node_qc(&p), 0.0, 0.0);
    pump_node_feedback_t fb;
    pump_node_feedback(&p, 3.0, &fb);
    assert_false(fb.enabled);
    assert_false(fb.running);
    assert_int_equal(pump_node_command(&p, 70 * MS, 70.0, true, PUMP_NODE_MODE_AUTO), PUMP_NODE_OK);
    assert_double_near(pump_node_qc(&p), 70.0, 0.0);
}

static void test_watchdog_trip_and_recovery(void **state)
{
    (void)state;
    pump_node_t p;
    init_default(&p);
    assert_int_equal(pump_node_command(&p, 100 * MS, 80.0, true, 0), PUMP_NODE_OK);
    assert_int_equal(pump_node_update(&p, 599 * MS), PUMP_NODE_EVENT_NONE);
    assert_double_near(pump_node_qc(&p), 80.0, 0.0);
    assert_int_equal(pump_node_update(&p, 600 * MS), PUMP_NODE_EVENT_WATCHDOG_TRIP);
    assert_double_near(pump_node_qc(&p), 0.0, 0.0);
    pump_node_feedback_t fb;
    pump_node_feedback(&p, 40.0, &fb);
    assert_true(fb.watchdog_tripped);
    assert_false(fb.enabled);
    assert_false(fb.running);
    assert_double_near(fb.flow_cm3s, 40.0, 0.0);
    /* A trip is reported once. */
    assert_int_equal(pump_node_update(&p, 700 * MS), PUMP_NODE_EVENT_NONE);
    assert_int_equal(p.watchdog_trips, 1);
    /* The next valid command clears it. */
    assert_int_equal(pump_node_command(&p, 710 * MS, 60.0, true, 0), PUMP_NODE_OK);
    assert_double_near(pump_node_qc(&p), 60.0, 0.0);
    assert_int_equal(pump_node_update(&p, 710 * MS), PUMP_NODE_EVENT_WATCHDOG_CLEAR);
    pump_node_feedback(&p, 60.0, &fb);
    assert_false(fb.watchdog_tripped);
    assert_true(fb.enabled);
    assert_true(fb.running);
    /* Commands arriving in time keep it quiet. */
    for (unsigned k = 1; k <= 100; ++k) {
        assert_int_equal(pump_node_command(&p, (710 + 400 * k) * MS, 60.0, true, 0), PUMP_NODE_OK);
        assert_int_equal(pump_node_update(&p, (710 + 400 * k + 399) * MS), PUMP_NODE_EVENT_NONE);
    }
}

static void test_fault_stuck(void **state)
{
    (void)state;
    pump_node_t p;
    init_default(&p);
    assert_int_equal(pump_node_command(&p, 0, 120.0, true, 0), PUMP_NODE_OK);
    assert_int_equal(pump_node_set_fault(&p, PUMP_NODE_FAULT_STUCK, 110.0), PUMP_NODE_OK);
    assert_int_equal(pump_node_command(&p, 10 * MS, 10.0, true, 0), PUMP_NODE_OK);
    assert_double_near(pump_node_qc(&p), 110.0, 0.0);
    /* Even the watchdog does not stop a stuck drive. */
    assert_int_equal(pump_node_update(&p, 1000 * MS), PUMP_NODE_EVENT_WATCHDOG_TRIP);
    assert_double_near(pump_node_qc(&p), 110.0, 0.0);
    pump_node_feedback_t fb;
    pump_node_feedback(&p, 110.0, &fb);
    assert_true(fb.running);
    assert_int_equal(fb.fault, PUMP_NODE_FAULT_STUCK);
    assert_int_equal(pump_node_set_fault(&p, PUMP_NODE_FAULT_NONE, 110.0), PUMP_NODE_OK);
    assert_int_equal(pump_node_command(&p, 1010 * MS, 10.0, true, 0), PUMP_NODE_OK);
    assert_double_near(pump_node_qc(&p), 10.0, 0.0);
    assert_int_equal(pump_node_set_fault(&p, (pump_node_fault_t)7, 0.0), PUMP_NODE_ERR_FAULT);
}

static void test_fault_dead(void **state)
{
    (void)state;
    pump_node_t p;
    init_default(&p);
    assert_int_equal(pump_node_command(&p, 0, 120.0, true, 0), PUMP_NODE_OK);
    assert_int_equal(pump_node_set_fault(&p, PUMP_NODE_FAULT_DEAD, 120.0), PUMP_NODE_OK);
    assert_double_near(pump_node_qc(&p), 0.0, 0.0);
    pump_node_feedback_t fb;
    pump_node_feedback(&p, 0.0, &fb);
    assert_true(fb.running);
    assert_true(fb.enabled);
    assert_double_near(fb.flow_cm3s, 0.0, 0.0);
    assert_string_equal(pump_node_fault_name(PUMP_NODE_FAULT_DEAD), "dead");
}

/* Runaway: the command plus the excess, up to qmax; disable, SAFE and the watchdog still stop it. */
static void test_fault_runaway(void **state)
{
    (void)state;
    pump_node_t p;
    init_default(&p);
    assert_int_equal(pump_node_set_fault_magnitude(&p, -1.0), PUMP_NODE_ERR_FAULT);
    assert_int_equal(pump_node_set_fault_magnitude(&p, 60.0), PUMP_NODE_OK);
    assert_int_equal(pump_node_command(&p, 0, 100.0, true, PUMP_NODE_MODE_AUTO), PUMP_NODE_OK);
    assert_int_equal(pump_node_set_fault(&p, PUMP_NODE_FAULT_RUNAWAY, 100.0), PUMP_NODE_OK);
    assert_double_near(pump_node_qc(&p), 160.0, 0.0);
    assert_int_equal(pump_node_command(&p, 10 * MS, 280.0, true, PUMP_NODE_MODE_AUTO), PUMP_NODE_OK);
    assert_double_near(pump_node_qc(&p), 300.0, 0.0);
    assert_int_equal(pump_node_command(&p, 20 * MS, 280.0, true, PUMP_NODE_MODE_SAFE), PUMP_NODE_OK);
    assert_double_near(pump_node_qc(&p), 0.0, 0.0);
    assert_int_equal(pump_node_command(&p, 30 * MS, 50.0, true, PUMP_NODE_MODE_AUTO), PUMP_NODE_OK);
    assert_int_equal(pump_node_update(&p, 600 * MS), PUMP_NODE_EVENT_WATCHDOG_TRIP);
    assert_double_near(pump_node_qc(&p), 0.0, 0.0);
    assert_double_near(pump_node_reverse_cm3s(&p), 0.0, 0.0);
    assert_string_equal(pump_node_fault_name(PUMP_NODE_FAULT_RUNAWAY), "runaway");
}

/* Reversed: nothing forward, the command drawn out of tank 1 instead; only while the drive follows. */
static void test_fault_reversed(void **state)
{
    (void)state;
    pump_node_t p;
    init_default(&p);
    assert_int_equal(pump_node_command(&p, 0, 120.0, true, PUMP_NODE_MODE_AUTO), PUMP_NODE_OK);
    assert_double_near(pump_node_reverse_cm3s(&p), 0.0, 0.0);
    assert_int_equal(pump_node_set_fault(&p, PUMP_NODE_FAULT_REVERSED, 120.0), PUMP_NODE_OK);
    assert_double_near(pump_node_qc(&p), 0.0, 0.0);
    assert_double_near(pump_node_reverse_cm3s(&p), 120.0, 0.0);
    pump_node_feedback_t fb;
    pump_node_feedback(&p, 0.0, &fb);
    assert_true(fb.running);
    assert_int_equal(pump_node_command(&p, 10 * MS, 120.0, false, PUMP_NODE_MODE_AUTO), PUMP_NODE_OK);
    assert_double_near(pump_node_reverse_cm3s(&p), 0.0, 0.0);
    assert_string_equal(pump_node_fault_name(PUMP_NODE_FAULT_REVERSED), "reversed");
}

/* The hard-wired high-high trip: while the input is open the flow command is 0 whatever is commanded,
 * even with a stuck drive; the feedback says interlocked and not running. */
static void test_interlock_forces_off(void **state)
{
    (void)state;
    pump_node_t p;
    init_default(&p);
    assert_int_equal(pump_node_command(&p, 0, 300.0, true, PUMP_NODE_MODE_AUTO), PUMP_NODE_OK);
    assert_double_near(pump_node_qc(&p), 300.0, 0.0);
    pump_node_set_interlock(&p, true);
    assert_true(pump_node_interlocked(&p));
    assert_double_near(pump_node_qc(&p), 0.0, 0.0);
    assert_int_equal(pump_node_command(&p, 10 * MS, 300.0, true, PUMP_NODE_MODE_AUTO), PUMP_NODE_OK);
    assert_double_near(pump_node_qc(&p), 0.0, 0.0);
    pump_node_feedback_t fb;
    pump_node_feedback(&p, 120.0, &fb);
    assert_true(fb.interlocked);
    assert_false(fb.running);
    assert_false(fb.enabled);
    assert_double_near(fb.flow_cm3s, 120.0, 0.0); /* the flow meter still sees the run-down */
    /* A stuck drive (speed control broken) is still stopped: the enable is below it. */
    assert_int_equal(pump_node_set_fault(&p, PUMP_NODE_FAULT_STUCK, 250.0), PUMP_NODE_OK);
    assert_double_near(pump_node_qc(&p), 0.0, 0.0);
    pump_node_feedback(&p, 0.0, &fb);
    assert_false(fb.running);
    assert_int_equal(pump_node_set_fault(&p, PUMP_NODE_FAULT_NONE, 0.0), PUMP_NODE_OK);
    /* Opening an open input is one trip. */
    pump_node_set_interlock(&p, true);
    assert_int_equal(p.interlock_trips, 1);
}

/* Restart rule: released, the drive stays off under a flow command; only a no-flow command after the
 * release (flow 0, enable off or mode SAFE) re-arms it; a no-flow command while still tripped does not. */
static void test_interlock_restart_rule(void **state)
{
    (void)state;
    const struct {
        double flow;
        bool enable;
        uint8_t mode;
    } zero[] = {{0.0, true, PUMP_NODE_MODE_AUTO},
                {50.0, false, PUMP_NODE_MODE_AUTO},
                {50.0, true, PUMP_NODE_MODE_SAFE}};
    for (size_t z = 0; z < sizeof zero / sizeof zero[0]; ++z) {
        pump_node_t p;
        init_default(&p);
        assert_int_equal(pump_node_command(&p, 0, 300.0, true, PUMP_NODE_MODE_AUTO), PUMP_NODE_OK);
        pump_node_set_interlock(&p, true);
        /* A no-flow command while tripped does not count. */
        assert_int_equal(pump_node_command(&p, 10 * MS, zero[z].flow, zero[z].enable, zero[z].mode),
                         PUMP_NODE_OK);
        pump_node_set_interlock(&p, false);
        assert_true(pump_node_interlocked(&p));
        /* Released, commanded 300 forever: stays off. */
        for (unsigned k = 0; k < 100; ++k) {
            assert_int_equal(pump_node_command(&p, (20 + k) * MS, 300.0, true, PUMP_NODE_MODE_AUTO),
                             PUMP_NODE_OK);
            assert_double_near(pump_node_qc(&p), 0.0, 0.0);
        }
        pump_node_feedback_t fb;
        pump_node_feedback(&p, 0.0, &fb);
        assert_true(fb.interlocked);
        /* One no-flow command after the release: the drive follows again. */
        assert_int_equal(pump_node_command(&p, 200 * MS, zero[z].flow, zero[z].enable, zero[z].mode),
                         PUMP_NODE_OK);
        assert_false(pump_node_interlocked(&p));
        assert_int_equal(pump_node_command(&p, 210 * MS, 120.0, true, PUMP_NODE_MODE_AUTO), PUMP_NODE_OK);
        assert_double_near(pump_node_qc(&p), 120.0, 0.0);
        pump_node_feedback(&p, 0.0, &fb);
        assert_false(fb.interlocked);
        assert_true(fb.running);
    }
}

/* A pump curve and a dead band: no flow below the band, the curve interpolated above, the ends held. */
static void test_curve_and_dead_band(void **state)
{
    (void)state;
    pump_node_config_t cfg = {.watchdog_s = 0.5,
                              .qmax_cm3s = 300.0,
                              .gain = 1.0,
                              .dead_band_cm3s = 20.0,
                              .curve_n = 3,
                              .curve_cmd_cm3s = {10.0, 100.0, 250.0},
                              .curve_flow_cm3s = {0.0, 80.0, 230.0}};
    pump_node_t p;
    assert_int_equal(pump_node_init(&p, &cfg), PUMP_NODE_OK);
    const struct {
        double cmd, flow;
    } cases[] = {{0.0, 0.0},    {19.99, 0.0},   {20.0, 80.0 / 9.0}, {55.0, 40.0},
                 {100.0, 80.0}, {175.0, 155.0}, {250.0, 230.0},     {300.0, 230.0}};
    for (size_t i = 0; i < sizeof(cases) / sizeof(cases[0]); ++i) {
        assert_int_equal(pump_node_command(&p, i * 10u * MS, cases[i].cmd, true, PUMP_NODE_MODE_AUTO),
                         PUMP_NODE_OK);
        assert_double_near(pump_node_qc(&p), cases[i].flow, 1e-12);
        assert_double_near(pump_node_delivered_cm3s(&cfg, cases[i].cmd), cases[i].flow, 1e-12);
    }
    /* The gain scales the curve; the drive limit still caps it. */
    cfg.gain = 1.5;
    assert_int_equal(pump_node_init(&p, &cfg), PUMP_NODE_OK);
    assert_double_near(pump_node_delivered_cm3s(&cfg, 100.0), 120.0, 1e-12);
    assert_double_near(pump_node_delivered_cm3s(&cfg, 250.0), 300.0, 0.0);
    /* The ideal curve through (0, 0) and (300, 300) gives the command bit for bit (nominal runs). */
    const pump_node_config_t ideal = {.watchdog_s = 0.5,
                                      .qmax_cm3s = 300.0,
                                      .gain = 1.0,
                                      .curve_n = 2,
                                      .curve_cmd_cm3s = {0.0, 300.0},
                                      .curve_flow_cm3s = {0.0, 300.0}};
    for (double q = 0.0; q <= 300.0; q += 0.37) {
        const double got = pump_node_delivered_cm3s(&ideal, q);
        assert_memory_equal(&got, &q, sizeof q);
    }
}

static void test_curve_errors(void **state)
{
    (void)state;
    pump_node_t p;
    pump_node_config_t cfg = {.watchdog_s = 0.5, .qmax_cm3s = 300.0, .gain = 1.0, .curve_n = 1};
    assert_int_equal(pump_node_init(&p, &cfg), PUMP_NODE_ERR_CURVE);
    cfg.curve_n = PUMP_NODE_CURVE_MAX + 1u;
    assert_int_equal(pump_node_init(&p, &cfg), PUMP_NODE_ERR_CURVE);
    cfg.curve_n = 2;
    cfg.curve_cmd_cm3s[0] = 100.0;
    cfg.curve_cmd_cm3s[1] = 100.0; /* not increasing */
    cfg.curve_flow_cm3s[1] = 100.0;
    assert_int_equal(pump_node_init(&p, &cfg), PUMP_NODE_ERR_CURVE);
    cfg.curve_cmd_cm3s[1] = 200.0;
    cfg.curve_flow_cm3s[0] = 150.0; /* decreasing flow */
    assert_int_equal(pump_node_init(&p, &cfg), PUMP_NODE_ERR_CURVE);
    cfg.curve_flow_cm3s[0] = 0.0;
    cfg.curve_flow_cm3s[1] = 301.0; /* above the frame's range */
    assert_int_equal(pump_node_init(&p, &cfg), PUMP_NODE_ERR_CURVE);
    cfg.curve_flow_cm3s[1] = NAN;
    assert_int_equal(pump_node_init(&p, &cfg), PUMP_NODE_ERR_CURVE);
    cfg.curve_flow_cm3s[1] = 190.0;
    assert_int_equal(pump_node_init(&p, &cfg), PUMP_NODE_OK);
    cfg.dead_band_cm3s = -1.0;
    assert_int_equal(pump_node_init(&p, &cfg), PUMP_NODE_ERR_DEAD_BAND);
    assert_string_equal(pump_node_strerror(PUMP_NODE_ERR_DEAD_BAND),
                        "pump dead band must be in [0, 300] cm^3/s");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_config_errors),
        cmocka_unit_test(test_curve_and_dead_band),
        cmocka_unit_test(test_curve_errors),
        cmocka_unit_test(test_follows_valid_commands),
        cmocka_unit_test(test_watchdog_trip_and_recovery),
        cmocka_unit_test(test_fault_stuck),
        cmocka_unit_test(test_fault_dead),
        cmocka_unit_test(test_fault_runaway),
        cmocka_unit_test(test_fault_reversed),
        cmocka_unit_test(test_interlock_forces_off),
        cmocka_unit_test(test_interlock_restart_rule),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
