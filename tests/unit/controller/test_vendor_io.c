/* vendor_io (the controller's side of rig.profile = vendor) and vendor_map, against frames cantools encoded
 * from protocol/vendor/example_rig.dbc, and the emulator's vendor_node feeding the supervisor through
 * vendor_io: healthy frames keep it in RUN without E2E (UNPROTECTED), a silent transmitter is
 * LEVEL1_TIMEOUT, a short frame or a value outside the DBC's range is an error on its stream. */
#include "../test_util.h"

#include <string.h>

#include "rig.h"
#include "supervisor.h"
#include "supervisor_fixture.h"
#include "vendor_io.h"
#include "vendor_node.h"

/* The [vendor] section of protocol/vendor/example_rig.ini (scripts/hil vendor-map). */
static const char *const EXAMPLE[VENDOR_MAP_COUNT] = {
    "id=0x631 dlc=4 start=15 length=16 order=big signed=1 factor=0.01 offset=-1 min=-10 max=60 cycle_ms=10",
    "id=0x632 dlc=4 start=15 length=16 order=big signed=1 factor=0.01 offset=-1 min=-10 max=60 cycle_ms=10",
    "id=0x210 dlc=8 start=23 length=16 order=big signed=0 factor=0.005 offset=0 min=0 max=320 cycle_ms=10",
    "id=0x200 dlc=8 start=23 length=16 order=big signed=0 factor=0.005 offset=0 min=0 max=320 cycle_ms=10",
    "id=0x200 dlc=8 start=7 length=1 order=big signed=0 factor=1 offset=0 min=0 max=1 cycle_ms=10",
    "id=0x631 dlc=4 start=7 length=8 order=big signed=0 factor=1 offset=0 min=0 max=255 cycle_ms=10",
    "id=0x632 dlc=4 start=7 length=8 order=big signed=0 factor=1 offset=0 min=0 max=255 cycle_ms=10",
    "id=0x210 dlc=8 start=1 length=1 order=little signed=0 factor=1 offset=0 min=0 max=1 cycle_ms=10",
};
static const int64_t OK0[VENDOR_MAP_COUNT] = {0};

static vendor_map_t example_map(void)
{
    vendor_map_t map;
    tank_error_t err;
    assert_int_equal(vendor_map_parse(EXAMPLE, OK0, &map, &err), VENDOR_MAP_OK);
    return map;
}

static struct can_frame frame(canid_t id, uint8_t dlc, const uint8_t *data)
{
    struct can_frame f;
    memset(&f, 0, sizeof f);
    f.can_id = id;
    f.can_dlc = dlc;
    memcpy(f.data, data, dlc);
    return f;
}

static void decodes_cantools_frames(void **state)
{
    (void)state;
    const vendor_map_t map = example_map();
    vendor_io_t io;
    vendor_io_init(&io, &map);
    vendor_io_on_sync(&io, 7);
    vendor_io_input_t in;
    /* cantools: LT1_PV {Status 0, LevelMM 123.4} */
    struct can_frame f = frame(0x631, 4, (const uint8_t[]){0x00, 0x05, 0x36, 0x00});
    vendor_io_on_frame(&io, &f, &in);
    assert_true(in.level[0] && !in.level[1] && !in.pump_fb);
    assert_double_near(in.level_cm[0], 12.34, 1e-9);
    assert_int_equal(in.level_flags[0], 0);
    /* LT2_PV {Status 2, LevelMM 95.0}: the diagnosis failed */
    f = frame(0x632, 4, (const uint8_t[]){0x02, 0x04, 0x1A, 0x00});
    vendor_io_on_frame(&io, &f, &in);
    assert_true(in.level[1]);
    assert_double_near(in.level_cm[1], 9.5, 1e-9);
    assert_int_equal(in.level_flags[1], RIG_LEVEL_SENSOR_FAULT);
    /* LT1_PV {Status 0, LevelMM -5.0}: below the tank bottom, as our sensors say it */
    f = frame(0x631, 4, (const uint8_t[]){0x00, 0x00, 0x32, 0x00});
    vendor_io_on_frame(&io, &f, &in);
    assert_double_near(in.level_cm[0], 0.0, 1e-12);
    assert_int_equal(in.level_flags[0], RIG_LEVEL_UNDER_RANGE);
    /* DRIVE_STATUS {Running 1, Tripped 0, FlowMeas 95.64}; then {Tripped 1, FlowMeas 0} */
    f = frame(0x210, 8, (const uint8_t[]){0x01, 0x00, 0x4A, 0xB8, 0, 0, 0, 0});
    vendor_io_on_frame(&io, &f, &in);
    assert_true(in.pump_fb && !in.level[0]);
    assert_double_near(in.flow_cm3s, 95.64, 1e-9);
    assert_int_equal(in.pump_state, RIG_PUMP_RUNNING);
    assert_int_equal(in.sync_echo, 7);
    f = frame(0x210, 8, (const uint8_t[]){0x02, 0, 0, 0, 0, 0, 0, 0});
    vendor_io_on_frame(&io, &f, &in);
    assert_int_equal(in.pump_state, RIG_PUMP_FAULT);
    assert_int_equal(vendor_io_stats(&io)->frames, 5);
    /* not ours */
    f = frame(0x123, 4, (const uint8_t[]){0, 0, 0, 0});
    assert_false(vendor_io_owns(&io, 0x123));
    vendor_io_on_frame(&io, &f, &in);
    assert_false(in.level[0] || in.level[1] || in.pump_fb || in.bad_level[0] || in.bad_pump_fb);
}

