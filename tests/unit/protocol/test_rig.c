/* rig_encode / rig_decode: every frame's round trip at its range edges, rejection just outside, and the
 * decode errors (unknown ID, wrong DLC, bad CRC, out-of-range raw values). */
#include "test_util.h"

#include <math.h>
#include <string.h>

#include "rig.h"

static rig_tx_state_t tx_state;

static int setup(void **state)
{
    (void)state;
    rig_tx_init(&tx_state);
    return 0;
}

static struct can_frame encode_ok(const rig_msg_t *msg)
{
    struct can_frame f;
    tank_error_t err;
    const rig_status_t st = rig_encode(msg, &tx_state, &f, &err);
    if (st != RIG_OK) {
        fail_msg("encode of kind %d node %d: %s (%s)", (int)msg->kind, (int)msg->node, rig_strerror(st),
                 err.message);
    }
    return f;
}

static rig_msg_t round_trip(const rig_msg_t *msg)
{
    const struct can_frame f = encode_ok(msg);
    rig_msg_t out;
    const rig_status_t st = rig_decode(&f, &out);
    if (st != RIG_OK) {
        fail_msg("decode of 0x%03X: %s (%s)", (unsigned)f.can_id, rig_strerror(st),
                 out.bad_signal != NULL ? out.bad_signal : "-");
    }
    assert_int_equal(out.kind, msg->kind);
    assert_int_equal(out.node, msg->node);
    return out;
}

static void expect_encode_range(const rig_msg_t *msg, const char *signal)
{
    struct can_frame f;
    memset(&f, 0xAB, sizeof f);
    tank_error_t err;
    assert_int_equal(rig_encode(msg, &tx_state, &f, &err), RIG_ERR_RANGE);
    /* "FRAME.Signal = value: ...; allowed: ..." */
    char named[64];
    snprintf(named, sizeof named, ".%s", signal);
    if (strstr(err.message, named) == NULL || strstr(err.message, "; allowed: ") == NULL) {
        fail_msg("encode error must name %s and what is allowed: %s", signal, err.message);
    }
    assert_string_equal(err.file, "");
    assert_int_equal(err.sys_errno, 0);
    assert_int_equal(f.can_id, 0xABABABABu);                               /* untouched */
    assert_int_equal(rig_encode(msg, &tx_state, &f, NULL), RIG_ERR_RANGE); /* no detail wanted */
}

/* Rewrites the CRC of an E2E frame after it was tampered with, so only the signal check can fail. */
static void fix_crc(struct can_frame *f)
{
    f->data[0] = e2e_payload_crc((uint16_t)f->can_id, f->data, f->can_dlc);
}

static void expect_decode_range(const struct can_frame *f, const char *signal)
{
    rig_msg_t out;
    assert_int_equal(rig_decode(f, &out), RIG_ERR_RANGE);
    assert_non_null(out.bad_signal);
    assert_string_equal(out.bad_signal, signal);
}

