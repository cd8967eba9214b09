/* The CANopen CiA 401 master: COB-ID collisions, the start-up sequence, SDO aborts and timeouts, NE 43,
 * heartbeat loss, the output; and the master against the emulator's module (cia401_node), frame for frame. */
#include "test_util.h"

#include <string.h>

#include "canopen_master.h"
#include "cia401_node.h"
#include "controller.h"
#include "controller_config.h"
#include "rig.h"

#define NODE 32u
#define PERIOD_US 10000u

static canopen_master_t master;
static cia401_node_t module;
/* The lines logged since the last start_master, one after the other. */
static char last_log[8 * CANOPEN_MASTER_LOG_MAX];

static void capture_log(void *user, const char *line)
{
    (void)user;
    const size_t used = strlen(last_log);
    if (used + 1u < sizeof last_log) {
        (void)snprintf(last_log + used, sizeof last_log - used, "%s\n", line);
    }
}

static canopen_master_config_t config(void)
{
    canopen_master_config_t c = {
        .node_id = NODE,
        .master_node_id = 1,
        .heartbeat_ms = 100,
        .consumer_ms = 1250,
        .master_heartbeat_us = CONTROLLER_HEARTBEAT_US,
        .heartbeat_timeout_us = 350000u,
        .sdo_timeout_us = 100000u,
        .boot_wait_us = 100000u,
        .retry_us = 1000000u,
        .ai_raw_4ma = 4000.0,
        .ai_raw_20ma = 20000.0,
        .level = {{4.0, 0.0, 20.0, 50.0}, {4.0, 0.0, 20.0, 50.0}},
        .ao_raw_zero = 0.0,
        .ao_raw_full = 30000.0,
        .ao_flow_full_cm3s = 300.0,
        .pump_lag_s = 0.1,
        .period_s = 0.01,
        .log = capture_log,
    };
    return c;
}

static struct can_frame frame_of(canid_t id, uint8_t dlc, const uint8_t *data)
{
    struct can_frame f;
    memset(&f, 0, sizeof f);
    f.can_id = id;
    f.can_dlc = dlc;
    memcpy(f.data, data, dlc);
    return f;
}

static void test_node_id_collisions(void **state)
{
    (void)state;
    tank_error_t err;
    /* Node 16's EMCY is 0x090, the DBC's LEVEL_SWITCH. */
    assert_int_equal(canopen_master_check_node_id(16, &err), CANOPEN_MASTER_ERR_CONFIG);
    assert_non_null(strstr(err.message, "0x090 is the DBC's LEVEL_SWITCH"));
    assert_non_null(strstr(err.message, "cia401.node_id = 16"));
    /* Nodes 1..6 are ours: their EMCY and heartbeat IDs are taken. */
    for (unsigned n = 1; n <= 6; n++) {
        assert_int_equal(canopen_master_check_node_id(n, &err), CANOPEN_MASTER_ERR_CONFIG);
    }
    assert_int_equal(canopen_master_check_node_id(0, &err), CANOPEN_MASTER_ERR_CONFIG);
    assert_int_equal(canopen_master_check_node_id(128, &err), CANOPEN_MASTER_ERR_CONFIG);
    /* Every other node id has all six COB-IDs free of the DBC. */
    for (unsigned n = 7; n <= 127; n++) {
        if (n != 16) {
            assert_int_equal(canopen_master_check_node_id(n, &err), CANOPEN_MASTER_OK);
        }
    }
    canopen_master_config_t c = config();
    c.heartbeat_ms = 400; /* not below the 350 ms timeout */
    assert_int_equal(canopen_master_init(&master, &c, 0, &err), CANOPEN_MASTER_ERR_CONFIG);
    assert_non_null(strstr(err.message, "cia401.heartbeat"));
}

/* Answers the request in flight with a confirmation (or the abort code if abort_code != 0). */
static void answer_sdo(uint32_t abort_code, uint64_t now_us)
{
    struct can_frame req;
    assert_true(canopen_master_pop(&master, &req));
    assert_int_equal(req.can_id, 0x600u + NODE);
    uint8_t d[8] = {abort_code != 0u ? 0x80 : 0x60, req.data[1], req.data[2], req.data[3], 0, 0, 0, 0};
    for (unsigned b = 0; b < 4u; b++) {
        d[4 + b] = (uint8_t)(abort_code >> (8u * b));
    }
    const struct can_frame ans = frame_of(0x580u + NODE, 8u, d);
    canopen_input_t in;
    canopen_master_on_frame(&master, &ans, now_us, &in);
    assert_int_equal(in.kind, CANOPEN_INPUT_NONE);
}