static void short_frames_and_values_outside_the_dbc_are_bad(void **state)
{
    (void)state;
    const vendor_map_t map = example_map();
    vendor_io_t io;
    vendor_io_init(&io, &map);
    vendor_io_input_t in;
    struct can_frame f = frame(0x631, 3, (const uint8_t[]){0x00, 0x05, 0x36});
    vendor_io_on_frame(&io, &f, &in);
    assert_true(in.bad_level[0] && !in.level[0]);
    assert_int_equal(vendor_io_stats(&io)->bad_dlc, 1);
    /* LevelMM raw 0x7FFF = 3276.7 mm - 10: 326.7 cm, outside [-10, 60] cm */
    f = frame(0x632, 4, (const uint8_t[]){0x00, 0x7F, 0xFF, 0x00});
    vendor_io_on_frame(&io, &f, &in);
    assert_true(in.bad_level[1] && !in.level[1]);
    /* FlowMeas raw 0xFFFF = 327.675 cm^3/s, above 320 */
    f = frame(0x210, 8, (const uint8_t[]){0x00, 0x00, 0xFF, 0xFF, 0, 0, 0, 0});
    vendor_io_on_frame(&io, &f, &in);
    assert_true(in.bad_pump_fb && !in.pump_fb);
    assert_int_equal(vendor_io_stats(&io)->out_of_range, 2);
    assert_int_equal(vendor_io_stats(&io)->frames, 0);
}

static void encodes_the_command_as_cantools(void **state)
{
    (void)state;
    const vendor_map_t map = example_map();
    vendor_io_t io;
    vendor_io_init(&io, &map);
    struct can_frame f;
    /* cantools: DRIVE_SETPOINT {RunCmd 1, SpeedRef 101.5} */
    assert_int_equal(vendor_io_encode_cmd(&io, 101.5, true, &f), VENDOR_IO_OK);
    assert_int_equal(f.can_id, 0x200);
    assert_int_equal(f.can_dlc, 8);
    const uint8_t run[8] = {0x80, 0x00, 0x4F, 0x4C, 0, 0, 0, 0};
    assert_memory_equal(f.data, run, 8);
    /* A flow the signal cannot carry: 0 and off go out */
    const uint8_t stop[8] = {0};
    assert_int_equal(vendor_io_encode_cmd(&io, 400.0, true, &f), VENDOR_IO_ERR_RANGE);
    assert_memory_equal(f.data, stop, 8);
    assert_int_equal(vendor_io_encode_cmd(&io, -1.0, true, &f), VENDOR_IO_ERR_RANGE);
    assert_memory_equal(f.data, stop, 8);
    assert_int_equal(vendor_io_stats(&io)->cmd_refused, 2);
    /* and the emulated drive reads back what was sent */
    vendor_node_t drive;
    vendor_node_init(&drive, &map);
    assert_int_equal(vendor_io_encode_cmd(&io, 101.5, true, &f), VENDOR_IO_OK);
    double q = 0.0;
    bool en = false;
    assert_true(vendor_node_decode_cmd(&drive, &f, &q, &en));
    assert_double_near(q, 101.5, 1e-9);
    assert_true(en);
    f.can_dlc = 7;
    assert_false(vendor_node_decode_cmd(&drive, &f, &q, &en));
}