static void test_frame_table(void **state)
{
    (void)state;
    assert_int_equal(rig_frame_count(), RIG_NUM_FRAMES);
    assert_int_equal(rig_can_id(RIG_MSG_SYNC, RIG_NODE_CONTROLLER), 0x080);
    assert_int_equal(rig_can_id(RIG_MSG_EMCY, RIG_NODE_LEVEL2), 0x084);
    assert_int_equal(rig_can_id(RIG_MSG_PUMP_CMD, RIG_NODE_CONTROLLER), 0x100);
    assert_int_equal(rig_can_id(RIG_MSG_LEVEL, RIG_NODE_LEVEL1), 0x110);
    assert_int_equal(rig_can_id(RIG_MSG_LEVEL, RIG_NODE_LEVEL2), 0x111);
    assert_int_equal(rig_can_id(RIG_MSG_PUMP_FB, RIG_NODE_PUMP), 0x120);
    assert_int_equal(rig_can_id(RIG_MSG_SETPOINT, RIG_NODE_HMI), 0x150);
    assert_int_equal(rig_can_id(RIG_MSG_CTRL_CMD, RIG_NODE_HMI), 0x151);
    assert_int_equal(rig_can_id(RIG_MSG_CTRL_CMD, RIG_NODE_CONTROLLER), 0);
    assert_int_equal(rig_can_id(RIG_MSG_CTRL_STATUS, RIG_NODE_CONTROLLER), 0x180);
    assert_int_equal(rig_can_id(RIG_MSG_HEARTBEAT, RIG_NODE_HMI), 0x705);
    assert_int_equal(rig_can_id(RIG_MSG_LEVEL, RIG_NODE_PUMP), 0);
    assert_int_equal(rig_can_id(RIG_MSG_LEVEL_SWITCH, RIG_NODE_SWITCH), 0x090);
    assert_int_equal(rig_can_id(RIG_MSG_EMCY, RIG_NODE_SWITCH), 0x086);
    assert_int_equal(rig_can_id(RIG_MSG_HEARTBEAT, RIG_NODE_SWITCH), 0x706);
    assert_int_equal(rig_can_id(RIG_MSG_LEVEL_SWITCH, RIG_NODE_LEVEL1), 0);
    assert_string_equal(rig_node_name(RIG_NODE_SWITCH), "SWITCH");
    /* The switch states win arbitration over the pump command and the level frames. */
    assert_true(rig_can_id(RIG_MSG_LEVEL_SWITCH, RIG_NODE_SWITCH) <
                rig_can_id(RIG_MSG_PUMP_CMD, RIG_NODE_CONTROLLER));
    assert_true(rig_frame_info(0x090)->e2e);
    assert_int_equal(rig_frame_info(0x090)->dlc, 3);
    assert_int_equal(rig_frame_info(0x090)->cycle_ms, 100);
    assert_null(rig_frame_info(0x123));
    assert_string_equal(rig_frame_info(0x120)->name, "PUMP_FB");
    assert_true(rig_frame_info(0x120)->e2e);
    assert_false(rig_frame_info(0x080)->e2e);
    assert_int_equal(rig_frame_info(0x150)->dlc, 4);
    assert_string_equal(rig_frame_info(0x151)->name, "CTRL_CMD");
    assert_int_equal(rig_frame_info(0x151)->dlc, 4);
    assert_true(rig_frame_info(0x151)->e2e);
    assert_int_equal(rig_frame_info(0x151)->cycle_ms, 0);
    assert_null(rig_frame_at(RIG_NUM_FRAMES));
}

static void test_sync_round_trip(void **state)
{
    (void)state;
    rig_msg_t m = {.kind = RIG_MSG_SYNC, .node = RIG_NODE_CONTROLLER, .sync = {.counter = 0}};
    assert_int_equal(round_trip(&m).sync.counter, 0);
    m.sync.counter = 255;
    assert_int_equal(round_trip(&m).sync.counter, 255);
    const struct can_frame f = encode_ok(&m);
    assert_int_equal(f.can_dlc, 1);
    assert_int_equal(f.data[0], 255);
}

static void test_pump_cmd_edges(void **state)
{
    (void)state;
    rig_msg_t m = {.kind = RIG_MSG_PUMP_CMD,
                   .node = RIG_NODE_CONTROLLER,
                   .pump_cmd = {.flow_cm3s = 0.0, .enable = true, .mode = RIG_PUMP_MODE_AUTO}};
    rig_msg_t out = round_trip(&m);
    assert_double_near(out.pump_cmd.flow_cm3s, 0.0, 1e-9);
    assert_true(out.pump_cmd.enable);
    m.pump_cmd.flow_cm3s = RIG_PUMP_FLOW_MAX_CM3S;
    m.pump_cmd.enable = false;
    m.pump_cmd.mode = RIG_PUMP_MODE_SAFE;
    out = round_trip(&m);
    assert_double_near(out.pump_cmd.flow_cm3s, 300.0, 1e-9);
    assert_false(out.pump_cmd.enable);
    assert_int_equal(out.pump_cmd.mode, RIG_PUMP_MODE_SAFE);
    /* Rounding, not truncation: 95.64 must not come back as 95.63. */
    m.pump_cmd.flow_cm3s = 95.64;
    assert_double_near(round_trip(&m).pump_cmd.flow_cm3s, 95.64, 1e-9);

    m.pump_cmd.flow_cm3s = 300.01;
    expect_encode_range(&m, "FlowCmd");
    m.pump_cmd.flow_cm3s = -0.01;
    expect_encode_range(&m, "FlowCmd");
    m.pump_cmd.flow_cm3s = nan("");
    expect_encode_range(&m, "FlowCmd");
    m.pump_cmd.flow_cm3s = 10.0;
    m.pump_cmd.mode = (rig_pump_mode_t)2;
    expect_encode_range(&m, "Mode");

    m.pump_cmd.mode = RIG_PUMP_MODE_AUTO;
    struct can_frame f = encode_ok(&m);
    f.data[2] = 0x31; /* raw 30001 = 300.01 cm^3/s */
    f.data[3] = 0x75;
    fix_crc(&f);
    expect_decode_range(&f, "FlowCmd");
    f = encode_ok(&m);
    f.data[1] = (uint8_t)(f.data[1] | 0x40u); /* Mode raw 2 */
    fix_crc(&f);
    expect_decode_range(&f, "Mode");
}