static void boot_up(uint64_t now_us)
{
    const uint8_t zero = 0;
    const struct can_frame f = frame_of(0x700u + NODE, 1u, &zero);
    canopen_input_t in;
    canopen_master_on_frame(&master, &f, now_us, &in);
    assert_int_equal(in.kind, CANOPEN_INPUT_HEARTBEAT);
    assert_int_equal(in.nmt_state, 0);
}

static void start_master(void)
{
    last_log[0] = '\0';
    const canopen_master_config_t c = config();
    tank_error_t err;
    assert_int_equal(canopen_master_init(&master, &c, 0, &err), CANOPEN_MASTER_OK);
    struct can_frame f;
    assert_true(canopen_master_pop(&master, &f));
    assert_int_equal(f.can_id, 0x000u);
    assert_int_equal(f.data[0], 0x82); /* reset communication */
    assert_int_equal(f.data[1], NODE);
    assert_false(canopen_master_pop(&master, &f));
}

static void test_startup_sequence(void **state)
{
    (void)state;
    start_master();
    canopen_master_tick(&master, 50000u);
    assert_int_equal(canopen_master_state(&master), CANOPEN_MASTER_RESETTING);
    boot_up(60000u);
    assert_int_equal(canopen_master_state(&master), CANOPEN_MASTER_CONFIGURING);
    canopen_sdo_write_t seq[CANOPEN_MASTER_SDO_MAX];
    const canopen_master_config_t c = config();
    const size_t n = canopen_master_sdo_sequence(&c, seq, CANOPEN_MASTER_SDO_MAX);
    assert_int_equal(n, 18);
    /* The first write: heartbeat producer 100 ms, 2 bytes (command 0x2B). */
    assert_int_equal(master.txq[master.tx_head].data[0], 0x2B);
    assert_int_equal(master.txq[master.tx_head].data[1], 0x17);
    assert_int_equal(master.txq[master.tx_head].data[2], 0x10);
    assert_int_equal(master.txq[master.tx_head].data[4], 100);
    for (size_t i = 0; i < n; i++) {
        answer_sdo(0, 60000u);
    }
    struct can_frame f;
    assert_true(canopen_master_pop(&master, &f));
    assert_int_equal(f.can_id, 0x000u);
    assert_int_equal(f.data[0], 0x01); /* start */
    assert_int_equal(canopen_master_state(&master), CANOPEN_MASTER_OPERATIONAL);
    assert_int_equal(canopen_master_stats(&master)->sdo_writes, n);
    /* No boot-up at all: configuration starts after boot_wait. */
    start_master();
    canopen_master_tick(&master, 100000u);
    assert_int_equal(canopen_master_state(&master), CANOPEN_MASTER_CONFIGURING);
    assert_non_null(strstr(last_log, "no boot-up"));
}

static void test_abort_and_timeout(void **state)
{
    (void)state;
    start_master();
    boot_up(0);
    answer_sdo(0, 0);
    answer_sdo(0x06020000u, 0); /* the second write (0x1800 sub 1) refused */
    assert_int_equal(canopen_master_state(&master), CANOPEN_MASTER_FAILED);
    assert_int_equal(canopen_master_stats(&master)->sdo_aborts, 1);
    assert_int_equal(canopen_master_stats(&master)->last_abort_code, 0x06020000u);
    assert_non_null(strstr(last_log, "0x1800 sub 1"));
    assert_non_null(strstr(last_log, "abort 0x06020000 (object does not exist in the object dictionary)"));
    struct can_frame f;
    canopen_master_tick(&master, 999999u);
    assert_false(canopen_master_pop(&master, &f));
    canopen_master_tick(&master, 1000000u); /* retry: reset again */
    assert_true(canopen_master_pop(&master, &f));
    assert_int_equal(f.data[0], 0x82);
    assert_int_equal(canopen_master_stats(&master)->resets, 2);
    /* No answer: SDO timeout. */
    boot_up(1000000u);
    assert_true(canopen_master_pop(&master, &f));
    canopen_master_tick(&master, 1099999u);
    assert_int_equal(canopen_master_state(&master), CANOPEN_MASTER_CONFIGURING);
    canopen_master_tick(&master, 1100000u);
    assert_int_equal(canopen_master_state(&master), CANOPEN_MASTER_FAILED);
    assert_int_equal(canopen_master_stats(&master)->sdo_timeouts, 1);
    assert_non_null(strstr(last_log, "no answer to the SDO write 0x1017 sub 0"));
}