static void the_map_refuses_with_the_key(void **state)
{
    (void)state;
    const char *text[VENDOR_MAP_COUNT];
    int64_t ok[VENDOR_MAP_COUNT] = {0};
    vendor_map_t map;
    tank_error_t err;
    memcpy(text, EXAMPLE, sizeof text);
    text[VENDOR_MAP_FLOW_FB] = "";
    assert_int_equal(vendor_map_parse(text, ok, &map, &err), VENDOR_MAP_ERR_CONFIG);
    assert_non_null(strstr(err.message, "vendor.flow_fb is empty"));
    memcpy(text, EXAMPLE, sizeof text);
    text[VENDOR_MAP_ENABLE] = "id=0x201 dlc=8 start=7 length=1 order=big";
    assert_int_equal(vendor_map_parse(text, ok, &map, &err), VENDOR_MAP_ERR_CONFIG);
    assert_non_null(strstr(err.message, "vendor.enable (ID 0x201) is not in the message of vendor.flow_cmd"));
    memcpy(text, EXAMPLE, sizeof text);
    text[VENDOR_MAP_H1_STATUS] =
        "id=0x631 dlc=4 start=15 length=8 order=big cycle_ms=10"; /* LevelMM's bits */
    assert_int_equal(vendor_map_parse(text, ok, &map, &err), VENDOR_MAP_ERR_CONFIG);
    assert_non_null(strstr(err.message, "vendor.h1 and vendor.h1_status share bits"));
    memcpy(text, EXAMPLE, sizeof text);
    text[VENDOR_MAP_H1] = "id=0x080 dlc=4 start=15 length=16 order=big"; /* our SYNC */
    text[VENDOR_MAP_H1_STATUS] = "";
    assert_int_equal(vendor_map_parse(text, ok, &map, &err), VENDOR_MAP_ERR_CONFIG);
    assert_non_null(strstr(err.message, "vendor.h1: ID 0x080 is SYNC"));
    memcpy(text, EXAMPLE, sizeof text);
    text[VENDOR_MAP_FLOW_FB] = "id=0x632 dlc=4 start=31 length=8 order=big cycle_ms=10";
    text[VENDOR_MAP_PUMP_FAULT] = "";
    assert_int_equal(vendor_map_parse(text, ok, &map, &err), VENDOR_MAP_ERR_CONFIG);
    assert_non_null(strstr(err.message, "vendor.flow_fb: its message carries a level too"));
    memcpy(text, EXAMPLE, sizeof text);
    ok[VENDOR_MAP_PUMP_FAULT] = 2; /* a 1-bit signal */
    assert_int_equal(vendor_map_parse(text, ok, &map, &err), VENDOR_MAP_ERR_CONFIG);
    assert_non_null(strstr(err.message, "vendor.pump_fault_ok = 2 does not fit"));
}

/* The emulator's nodes -> vendor frames -> vendor_io -> the supervisor, one period. */
typedef struct {
    supervisor_t sup;
    vendor_node_t plant;
    vendor_io_t io;
    uint64_t now_us;
    bool level_sent[2];
    bool short_h2; /* cut LT2_PV to 3 bytes */
    supervisor_output_t out;
} loop_t;

static void loop_feed(loop_t *l, const vendor_io_input_t *in)
{
    for (int i = 0; i < 2; i++) {
        if (in->bad_level[i]) {
            supervisor_on_bad_frame(&l->sup, i == 0 ? SUPERVISOR_STREAM_LEVEL1 : SUPERVISOR_STREAM_LEVEL2);
        } else if (in->level[i]) {
            supervisor_on_heartbeat(&l->sup, i == 0 ? SUPERVISOR_NODE_LEVEL1 : SUPERVISOR_NODE_LEVEL2,
                                    SUPERVISOR_NMT_OPERATIONAL, false, l->now_us);
            (void)supervisor_on_level(&l->sup, i + 1, in->level_cm[i], in->level_flags[i], E2E_UNPROTECTED,
                                      l->now_us);
        }
    }
    if (in->pump_fb) {
        supervisor_on_heartbeat(&l->sup, SUPERVISOR_NODE_PUMP, SUPERVISOR_NMT_OPERATIONAL, false, l->now_us);
        (void)supervisor_on_pump_fb(&l->sup, in->flow_cm3s, in->pump_state, 0u, E2E_UNPROTECTED, l->now_us);
    }
}