static void test_level_edges(void **state)
{
    (void)state;
    for (rig_node_t node = RIG_NODE_LEVEL1; node <= RIG_NODE_LEVEL2; node = (rig_node_t)(node + 1)) {
        rig_msg_t m = {.kind = RIG_MSG_LEVEL, .node = node, .level = {.level_cm = 0.0, .status = 0}};
        assert_double_near(round_trip(&m).level.level_cm, 0.0, 1e-9);
        m.level.level_cm = RIG_LEVEL_MAX_CM;
        m.level.status = RIG_LEVEL_STATUS_MASK;
        rig_msg_t out = round_trip(&m);
        assert_double_near(out.level.level_cm, 50.0, 1e-9);
        assert_int_equal(out.level.status, RIG_LEVEL_STATUS_MASK);
        /* 0.01 mm resolution. */
        m.level.level_cm = 13.601;
        m.level.status = RIG_LEVEL_SENSOR_FAULT;
        out = round_trip(&m);
        assert_double_near(out.level.level_cm, 13.601, 1e-9);
        assert_int_equal(out.level.status, RIG_LEVEL_SENSOR_FAULT);

        m.level.level_cm = 50.001;
        expect_encode_range(&m, "Level");
        m.level.level_cm = -0.001;
        expect_encode_range(&m, "Level");
        m.level.level_cm = 1.0;
        m.level.status = 0x10;
        expect_encode_range(&m, "SensorFault");

        m.level.status = 0;
        struct can_frame f = encode_ok(&m);
        f.data[2] = 0x51; /* raw 50001 */
        f.data[3] = 0xC3;
        fix_crc(&f);
        expect_decode_range(&f, "Level");
    }
}

static void test_pump_fb_edges(void **state)
{
    (void)state;
    rig_msg_t m = {.kind = RIG_MSG_PUMP_FB,
                   .node = RIG_NODE_PUMP,
                   .pump_fb = {.flow_cm3s = 0.0, .status = RIG_PUMP_STOPPED, .faults = 0, .sync_echo = 0}};
    rig_msg_t out = round_trip(&m);
    assert_double_near(out.pump_fb.flow_cm3s, 0.0, 1e-9);
    m.pump_fb = (rig_pump_fb_t){
        .flow_cm3s = 300.0, .status = RIG_PUMP_FAULT, .faults = RIG_PUMP_FAULT_MASK, .sync_echo = 255};
    out = round_trip(&m);
    assert_double_near(out.pump_fb.flow_cm3s, 300.0, 1e-9);
    assert_int_equal(out.pump_fb.status, RIG_PUMP_FAULT);
    assert_int_equal(out.pump_fb.faults, RIG_PUMP_FAULT_MASK);
    assert_int_equal(out.pump_fb.sync_echo, 255);
    m.pump_fb.faults = RIG_PUMP_FAULT_DRY_RUN;
    m.pump_fb.status = RIG_PUMP_RUNNING;
    out = round_trip(&m);
    assert_int_equal(out.pump_fb.faults, RIG_PUMP_FAULT_DRY_RUN);

    m.pump_fb.flow_cm3s = 300.01;
    expect_encode_range(&m, "FlowAct");
    m.pump_fb.flow_cm3s = 1.0;
    m.pump_fb.status = (rig_pump_state_t)4;
    expect_encode_range(&m, "State");
    m.pump_fb.status = RIG_PUMP_RUNNING;
    m.pump_fb.faults = 0x10;
    expect_encode_range(&m, "FaultWatchdog");

    m.pump_fb.faults = 0;
    struct can_frame f = encode_ok(&m);
    f.data[1] = (uint8_t)(f.data[1] | 0x30u); /* State raw 3: the 2-bit signal has no invalid value left */
    fix_crc(&f);
    rig_msg_t back;
    assert_int_equal(rig_decode(&f, &back), RIG_OK);
    assert_int_equal(back.pump_fb.status, RIG_PUMP_INTERLOCK);
    f = encode_ok(&m);
    f.data[2] = 0xFF;
    f.data[3] = 0xFF;
    fix_crc(&f);
    expect_decode_range(&f, "FlowAct");
}