static void operational(void)
{
    start_master();
    boot_up(0);
    for (size_t i = 0; i < master.n_sdo; i++) {
        answer_sdo(0, 0);
    }
    struct can_frame f;
    assert_true(canopen_master_pop(&master, &f));
    assert_int_equal(canopen_master_state(&master), CANOPEN_MASTER_OPERATIONAL);
}

static canopen_input_t tpdo(int16_t ai1, int16_t ai2, uint8_t di)
{
    const uint8_t d[5] = {(uint8_t)((uint16_t)ai1 & 0xFFu), (uint8_t)((uint16_t)ai1 >> 8),
                          (uint8_t)((uint16_t)ai2 & 0xFFu), (uint8_t)((uint16_t)ai2 >> 8), di};
    const struct can_frame f = frame_of(0x180u + NODE, 5u, d);
    canopen_input_t in;
    canopen_master_on_frame(&master, &f, 0, &in);
    return in;
}

static void test_ne43_inputs(void **state)
{
    (void)state;
    operational();
    canopen_master_on_sync(&master, 77);
    canopen_input_t in = tpdo(12000, 4000, 0x01);
    assert_int_equal(in.kind, CANOPEN_INPUT_PDO);
    assert_double_near(in.current_ma[0], 12.0, 1e-12);
    assert_double_near(in.level_cm[0], 25.0, 1e-12);
    assert_int_equal(in.level_flags[0], 0);
    assert_double_near(in.level_cm[1], 0.0, 1e-12);
    assert_int_equal(in.level_flags[1], 0);
    assert_int_equal(in.switch_state[0], RIG_SWITCH_HEALTHY);
    assert_int_equal(in.switch_state[1], RIG_SWITCH_TRIPPED); /* an open contact or a broken wire */
    assert_int_equal(in.sync_echo, 77);
    const struct {
        int16_t raw;
        double level_cm;
        uint8_t flags;
    } cases[] = {
        {3599, 0.0, RIG_LEVEL_SENSOR_FAULT}, /* below 3.6 mA: failed transmitter */
        {3600, 0.0, RIG_LEVEL_UNDER_RANGE},  /* 3.6 mA: still a reading, held at the 4 mA level */
        {3900, 0.0, RIG_LEVEL_UNDER_RANGE},    {20000, 50.0, 0},
        {20500, 50.0, RIG_LEVEL_OVER_RANGE},   {21000, 50.0, RIG_LEVEL_OVER_RANGE},
        {21001, 50.0, RIG_LEVEL_SENSOR_FAULT}, /* above 21 mA */
        {0, 0.0, RIG_LEVEL_SENSOR_FAULT},      /* a broken loop */
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        in = tpdo(cases[i].raw, 12000, 0x03);
        assert_double_near(in.level_cm[0], cases[i].level_cm, 1e-9);
        assert_int_equal(in.level_flags[0], cases[i].flags);
    }
    /* A TPDO of the wrong length. */
    const uint8_t d[4] = {0};
    const struct can_frame bad = frame_of(0x180u + NODE, 4u, d);
    canopen_master_on_frame(&master, &bad, 0, &in);
    assert_int_equal(in.kind, CANOPEN_INPUT_BAD_PDO);
}

static void test_output_and_estimate(void **state)
{
    (void)state;
    start_master();
    canopen_master_output(&master, 100.0, true);
    struct can_frame f;
    assert_false(canopen_master_pop(&master, &f)); /* not operational: no RPDO */
    operational();
    canopen_master_output(&master, 100.0, true);
    assert_true(canopen_master_pop(&master, &f));
    assert_int_equal(f.can_id, 0x200u + NODE);
    assert_int_equal(f.can_dlc, 2);
    assert_int_equal((int16_t)(f.data[0] | (f.data[1] << 8)), 10000);
    /* One backward-Euler step of the 0.1 s lag: 100 * 0.01 / 0.11. */
    assert_double_near(master.q_est_cm3s, 100.0 * 0.01 / 0.11, 1e-9);
    canopen_master_output(&master, 100.0, false);
    assert_true(canopen_master_pop(&master, &f));
    assert_int_equal(f.data[0] | (f.data[1] << 8), 0);
    canopen_master_output(&master, NAN, true);
    assert_true(canopen_master_pop(&master, &f));
    assert_int_equal(f.data[0] | (f.data[1] << 8), 0);
}

