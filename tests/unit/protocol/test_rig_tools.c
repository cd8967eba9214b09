/* The helpers around the codec: text lines (tank-bus), the candump -l parser, the telemetry fill. */
#include "test_util.h"

#include <linux/can/error.h>
#include <string.h>

#include "candump_log.h"
#include "rig.h"
#include "rig_telemetry.h"
#include "rig_text.h"

static struct can_frame encode(rig_tx_state_t *tx, const rig_msg_t *m)
{
    struct can_frame f;
    assert_int_equal(rig_encode(m, tx, &f, NULL), RIG_OK);
    return f;
}

static void test_text_line_for_good_frame(void **state)
{
    (void)state;
    rig_tx_state_t tx;
    rig_tx_init(&tx);
    const rig_msg_t m = {
        .kind = RIG_MSG_LEVEL,
        .node = RIG_NODE_LEVEL2,
        .level = {.level_cm = 13.601, .status = RIG_LEVEL_UNDER_RANGE | RIG_LEVEL_NOT_READY}};
    const struct can_frame f = encode(&tx, &m);
    rig_msg_t out;
    assert_int_equal(rig_decode(&f, &out), RIG_OK);
    char line[RIG_TEXT_LINE_MAX];
    (void)rig_text_frame_line(line, sizeof line, 1734148800123456u, &f, RIG_OK, &out, E2E_OK);
    assert_string_equal(line, "1734148800.123456 0x111 LEVEL2               cnt=0  level=13.601 cm "
                              "status=UNDER_RANGE|NOT_READY  E2E=OK");
}

static void test_text_signals_of_every_kind(void **state)
{
    (void)state;
    char buf[160];
    rig_msg_t m = {.kind = RIG_MSG_PUMP_FB,
                   .node = RIG_NODE_PUMP,
                   .pump_fb = {.flow_cm3s = 95.64,
                               .status = RIG_PUMP_RUNNING,
                               .faults = RIG_PUMP_FAULT_WATCHDOG | RIG_PUMP_FAULT_DRY_RUN,
                               .sync_echo = 7}};
    (void)rig_text_signals(&m, buf, sizeof buf);
    assert_string_equal(buf, "flow=95.64 cm^3/s state=RUNNING faults=WATCHDOG|DRY_RUN sync_echo=7");
    m = (rig_msg_t){
        .kind = RIG_MSG_EMCY,
        .node = RIG_NODE_PUMP,
        .emcy = {.code = RIG_EMCY_COMMAND_TIMEOUT, .severity = RIG_SEVERITY_ERROR, .info = 0x100}};
    (void)rig_text_signals(&m, buf, sizeof buf);
    assert_string_equal(buf, "code=0x8250 (COMMAND_TIMEOUT) severity=ERROR info=0x000100");
    m = (rig_msg_t){
        .kind = RIG_MSG_HEARTBEAT, .node = RIG_NODE_HMI, .heartbeat = {RIG_NMT_PRE_OPERATIONAL, true}};
    (void)rig_text_signals(&m, buf, sizeof buf);
    assert_string_equal(buf, "state=PRE_OPERATIONAL fault=YES");
    m = (rig_msg_t){.kind = RIG_MSG_CTRL_STATUS,
                    .node = RIG_NODE_CONTROLLER,
                    .ctrl_status = {RIG_CTRL_SAFE, RIG_ALGO_FUZZY_PID, 9.0, 0x12u}};
    (void)rig_text_signals(&m, buf, sizeof buf);
    assert_string_equal(buf, "state=SAFE algorithm=FUZZY_PID h2_setpoint=9.00 cm faults=0x00000012");
    m = (rig_msg_t){
        .kind = RIG_MSG_PUMP_CMD, .node = RIG_NODE_CONTROLLER, .pump_cmd = {0.5, false, RIG_PUMP_MODE_SAFE}};
    (void)rig_text_signals(&m, buf, sizeof buf);
    assert_string_equal(buf, "flow=0.50 cm^3/s enable=OFF mode=SAFE");
    m = (rig_msg_t){.kind = RIG_MSG_SETPOINT, .node = RIG_NODE_HMI, .setpoint = {12.5}};
    (void)rig_text_signals(&m, buf, sizeof buf);
    assert_string_equal(buf, "h2=12.50 cm");
    m = (rig_msg_t){.kind = RIG_MSG_LEVEL_SWITCH, .node = RIG_NODE_SWITCH};
    m.level_switch.tank[0] = RIG_SWITCH_TRIPPED;
    m.level_switch.tank[1] = RIG_SWITCH_FAULT;
    (void)rig_text_signals(&m, buf, sizeof buf);
    assert_string_equal(buf, "tank1=TRIPPED tank2=FAULT");
    m.level_switch.tank[0] = RIG_SWITCH_HEALTHY;
    m.level_switch.not_ready = true;
    (void)rig_text_signals(&m, buf, sizeof buf);
    assert_string_equal(buf, "tank1=HEALTHY tank2=FAULT NOT_READY");
    m = (rig_msg_t){.kind = RIG_MSG_NODE_INFO,
                    .node = RIG_NODE_LEVEL2,
                    .node_info = {.protocol_major = 2, .protocol_minor = 13, .layout_hash = 0x0BADF00Du}};
    (void)rig_text_signals(&m, buf, sizeof buf);
    assert_string_equal(buf, "protocol=2.13 layout=0BADF00D");
    m = (rig_msg_t){
        .kind = RIG_MSG_PUMP_FB, .node = RIG_NODE_PUMP, .pump_fb = {12.5, RIG_PUMP_INTERLOCK, 0, 3}};
    (void)rig_text_signals(&m, buf, sizeof buf);
    assert_string_equal(buf, "flow=12.50 cm^3/s state=INTERLOCK faults=none sync_echo=3");
    m = (rig_msg_t){.kind = RIG_MSG_SYNC, .node = RIG_NODE_CONTROLLER, .sync = {200}};
    (void)rig_text_signals(&m, buf, sizeof buf);
    assert_string_equal(buf, "counter=200");
    /* Truncation keeps the buffer terminated. */
    char tiny[6];
    (void)rig_text_signals(&m, tiny, sizeof tiny);
    assert_string_equal(tiny, "count");
}