static void test_setpoint_edges(void **state)
{
    (void)state;
    rig_msg_t m = {.kind = RIG_MSG_SETPOINT, .node = RIG_NODE_HMI, .setpoint = {.h2_cm = 0.0}};
    assert_double_near(round_trip(&m).setpoint.h2_cm, 0.0, 1e-9);
    m.setpoint.h2_cm = RIG_SETPOINT_MAX_CM;
    assert_double_near(round_trip(&m).setpoint.h2_cm, 30.0, 1e-9);
    m.setpoint.h2_cm = 30.01;
    expect_encode_range(&m, "H2Setpoint");
    m.setpoint.h2_cm = -0.01;
    expect_encode_range(&m, "H2Setpoint");
    m.setpoint.h2_cm = 9.0;
    struct can_frame f = encode_ok(&m);
    assert_int_equal(f.can_dlc, 4);
    f.data[2] = 0xB9; /* raw 3001 */
    f.data[3] = 0x0B;
    fix_crc(&f);
    expect_decode_range(&f, "H2Setpoint");
}

static void test_ctrl_cmd_edges(void **state)
{
    (void)state;
    rig_msg_t m = {.kind = RIG_MSG_CTRL_CMD,
                   .node = RIG_NODE_HMI,
                   .ctrl_cmd = {.command = RIG_CTRL_CMD_RESET, .algorithm = RIG_ALGO_PID}};
    rig_msg_t out = round_trip(&m);
    assert_int_equal(out.ctrl_cmd.command, RIG_CTRL_CMD_RESET);
    assert_int_equal(out.ctrl_cmd.algorithm, RIG_ALGO_PID);
    m.ctrl_cmd = (rig_ctrl_cmd_t){.command = RIG_CTRL_CMD_SET_ALGORITHM, .algorithm = RIG_ALGO_FUZZY_PID};
    out = round_trip(&m);
    assert_int_equal(out.ctrl_cmd.command, RIG_CTRL_CMD_SET_ALGORITHM);
    assert_int_equal(out.ctrl_cmd.algorithm, RIG_ALGO_FUZZY_PID);
    m.ctrl_cmd.algorithm = RIG_ALGO_SCHEDULED_PID;
    out = round_trip(&m);
    assert_int_equal(out.ctrl_cmd.algorithm, RIG_ALGO_SCHEDULED_PID);
    m.ctrl_cmd.algorithm = RIG_ALGO_FUZZY_PID;
    /* The exact bytes: Command in byte 2, Algorithm in byte 3, E2E over data ID 0x151. */
    const struct can_frame g = encode_ok(&m);
    assert_int_equal(g.can_id, 0x151);
    assert_int_equal(g.can_dlc, 4);
    assert_int_equal(g.data[2], 2);
    assert_int_equal(g.data[3], 1);
    assert_int_equal(g.data[0], e2e_payload_crc(0x151, g.data, 4));

    m.ctrl_cmd.command = (rig_ctrl_command_t)0;
    expect_encode_range(&m, "Command");
    m.ctrl_cmd.command = (rig_ctrl_command_t)3;
    expect_encode_range(&m, "Command");
    m.ctrl_cmd.command = (rig_ctrl_command_t)-1;
    expect_encode_range(&m, "Command");
    m.ctrl_cmd.command = RIG_CTRL_CMD_RESET;
    m.ctrl_cmd.algorithm = (rig_algorithm_t)3; /* the DBC table ends at 2 SCHEDULED_PID */
    expect_encode_range(&m, "Algorithm");

    m.ctrl_cmd.algorithm = RIG_ALGO_PID;
    struct can_frame f = encode_ok(&m);
    f.data[2] = 0;
    fix_crc(&f);
    expect_decode_range(&f, "Command");
    f.data[2] = 3;
    fix_crc(&f);
    expect_decode_range(&f, "Command");
    f = encode_ok(&m);
    f.data[3] = 3;
    fix_crc(&f);
    expect_decode_range(&f, "Algorithm");
    f = encode_ok(&m);
    f.data[1] = (uint8_t)((f.data[1] & 0xF0u) | 0x0Fu);
    fix_crc(&f);
    expect_decode_range(&f, "Counter");
    /* Wrong DLC, and a command on the setpoint's ID fails the CRC (the data ID differs). */
    f = encode_ok(&m);
    rig_msg_t o;
    f.can_dlc = 5;
    assert_int_equal(rig_decode(&f, &o), RIG_ERR_DLC);
    assert_int_equal(o.kind, RIG_MSG_CTRL_CMD);
    f.can_dlc = 4;
    f.can_id = 0x150;
    assert_int_equal(rig_decode(&f, &o), RIG_ERR_CRC);
    f.data[3] ^= 1u;
    f.can_id = 0x151;
    assert_int_equal(rig_decode(&f, &o), RIG_ERR_CRC);
}