static void test_heartbeat_loss_and_reset_on_fault(void **state)
{
    (void)state;
    operational();
    /* A heartbeat stamped after the period start that ticks (realtime) is no timeout. */
    const uint8_t op0 = 0x05;
    const struct can_frame hb0 = frame_of(0x700u + NODE, 1u, &op0);
    canopen_input_t in0;
    canopen_master_on_frame(&master, &hb0, 5000u, &in0);
    canopen_master_tick(&master, 4000u);
    assert_int_equal(canopen_master_state(&master), CANOPEN_MASTER_OPERATIONAL);
    canopen_master_tick(&master, 355000u);
    assert_int_equal(canopen_master_state(&master), CANOPEN_MASTER_OPERATIONAL);
    canopen_master_tick(&master, 355001u);
    assert_int_equal(canopen_master_state(&master), CANOPEN_MASTER_LOST);
    assert_int_equal(canopen_master_stats(&master)->heartbeat_losses, 1);
    assert_non_null(strstr(last_log, "heartbeat lost"));
    /* TPDOs are not used while the module is lost, and it is told 0 flow. */
    assert_int_equal(tpdo(12000, 12000, 3).kind, CANOPEN_INPUT_NONE);
    struct can_frame out;
    canopen_master_output(&master, 200.0, true);
    assert_true(canopen_master_pop(&master, &out));
    assert_int_equal(out.can_id, 0x200u + NODE);
    assert_int_equal(out.data[0] | (out.data[1] << 8), 0);
    const uint8_t op = 0x05;
    const struct can_frame hb = frame_of(0x700u + NODE, 1u, &op);
    canopen_input_t in;
    canopen_master_on_frame(&master, &hb, 400000u, &in);
    assert_int_equal(canopen_master_state(&master), CANOPEN_MASTER_OPERATIONAL);
    /* PRE-OPERATIONAL while it should be OPERATIONAL: reset. */
    const uint8_t preop = 0x7F;
    const struct can_frame hb2 = frame_of(0x700u + NODE, 1u, &preop);
    canopen_master_on_frame(&master, &hb2, 700000u, &in);
    assert_int_equal(in.kind, CANOPEN_INPUT_HEARTBEAT);
    assert_int_equal(in.nmt_state, 0x7F);
    assert_int_equal(canopen_master_state(&master), CANOPEN_MASTER_RESETTING);
    struct can_frame f;
    assert_true(canopen_master_pop(&master, &f));
    assert_int_equal(f.data[0], 0x82);
    /* An EMCY with a non-zero error register sets the heartbeat's fault flag. */
    const uint8_t emcy[8] = {0x00, 0x50, 0x01, 0x02, 0, 0, 0, 0};
    const struct can_frame e = frame_of(0x080u + NODE, 8u, emcy);
    canopen_master_on_frame(&master, &e, 700000u, &in);
    assert_int_equal(in.kind, CANOPEN_INPUT_EMCY);
    assert_int_equal(in.emcy_code, 0x5000);
    canopen_master_on_frame(&master, &hb2, 710000u, &in);
    assert_true(in.fault);
}

/* Moves every queued frame between master and module until both are quiet; returns the last PDO input. */
static canopen_input_t exchange(uint64_t now_us)
{
    canopen_input_t last = {.kind = CANOPEN_INPUT_NONE};
    for (int round = 0; round < 64; round++) {
        bool moved = false;
        struct can_frame f;
        while (canopen_master_pop(&master, &f)) {
            (void)cia401_node_on_frame(&module, &f, now_us);
            moved = true;
        }
        while (cia401_node_pop(&module, &f)) {
            canopen_input_t in;
            canopen_master_on_frame(&master, &f, now_us, &in);
            if (in.kind == CANOPEN_INPUT_PDO) {
                last = in;
            }
            moved = true;
        }
        if (!moved) {
            break;
        }
    }
    return last;
}