static void test_text_line_for_bad_frames(void **state)
{
    (void)state;
    char line[RIG_TEXT_LINE_MAX];
    rig_msg_t out;
    const struct can_frame unknown = {.can_id = 0x123, .can_dlc = 2, .data = {0xDE, 0xAD}};
    assert_int_equal(rig_decode(&unknown, &out), RIG_ERR_UNKNOWN_ID);
    (void)rig_text_frame_line(line, sizeof line, 0, &unknown, RIG_ERR_UNKNOWN_ID, &out, E2E_NONE);
    assert_non_null(strstr(line, "0x123 ?"));
    assert_non_null(strstr(line, "[2] DE AD  BAD: CAN ID not in tank_rig.dbc"));
    assert_null(strstr(line, "E2E="));

    rig_tx_state_t tx;
    rig_tx_init(&tx);
    const rig_msg_t m = {.kind = RIG_MSG_SETPOINT, .node = RIG_NODE_HMI, .setpoint = {.h2_cm = 9.0}};
    struct can_frame f = encode(&tx, &m);
    f.can_dlc = 3;
    assert_int_equal(rig_decode(&f, &out), RIG_ERR_DLC);
    (void)rig_text_frame_line(line, sizeof line, 5u, &f, RIG_ERR_DLC, &out, E2E_NONE);
    assert_non_null(strstr(line, "SETPOINT_CMD"));
    assert_non_null(strstr(line, "(expected 4)"));

    f = encode(&tx, &m);
    f.data[2] = 0xFF;
    f.data[3] = 0xFF;
    f.data[0] = e2e_payload_crc(0x150, f.data, 4);
    assert_int_equal(rig_decode(&f, &out), RIG_ERR_RANGE);
    (void)rig_text_frame_line(line, sizeof line, 5u, &f, RIG_ERR_RANGE, &out, E2E_OK);
    assert_non_null(strstr(line, "(H2Setpoint)  E2E=OK"));

    const struct can_frame ext = {.can_id = 0x1234567u | CAN_EFF_FLAG, .can_dlc = 0};
    (void)rig_text_frame_line(line, sizeof line, 5u, &ext, RIG_ERR_UNKNOWN_ID, &out, E2E_NONE);
    assert_non_null(strstr(line, "0x01234567 ?"));
}