static void test_ctrl_status_edges(void **state)
{
    (void)state;
    rig_msg_t m = {
        .kind = RIG_MSG_CTRL_STATUS,
        .node = RIG_NODE_CONTROLLER,
        .ctrl_status = {
            .state = RIG_CTRL_INIT, .algorithm = RIG_ALGO_PID, .h2_setpoint_cm = 0.0, .faults = 0}};
    rig_msg_t out = round_trip(&m);
    assert_int_equal(out.ctrl_status.state, RIG_CTRL_INIT);
    m.ctrl_status = (rig_ctrl_status_t){.state = RIG_CTRL_SAFE,
                                        .algorithm = RIG_ALGO_FUZZY_PID,
                                        .h2_setpoint_cm = 30.0,
                                        .faults = 0xFFFFFFFFu};
    out = round_trip(&m);
    assert_int_equal(out.ctrl_status.state, RIG_CTRL_SAFE);
    assert_int_equal(out.ctrl_status.algorithm, RIG_ALGO_FUZZY_PID);
    assert_double_near(out.ctrl_status.h2_setpoint_cm, 30.0, 1e-9);
    assert_int_equal(out.ctrl_status.faults, 0xFFFFFFFFu);

    m.ctrl_status.state = (rig_ctrl_state_t)4;
    expect_encode_range(&m, "State");
    m.ctrl_status.state = RIG_CTRL_RUN;
    m.ctrl_status.algorithm = (rig_algorithm_t)3;
    expect_encode_range(&m, "Algorithm");
    m.ctrl_status.algorithm = RIG_ALGO_PID;
    m.ctrl_status.h2_setpoint_cm = 30.01;
    expect_encode_range(&m, "H2Setpoint");

    m.ctrl_status.h2_setpoint_cm = 9.0;
    struct can_frame f = encode_ok(&m);
    f.data[0] = 4;
    expect_decode_range(&f, "State");
    f = encode_ok(&m);
    f.data[1] = 3;
    expect_decode_range(&f, "Algorithm");
}

/* LEVEL_SWITCH: every state of both switches and NotReady round-trip; a state outside the table is refused
 * on encode and on decode (raw 3); E2E with data ID 0x090 (a frame moved to another ID fails its CRC). */
static void test_level_switch_edges(void **state)
{
    (void)state;
    const rig_switch_state_t states[] = {RIG_SWITCH_HEALTHY, RIG_SWITCH_TRIPPED, RIG_SWITCH_FAULT};
    for (size_t a = 0; a < 3; ++a) {
        for (size_t b = 0; b < 3; ++b) {
            rig_msg_t m = {.kind = RIG_MSG_LEVEL_SWITCH, .node = RIG_NODE_SWITCH};
            m.level_switch.tank[0] = states[a];
            m.level_switch.tank[1] = states[b];
            m.level_switch.not_ready = a == b;
            const rig_msg_t out = round_trip(&m);
            assert_int_equal(out.level_switch.tank[0], states[a]);
            assert_int_equal(out.level_switch.tank[1], states[b]);
            assert_int_equal(out.level_switch.not_ready, a == b);
        }
    }
    rig_msg_t m = {.kind = RIG_MSG_LEVEL_SWITCH, .node = RIG_NODE_SWITCH};
    m.level_switch.tank[1] = (rig_switch_state_t)3;
    expect_encode_range(&m, "Tank2");
    m.level_switch.tank[1] = RIG_SWITCH_HEALTHY;
    m.level_switch.tank[0] = (rig_switch_state_t)3;
    expect_encode_range(&m, "Tank1");
    m.level_switch.tank[0] = RIG_SWITCH_TRIPPED;
    struct can_frame f = encode_ok(&m);
    assert_int_equal(f.can_dlc, 3);
    f.data[2] = 0x03u; /* Tank1 raw 3 */
    fix_crc(&f);
    expect_decode_range(&f, "Tank1");
    f = encode_ok(&m);
    f.can_id = 0x111;
    f.can_dlc = TANK_RIG_LEVEL2_LENGTH;
    rig_msg_t out;
    assert_int_equal(rig_decode(&f, &out), RIG_ERR_CRC);
}