static void test_master_against_the_emulated_module(void **state)
{
    (void)state;
    const cia401_node_config_t mc = {.node_id = NODE,
                                     .ai_raw_4ma = 4000.0,
                                     .ai_raw_20ma = 20000.0,
                                     .ao_raw_zero = 0.0,
                                     .ao_raw_full = 30000.0,
                                     .ao_flow_full_cm3s = 300.0};
    assert_int_equal(cia401_node_init(&module, &mc), CIA401_NODE_OK);
    const canopen_master_config_t c = config();
    tank_error_t err;
    assert_int_equal(canopen_master_init(&master, &c, 0, &err), CANOPEN_MASTER_OK);
    cia401_node_boot(&module, 0); /* its boot-up is lost: the master's reset brings another */
    struct can_frame dropped;
    while (cia401_node_pop(&module, &dropped)) {
    }
    (void)exchange(0);
    assert_int_equal(canopen_master_state(&master), CANOPEN_MASTER_OPERATIONAL);
    assert_int_equal(module.nmt_state, 0x05);
    assert_int_equal(module.heartbeat_ms, 100);
    assert_int_equal(module.tpdo.count, 3);
    assert_int_equal(module.rpdo.count, 1);
    assert_int_equal(module.stats.sdo_aborts, 0);
    const double ma[2] = {8.0, 3.0}; /* 12.5 cm; tank 2 failed low */
    cia401_node_set_inputs(&module, ma, 0x03);
    uint64_t t = 0;
    canopen_input_t in = {.kind = CANOPEN_INPUT_NONE};
    for (uint8_t k = 1; k <= 20; k++, t += PERIOD_US) {
        canopen_master_tick(&master, t);
        canopen_master_output(&master, 150.0, true);
        canopen_master_on_sync(&master, k);
        (void)exchange(t);
        cia401_node_apply_sync_output(&module);
        cia401_node_sync(&module);
        cia401_node_tick(&module, t);
        in = exchange(t);
        assert_int_equal(in.kind, CANOPEN_INPUT_PDO);
        assert_int_equal(in.sync_echo, k);
    }
    assert_double_near(in.level_cm[0], 12.5, 1e-9);
    assert_int_equal(in.level_flags[0], 0);
    assert_int_equal(in.level_flags[1], RIG_LEVEL_SENSOR_FAULT);
    assert_int_equal(in.switch_state[0], RIG_SWITCH_HEALTHY);
    assert_double_near(cia401_node_flow_cm3s(&module), 150.0, 1e-9);
    assert_int_equal(canopen_master_state(&master), CANOPEN_MASTER_OPERATIONAL);
}

/* The module's consumer time must span two of our heartbeat periods: shorter, it times out between two
 * heartbeats sent on time. */
static void test_consumer_time_against_our_heartbeat(void **state)
{
    (void)state;
    tank_error_t err;
    canopen_master_config_t c = config();
    c.consumer_ms = 300; /* the old default, against our 500 ms heartbeat */
    assert_int_equal(canopen_master_check_config(&c, &err), CANOPEN_MASTER_ERR_CONFIG);
    assert_non_null(strstr(err.message, "cia401.consumer = 300 ms"));
    assert_non_null(strstr(err.message, "allowed: 0 (not written) or 1000 .. 65535 ms"));
    c.consumer_ms = 999;
    assert_int_equal(canopen_master_check_config(&c, &err), CANOPEN_MASTER_ERR_CONFIG);
    c.consumer_ms = 1000;
    assert_int_equal(canopen_master_check_config(&c, &err), CANOPEN_MASTER_OK);
    c.consumer_ms = 0;
    assert_int_equal(canopen_master_check_config(&c, &err), CANOPEN_MASTER_OK);
    c.master_heartbeat_us = 0;
    assert_int_equal(canopen_master_check_config(&c, &err), CANOPEN_MASTER_ERR_CONFIG);
}

/* rig.profile = cia401 with an equal raw-scaling pair: tank-controller refuses it with the message the
 * emulator gives too (protocol/cia401_scaling.h; tests/unit/plant/test_plant_config.c). */