static void test_candump_parses_standard_extended_remote(void **state)
{
    (void)state;
    candump_log_entry_t e;
    tank_error_t why;
    assert_int_equal(candump_log_parse("(1734148800.123456) vcan0 110#5C03A00B00000000\n", &e, &why),
                     CANDUMP_LOG_OK);
    assert_int_equal(e.ts_us, 1734148800123456u);
    assert_string_equal(e.iface, "vcan0");
    assert_int_equal(e.frame.can_id, 0x110);
    assert_int_equal(e.frame.can_dlc, 8);
    assert_int_equal(e.frame.data[0], 0x5C);
    assert_int_equal(e.frame.data[3], 0x0B);

    assert_int_equal(candump_log_parse("(0.000001) can0 12345678#", &e, &why), CANDUMP_LOG_OK);
    assert_int_equal(e.frame.can_id, 0x12345678u | CAN_EFF_FLAG);
    assert_int_equal(e.frame.can_dlc, 0);

    assert_int_equal(candump_log_parse("(1.000000) can0 701#R1", &e, &why), CANDUMP_LOG_OK);
    assert_int_equal(e.frame.can_id, 0x701u | CAN_RTR_FLAG);
    assert_int_equal(e.frame.can_dlc, 1);

    assert_int_equal(candump_log_parse("(1.000000) can0 20000040#0000000000000000", &e, &why),
                     CANDUMP_LOG_OK);
    assert_int_equal(e.frame.can_id, CAN_ERR_FLAG | CAN_ERR_BUSOFF);

    assert_int_equal(candump_log_parse("(1.000000) vcan0 080#11.22", &e, &why), CANDUMP_LOG_OK);
    assert_int_equal(e.frame.can_dlc, 2);
    assert_int_equal(candump_log_parse("(1.000000) vcan0 080#01 T", &e, &why), CANDUMP_LOG_OK);
}