static void test_heartbeat_every_node_and_state(void **state)
{
    (void)state;
    const rig_nmt_state_t states[] = {RIG_NMT_BOOT, RIG_NMT_STOPPED, RIG_NMT_OPERATIONAL,
                                      RIG_NMT_PRE_OPERATIONAL};
    for (int node = RIG_NODE_CONTROLLER; node <= RIG_NODE_SWITCH; ++node) {
        for (size_t i = 0; i < sizeof states / sizeof states[0]; ++i) {
            rig_msg_t m = {.kind = RIG_MSG_HEARTBEAT,
                           .node = (rig_node_t)node,
                           .heartbeat = {.state = states[i], .fault = (i % 2u) == 1u}};
            const rig_msg_t out = round_trip(&m);
            assert_int_equal(out.heartbeat.state, states[i]);
            assert_int_equal(out.heartbeat.fault, (i % 2u) == 1u);
        }
        rig_msg_t m = {.kind = RIG_MSG_HEARTBEAT, .node = (rig_node_t)node, .heartbeat = {.state = 1}};
        expect_encode_range(&m, "State");
        m.heartbeat.state = RIG_NMT_OPERATIONAL;
        struct can_frame f = encode_ok(&m);
        f.data[0] = 6;
        expect_decode_range(&f, "State");
    }
}

/* NODE_INFO_<node>: 0x690 + node, DLC 8, E2E; this build's version and layout hash round-trip exactly, at
 * the DBC's byte positions (byte 1 high nibble node, 2 major, 3 minor, 4..7 hash little-endian). */
static void test_node_info_every_node(void **state)
{
    (void)state;
    for (int node = RIG_NODE_CONTROLLER; node <= RIG_NODE_SWITCH; ++node) {
        const canid_t id = rig_can_id(RIG_MSG_NODE_INFO, (rig_node_t)node);
        assert_int_equal(id, 0x690u + (canid_t)node);
        assert_int_equal(rig_frame_info(id)->dlc, 8);
        assert_true(rig_frame_info(id)->e2e);
        assert_int_equal(rig_frame_info(id)->cycle_ms, 0);
        rig_msg_t m = rig_node_info_ours((rig_node_t)node);
        assert_int_equal(m.kind, RIG_MSG_NODE_INFO);
        assert_int_equal(m.node_info.protocol_major, TANK_RIG_PROTOCOL_MAJOR);
        assert_int_equal(m.node_info.layout_hash, TANK_RIG_LAYOUT_HASH);
        const struct can_frame f = encode_ok(&m);
        assert_int_equal(f.data[1] >> 4, node);
        assert_int_equal(f.data[2], RIG_PROTOCOL_MAJOR);
        assert_int_equal(f.data[3], RIG_PROTOCOL_MINOR);
        assert_int_equal((uint32_t)f.data[4] | (uint32_t)f.data[5] << 8 | (uint32_t)f.data[6] << 16 |
                             (uint32_t)f.data[7] << 24,
                         RIG_LAYOUT_HASH);
        m.node_info =
            (rig_node_info_t){.protocol_major = 255, .protocol_minor = 7, .layout_hash = 0xFFFFFFFFu};
        const rig_msg_t out = round_trip(&m);
        assert_int_equal(out.node, node);
        assert_int_equal(out.node_info.protocol_major, 255);
        assert_int_equal(out.node_info.protocol_minor, 7);
        assert_int_equal(out.node_info.layout_hash, 0xFFFFFFFFu);
    }
    /* A Node signal that does not match the frame ID is refused. */
    rig_msg_t m = rig_node_info_ours(RIG_NODE_PUMP);
    struct can_frame f = encode_ok(&m);
    f.data[1] = (uint8_t)((f.data[1] & 0x0Fu) | (RIG_NODE_LEVEL1 << 4));
    f.data[0] = e2e_payload_crc((uint16_t)f.can_id, f.data, f.can_dlc);
    expect_decode_range(&f, "Node");
}