static void test_config_refuses_equal_pairs(void **state)
{
    (void)state;
    controller_config_t cc;
    tank_error_t err;
    assert_int_equal(controller_config_defaults(&cc, &err), TANK_CONFIG_OK);
    cc.rig.profile = CONTROLLER_PROFILE_CIA401;
    controller_config_t bad = cc;
    bad.cia401.ai_raw_20ma = bad.cia401.ai_raw_4ma;
    assert_int_equal(controller_config_check(&bad, &err), CONTROLLER_CONFIG_ERR_CIA401);
    assert_string_equal(err.message,
                        "cia401.ai_raw_4ma = 4000 and cia401.ai_raw_20ma = 4000: the two raw values "
                        "of a scaling pair must differ; allowed: finite values at least 1 count apart");
    bad = cc;
    bad.cia401.ao_raw_zero = bad.cia401.ao_raw_full;
    assert_int_equal(controller_config_check(&bad, &err), CONTROLLER_CONFIG_ERR_CIA401);
    assert_string_equal(err.message,
                        "cia401.ao_raw_zero = 30000 and cia401.ao_raw_full = 30000: the two raw "
                        "values of a scaling pair must differ; allowed: finite values at least 1 "
                        "count apart");
}

/* tank-controller's defaults with rig.profile = cia401, against the emulated module fed our heartbeat at
 * its DBC period: the module's consumer never times out (no EMCY 0x8130, no fault flag, the output is
 * never forced to 0 flow). The old default consumer time (300 ms) timed out 200 ms after every heartbeat. */
static void test_default_consumer_survives_our_heartbeat(void **state)
{
    (void)state;
    controller_config_t cc;
    tank_error_t err;
    assert_int_equal(controller_config_defaults(&cc, &err), TANK_CONFIG_OK);
    cc.rig.profile = CONTROLLER_PROFILE_CIA401;
    assert_int_equal(controller_config_check(&cc, &err), CONTROLLER_CONFIG_OK);
    canopen_master_config_t c;
    controller_config_cia401(&cc, &c);
    const cia401_node_config_t mc = {.node_id = c.node_id,
                                     .ai_raw_4ma = c.ai_raw_4ma,
                                     .ai_raw_20ma = c.ai_raw_20ma,
                                     .ao_raw_zero = c.ao_raw_zero,
                                     .ao_raw_full = c.ao_raw_full,
                                     .ao_flow_full_cm3s = c.ao_flow_full_cm3s};
    assert_int_equal(cia401_node_init(&module, &mc), CIA401_NODE_OK);
    assert_int_equal(canopen_master_init(&master, &c, 0, &err), CANOPEN_MASTER_OK);
    cia401_node_boot(&module, 0);
    const uint8_t op = CONTROLLER_NMT_OPERATIONAL;
    const struct can_frame our_hb = frame_of(CANOPEN_HEARTBEAT_BASE + c.master_node_id, 1u, &op);
    const double ma[2] = {8.0, 8.0};
    cia401_node_set_inputs(&module, ma, 0x03);
    const uint64_t period_us = (uint64_t)llround(c.period_s * 1e6);
    uint64_t next_hb_us = 0;
    bool fault = false;
    for (uint64_t t = 0; t <= 10000000u; t += period_us) {
        canopen_master_tick(&master, t);
        canopen_master_output(&master, 100.0, true);
        if (t >= next_hb_us) {
            (void)cia401_node_on_frame(&module, &our_hb, t);
            next_hb_us += CONTROLLER_HEARTBEAT_US;
        }
        cia401_node_tick(&module, t);
        struct can_frame f;
        while (canopen_master_pop(&master, &f)) {
            (void)cia401_node_on_frame(&module, &f, t);
        }
        while (cia401_node_pop(&module, &f)) {
            canopen_input_t in;
            canopen_master_on_frame(&master, &f, t, &in);
            fault = fault || (in.kind == CANOPEN_INPUT_HEARTBEAT && in.fault) ||
                    (in.kind == CANOPEN_INPUT_EMCY && in.error_register != 0u);
        }
    }
    assert_int_equal(canopen_master_state(&master), CANOPEN_MASTER_OPERATIONAL);
    assert_true(module.consumer != 0u);
    assert_int_equal(module.stats.consumer_timeouts, 0);
    assert_false(fault);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_node_id_collisions),
        cmocka_unit_test(test_startup_sequence),
        cmocka_unit_test(test_abort_and_timeout),
        cmocka_unit_test(test_ne43_inputs),
        cmocka_unit_test(test_output_and_estimate),
        cmocka_unit_test(test_heartbeat_loss_and_reset_on_fault),
        cmocka_unit_test(test_master_against_the_emulated_module),
        cmocka_unit_test(test_consumer_time_against_our_heartbeat),
        cmocka_unit_test(test_config_refuses_equal_pairs),
        cmocka_unit_test(test_default_consumer_survives_our_heartbeat),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