static void loop_period(loop_t *l)
{
    const double levels[2] = {13.6, 9.0};
    const bool faults[2] = {false, false};
    struct can_frame frames[VENDOR_NODE_LEVEL_FRAMES];
    const size_t n = vendor_node_levels(&l->plant, l->level_sent, levels, faults, frames);
    vendor_io_input_t in;
    for (size_t k = 0; k < n; k++) {
        if (l->short_h2 && frames[k].can_id == 0x632) {
            frames[k].can_dlc = 3;
        }
        vendor_io_on_frame(&l->io, &frames[k], &in);
        loop_feed(l, &in);
    }
    struct can_frame drive;
    vendor_node_drive(&l->plant, 0.0, false, &drive);
    vendor_io_on_frame(&l->io, &drive, &in);
    loop_feed(l, &in);
    /* our LEVEL_SWITCH node (native, with E2E) and its heartbeat */
    (void)supervisor_on_level_switch(&l->sup, SUPERVISOR_SWITCH_HEALTHY, SUPERVISOR_SWITCH_HEALTHY, false,
                                     E2E_OK, l->now_us);
    supervisor_on_heartbeat(&l->sup, SUPERVISOR_NODE_SWITCH, SUPERVISOR_NMT_OPERATIONAL, false, l->now_us);
    supervisor_step(&l->sup, l->now_us, &l->out);
    supervisor_commanded(&l->sup, 0.0);
    l->now_us += 10000u;
}

static loop_t *loop_new(void)
{
    static loop_t l;
    memset(&l, 0, sizeof l);
    /* test_supervisor's limits, but the controller's default switch and heartbeat timeouts
     * (supervisor.switch_timeout 0.5 s, supervisor.heartbeat_timeout 1.75 s): the LEVEL_SWITCH node here is
     * our native one beside the vendor's */
    supervisor_config_t c = supervisor_fixture_config();
    c.switch_timeout_us = 500000u;
    c.heartbeat_timeout_us = 1750000u;
    assert_int_equal(supervisor_init(&l.sup, &c), SUPERVISOR_OK);
    const vendor_map_t map = example_map();
    vendor_node_init(&l.plant, &map);
    vendor_io_init(&l.io, &map);
    l.level_sent[0] = l.level_sent[1] = true;
    return &l;
}

static void a_silent_transmitter_times_out_through_the_supervisor(void **state)
{
    (void)state;
    loop_t *l = loop_new();
    for (int i = 0; i < 50; i++) {
        loop_period(l);
    }
    assert_int_equal(l->out.state, SUPERVISOR_RUN);
    assert_int_equal(l->out.fault_bits, 0);
    assert_double_near(supervisor_level_cm(&l->sup, 2), 9.0, 1e-9);
    l->level_sent[0] = false; /* transmitter 1 goes silent at 0.5 s */
    const uint64_t silent_us = l->now_us;
    while (l->out.state == SUPERVISOR_RUN && l->now_us < silent_us + 1000000u) {
        loop_period(l);
    }
    assert_int_equal(l->out.state, SUPERVISOR_SAFE);
    assert_int_equal(l->out.safe_cause, CTRL_FAULT_LEVEL1_TIMEOUT);
    /* after level_timeout (0.1 s) since the last frame, not before */
    assert_true(l->now_us - 10000u >= silent_us + 100000u - 10000u);
    assert_true(l->now_us - 10000u <= silent_us + 100000u + 10000u);
}

static void short_frames_trip_their_stream(void **state)
{
    (void)state;
    loop_t *l = loop_new();
    for (int i = 0; i < 20; i++) {
        loop_period(l);
    }
    assert_int_equal(l->out.state, SUPERVISOR_RUN);
    l->short_h2 = true;
    for (int i = 0; i < 3; i++) {
        loop_period(l);
    }
    assert_int_equal(l->out.state, SUPERVISOR_SAFE);
    assert_int_equal(l->out.safe_cause, CTRL_FAULT_E2E_LEVEL2); /* e2e_error_limit (3) bad frames in a row */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(decodes_cantools_frames),
        cmocka_unit_test(short_frames_and_values_outside_the_dbc_are_bad),
        cmocka_unit_test(encodes_the_command_as_cantools),
        cmocka_unit_test(the_map_refuses_with_the_key),
        cmocka_unit_test(a_silent_transmitter_times_out_through_the_supervisor),
        cmocka_unit_test(short_frames_trip_their_stream),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