static void test_emcy_every_node(void **state)
{
    (void)state;
    for (int node = RIG_NODE_CONTROLLER; node <= RIG_NODE_SWITCH; ++node) {
        rig_msg_t m = {.kind = RIG_MSG_EMCY,
                       .node = (rig_node_t)node,
                       .emcy = {.code = RIG_EMCY_NO_ERROR, .severity = RIG_SEVERITY_INFO, .info = 0}};
        rig_msg_t out = round_trip(&m);
        assert_int_equal(out.emcy.code, 0);
        m.emcy = (rig_emcy_t){.code = 0xFFFF, .severity = RIG_SEVERITY_CRITICAL, .info = RIG_EMCY_INFO_MAX};
        out = round_trip(&m);
        assert_int_equal(out.emcy.code, 0xFFFF);
        assert_int_equal(out.emcy.severity, RIG_SEVERITY_CRITICAL);
        assert_int_equal(out.emcy.info, RIG_EMCY_INFO_MAX);

        m.emcy.info = RIG_EMCY_INFO_MAX + 1u;
        expect_encode_range(&m, "Info");
        m.emcy.info = 0;
        m.emcy.severity = (rig_severity_t)4;
        expect_encode_range(&m, "Severity");

        m.emcy.severity = RIG_SEVERITY_ERROR;
        struct can_frame f = encode_ok(&m);
        f.data[2] = (uint8_t)(node == RIG_NODE_SWITCH ? 1 : node + 1); /* another node's number */
        fix_crc(&f);
        expect_decode_range(&f, "Node");
        f = encode_ok(&m);
        f.data[1] = (uint8_t)((f.data[1] & 0x0Fu) | 0x40u); /* Severity raw 4 */
        fix_crc(&f);
        expect_decode_range(&f, "Severity");
    }
}

static void test_e2e_counter_advances_per_stream(void **state)
{
    (void)state;
    rig_msg_t lvl = {.kind = RIG_MSG_LEVEL, .node = RIG_NODE_LEVEL1, .level = {.level_cm = 1.0}};
    rig_msg_t fb = {.kind = RIG_MSG_PUMP_FB, .node = RIG_NODE_PUMP, .pump_fb = {.flow_cm3s = 1.0}};
    for (unsigned i = 0; i < 20u; ++i) {
        const struct can_frame f = encode_ok(&lvl);
        assert_int_equal(f.data[1] & 0x0F, i % 15u);
        rig_msg_t out;
        assert_int_equal(rig_decode(&f, &out), RIG_OK);
        assert_int_equal(out.e2e_counter, i % 15u);
    }
    assert_int_equal(encode_ok(&fb).data[1] & 0x0F, 0);
    assert_int_equal(rig_tx_stats(&tx_state, 0x110)->frames, 20);
    assert_int_equal(rig_tx_stats(&tx_state, 0x110)->bytes, 20u * TANK_RIG_LEVEL1_LENGTH);
    rig_tx_record_drop(&tx_state, 0x110);
    assert_int_equal(rig_tx_stats(&tx_state, 0x110)->drops, 1);
}

static void test_encode_rejects_unknown_kind(void **state)
{
    (void)state;
    struct can_frame f;
    rig_msg_t m = {.kind = RIG_MSG_LEVEL, .node = RIG_NODE_PUMP};
    tank_error_t err;
    assert_int_equal(rig_encode(&m, &tx_state, &f, &err), RIG_ERR_KIND);
    assert_string_equal(err.message,
                        "no frame in tank_rig.dbc for this message kind and sender node (kind 4, node PUMP)");
    m.kind = RIG_MSG_NONE;
    assert_int_equal(rig_encode(&m, &tx_state, &f, NULL), RIG_ERR_KIND);
    assert_int_equal(rig_encode(NULL, &tx_state, &f, &err), RIG_ERR_NULL);
    assert_string_equal(err.message, rig_strerror(RIG_ERR_NULL));
}

/* The allowed values in encode's messages come from the DBC (the generated tank_rig_allowed.h). */
static void test_encode_messages_name_signal_and_range(void **state)
{
    (void)state;
    struct can_frame f;
    tank_error_t err;
    rig_msg_t m = {.kind = RIG_MSG_LEVEL, .node = RIG_NODE_LEVEL1};
    m.level.level_cm = 55.0;
    assert_int_equal(rig_encode(&m, &tx_state, &f, &err), RIG_ERR_RANGE);
    assert_string_equal(
        err.message,
        "LEVEL1.Level = 55: outside its range or value table in tank_rig.dbc; allowed: 0 .. 50 cm");
    m.level.level_cm = 1.0;
    m.level.status = 0x30;
    assert_int_equal(rig_encode(&m, &tx_state, &f, &err), RIG_ERR_RANGE);
    assert_string_equal(err.message, "LEVEL1.SensorFault: flags 0x30 have bits that no signal of the frame "
                                     "carries; allowed: bits of 0x0F");
    rig_msg_t hb = {.kind = RIG_MSG_HEARTBEAT, .node = RIG_NODE_PUMP};
    hb.heartbeat.state = (rig_nmt_state_t)3;
    assert_int_equal(rig_encode(&hb, &tx_state, &f, &err), RIG_ERR_RANGE);
    assert_string_equal(err.message,
                        "HEARTBEAT_PUMP.State = 3: outside its range or value table in tank_rig.dbc; "
                        "allowed: 0 BOOT, 4 STOPPED, 5 OPERATIONAL, 127 PRE_OPERATIONAL");
    rig_msg_t cmd = {.kind = RIG_MSG_PUMP_CMD, .node = RIG_NODE_CONTROLLER};
    cmd.pump_cmd.flow_cm3s = NAN;
    assert_int_equal(rig_encode(&cmd, &tx_state, &f, &err), RIG_ERR_RANGE);
    assert_non_null(strstr(err.message, "PUMP_CMD.FlowCmd = nan: "));
    assert_non_null(strstr(err.message, "allowed: 0 .. 300 cm^3/s"));
}