static void test_candump_rejects_bad_lines(void **state)
{
    (void)state;
    candump_log_entry_t e;
    tank_error_t why;
    assert_int_equal(candump_log_parse("", &e, &why), CANDUMP_LOG_SKIP);
    assert_int_equal(candump_log_parse("# comment", &e, &why), CANDUMP_LOG_SKIP);
    assert_int_equal(candump_log_parse("(1.000000) can0 110##31122", &e, &why), CANDUMP_LOG_CAN_FD);
    struct {
        const char *line;
        const char *reason;
    } bad[] = {
        {"110#00", "timestamp"},
        {"(1.5) can0 110#00", "timestamp"},
        {"(1.000000) can0 1100#00", "ID"},
        {"(1.000000) can0 800#00", "above 0x7FF"},
        {"(1.000000) can0 110#0", "odd number"},
        {"(1.000000) can0 110#000102030405060708", "more than 8"},
        {"(1.000000) can0 110 00", "ID#DATA"},
        {"(1.000000) can0 110#00 junk", "trailing"},
        {"(1.000000) averyveryverylongname 110#00", "longer than 15"},
        {"(1.000000) can0 701#R9", "above 8"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
        tank_error_set(&why, "stale");
        assert_int_equal(candump_log_parse(bad[i].line, &e, &why), CANDUMP_LOG_BAD);
        if (strstr(why.message, bad[i].reason) == NULL) {
            fail_msg("'%s': reason '%s' lacks '%s'", bad[i].line, why.message, bad[i].reason);
        }
    }
    /* A good line leaves no stale reason behind. */
    assert_int_equal(candump_log_parse("(1.000000) can0 110#00", &e, &why), CANDUMP_LOG_OK);
    assert_string_equal(why.message, "");
    assert_int_equal(candump_log_parse("110#00", &e, NULL), CANDUMP_LOG_BAD);
}

static void test_telemetry_fill(void **state)
{
    (void)state;
    rig_tx_state_t tx;
    rig_tx_init(&tx);
    const rig_rx_stream_config_t streams[] = {{.id = 0x110, .max_delta = 1}, {.id = 0x120, .max_delta = 1}};
    const rig_rx_config_t cfg = {.streams = streams, .n_streams = 2};
    rig_rx_t rx;
    assert_int_equal(rig_rx_init(&rx, &cfg), RIG_OK);
    const rig_msg_t lvl = {.kind = RIG_MSG_LEVEL, .node = RIG_NODE_LEVEL1, .level = {.level_cm = 1.0}};
    for (int i = 0; i < 3; ++i) {
        const struct can_frame f = encode(&tx, &lvl);
        rig_msg_t out;
        e2e_verdict_t v;
        if (i != 1) { /* frame 1 lost */
            assert_int_equal(rig_rx_process(&rx, &f, (uint64_t)i * 10000u, &out, &v), RIG_OK);
        }
    }
    rig_tx_record_drop(&tx, 0x110);
    const can_bus_stats_t bus = {.error_frames = 4, .bus_off = 1, .error_passive = 2, .rx_overflow = 3};
    static rig_telemetry_t t;
    rig_telemetry_fill(&t, 123456, "CONTROLLER", "vcan0", &bus, &rx, &tx);
    assert_int_equal(t.msg.utime, 123456);
    assert_string_equal(t.msg.node, "CONTROLLER");
    assert_string_equal(t.msg.iface, "vcan0");
    assert_int_equal(t.msg.error_frames, 4);
    assert_int_equal(t.msg.bus_off, 1);
    assert_int_equal(t.msg.error_passive, 2);
    assert_int_equal(t.msg.rx_overflow, 3);
    assert_int_equal(t.msg.num_streams, 3); /* two received streams, one sent */
    assert_ptr_equal(t.msg.streams, t.streams);
    const tankhil_bus_stream_t *r = &t.msg.streams[0];
    assert_string_equal(r->name, "LEVEL1");
    assert_int_equal(r->can_id, 0x110);
    assert_int_equal(r->rx, 1);
    assert_int_equal(r->frames, 2);
    assert_int_equal(r->bytes, 2u * TANK_RIG_LEVEL1_LENGTH);
    assert_int_equal(r->e2e_ok, 1); /* INITIAL counts as OK */
    assert_int_equal(r->e2e_wrong_sequence, 1);
    assert_int_equal(r->e2e_lost_frames, 1);
    assert_string_equal(t.msg.streams[1].name, "PUMP_FB");
    assert_int_equal(t.msg.streams[1].frames, 0);
    const tankhil_bus_stream_t *s = &t.msg.streams[2];
    assert_int_equal(s->rx, 0);
    assert_int_equal(s->can_id, 0x110);
    assert_int_equal(s->frames, 3);
    assert_int_equal(s->drops, 1);
    /* Without bus, rx, tx: an empty message, still valid to publish. */
    rig_telemetry_fill(&t, 1, NULL, NULL, NULL, NULL, NULL);
    assert_int_equal(t.msg.num_streams, 0);
    assert_string_equal(t.msg.node, "");
    /* The message encodes with the generated LCM code. */
    rig_telemetry_fill(&t, 2, "PLANT", "vcan0", &bus, &rx, &tx);
    uint8_t buf[4096];
    const int size = tankhil_bus_stats_t_encoded_size(&t.msg);
    assert_true(size > 0 && (size_t)size <= sizeof buf);
    assert_int_equal(tankhil_bus_stats_t_encode(buf, 0, size, &t.msg), size);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_text_line_for_good_frame),
        cmocka_unit_test(test_text_signals_of_every_kind),
        cmocka_unit_test(test_text_line_for_bad_frames),
        cmocka_unit_test(test_candump_parses_standard_extended_remote),
        cmocka_unit_test(test_candump_rejects_bad_lines),
        cmocka_unit_test(test_telemetry_fill),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