static void test_decode_errors(void **state)
{
    (void)state;
    rig_msg_t m = {.kind = RIG_MSG_LEVEL, .node = RIG_NODE_LEVEL2, .level = {.level_cm = 9.0}};
    const struct can_frame good = encode_ok(&m);
    rig_msg_t out;

    struct can_frame f = good;
    f.can_id = 0x123;
    assert_int_equal(rig_decode(&f, &out), RIG_ERR_UNKNOWN_ID);
    f.can_id = 0x111u | CAN_EFF_FLAG;
    assert_int_equal(rig_decode(&f, &out), RIG_ERR_UNKNOWN_ID);
    f.can_id = 0x111u | CAN_RTR_FLAG;
    assert_int_equal(rig_decode(&f, &out), RIG_ERR_UNKNOWN_ID);

    f = good;
    f.can_dlc = 7;
    assert_int_equal(rig_decode(&f, &out), RIG_ERR_DLC);
    assert_int_equal(out.kind, RIG_MSG_LEVEL);
    assert_int_equal(out.node, RIG_NODE_LEVEL2);
    f.can_dlc = 15; /* beyond CAN_MAX_DLEN: must not read past data[7] */
    assert_int_equal(rig_decode(&f, &out), RIG_ERR_DLC);

    f = good;
    f.data[3] ^= 0x80;
    assert_int_equal(rig_decode(&f, &out), RIG_ERR_CRC);
    /* The same payload on the other level ID fails the CRC: the data ID is part of it. */
    f = good;
    f.can_id = 0x110;
    assert_int_equal(rig_decode(&f, &out), RIG_ERR_CRC);

    f = good;
    f.data[1] = (uint8_t)((f.data[1] & 0xF0u) | 0x0Fu); /* counter 15 is never sent */
    fix_crc(&f);
    expect_decode_range(&f, "Counter");

    assert_int_equal(rig_decode(NULL, &out), RIG_ERR_NULL);
}

static void test_strerror_distinct(void **state)
{
    (void)state;
    for (int a = 0; a < RIG_STATUS_COUNT; ++a) {
        assert_non_null(rig_strerror((rig_status_t)a));
        for (int b = a + 1; b < RIG_STATUS_COUNT; ++b) {
            assert_string_not_equal(rig_strerror((rig_status_t)a), rig_strerror((rig_status_t)b));
        }
    }
    assert_string_equal(rig_strerror(RIG_STATUS_COUNT), "unknown rig status");
    assert_string_equal(rig_node_name(RIG_NODE_LEVEL1), "LEVEL1");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_frame_table, setup),
        cmocka_unit_test_setup(test_sync_round_trip, setup),
        cmocka_unit_test_setup(test_pump_cmd_edges, setup),
        cmocka_unit_test_setup(test_level_edges, setup),
        cmocka_unit_test_setup(test_pump_fb_edges, setup),
        cmocka_unit_test_setup(test_setpoint_edges, setup),
        cmocka_unit_test_setup(test_ctrl_cmd_edges, setup),
        cmocka_unit_test_setup(test_ctrl_status_edges, setup),
        cmocka_unit_test_setup(test_level_switch_edges, setup),
        cmocka_unit_test_setup(test_heartbeat_every_node_and_state, setup),
        cmocka_unit_test_setup(test_emcy_every_node, setup),
        cmocka_unit_test_setup(test_node_info_every_node, setup),
        cmocka_unit_test_setup(test_e2e_counter_advances_per_stream, setup),
        cmocka_unit_test_setup(test_encode_rejects_unknown_kind, setup),
        cmocka_unit_test_setup(test_encode_messages_name_signal_and_range, setup),
        cmocka_unit_test_setup(test_decode_errors, setup),
        cmocka_unit_test_setup(test_strerror_distinct, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
