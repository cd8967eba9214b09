/* bus_inject: the bus-level faults land in the controller periods asked for, with the frames stated. */
#include "test_util.h"

#include <math.h>
#include <string.h>

#include "bus_inject.h"
#include "e2e.h"
#include "rig_rx.h"
#include "tank_rig.h"

static bus_inject_t inj;
static struct can_frame out[BUS_INJECT_MAX_OUT];

static struct can_frame sync_frame(uint8_t n)
{
    struct can_frame f;
    memset(&f, 0, sizeof f);
    f.can_id = TANK_RIG_SYNC_FRAME_ID;
    f.can_dlc = 1;
    f.data[0] = n;
    return f;
}

static struct can_frame level2_frame(rig_tx_state_t *tx, double level_cm)
{
    rig_msg_t m;
    memset(&m, 0, sizeof m);
    m.kind = RIG_MSG_LEVEL;
    m.node = RIG_NODE_LEVEL2;
    m.level.level_cm = level_cm;
    struct can_frame f;
    assert_int_equal(rig_encode(&m, tx, &f, NULL), RIG_OK);
    return f;
}

/* The flood starts in the period of --at, sends 90 % of 500 kbit/s worth of frames per controller second
 * and stops at the end of the window, across the 8-bit SYNC wrap-around. */
static void test_flood_in_its_window(void **state)
{
    (void)state;
    bus_inject_config_t cfg;
    bus_inject_default_config(BUS_INJECT_FLOOD, &cfg);
    cfg.at_s = 2.0;
    cfg.duration_s = 3.0;
    assert_int_equal(bus_inject_init(&inj, &cfg), BUS_INJECT_OK);
    size_t total = 0;
    unsigned first = 0, last = 0;
    for (unsigned k = 0; k < 700; ++k) {
        const struct can_frame s = sync_frame((uint8_t)k);
        bus_inject_link_t link;
        const size_t n = bus_inject_on_frame(&inj, &s, out, BUS_INJECT_MAX_OUT, &link);
        assert_int_equal(link, BUS_INJECT_LINK_KEEP);
        if (n > 0) {
            if (total == 0) {
                first = k;
            }
            last = k;
            assert_int_equal(out[0].can_id, BUS_INJECT_FLOOD_ID);
            assert_int_equal(out[0].can_dlc, 8);
        }
        total += n;
    }
    assert_int_equal(first, 200);
    assert_int_equal(last, 499);
    assert_true(fabs((double)total - 3.0 * BUS_INJECT_FLOOD_RATE_HZ) <= 1.0);
    assert_true(bus_inject_finished(&inj));
}

/* Garbage never forms a frame the E2E check accepts, and never a SYNC. */
static void test_garbage_is_never_valid(void **state)
{
    (void)state;
    bus_inject_config_t cfg;
    bus_inject_default_config(BUS_INJECT_GARBAGE, &cfg);
    cfg.at_s = 0.0;
    cfg.duration_s = 100.0;
    cfg.rate_hz = 10000.0;
    assert_int_equal(bus_inject_init(&inj, &cfg), BUS_INJECT_OK);
    size_t aimed = 0;
    for (unsigned k = 0; k < 300; ++k) {
        const struct can_frame s = sync_frame((uint8_t)k);
        bus_inject_link_t link;
        const size_t n = bus_inject_on_frame(&inj, &s, out, BUS_INJECT_MAX_OUT, &link);
        assert_int_equal(n, 100);
        for (size_t i = 0; i < n; ++i) {
            assert_int_not_equal(out[i].can_id, TANK_RIG_SYNC_FRAME_ID);
            const rig_frame_info_t *info = rig_frame_info(out[i].can_id);
            if (info == NULL || !info->e2e) {
                continue;
            }
            aimed += out[i].can_id == TANK_RIG_LEVEL2_FRAME_ID;
            rig_msg_t m;
            assert_int_not_equal(rig_decode(&out[i], &m), RIG_OK);
        }
    }
    assert_true(aimed > 1000);
}

/* The forger follows each genuine LEVEL2 with level 0, the next counter and a correct CRC, so that the
 * controller's checker takes the forged frame as OK and the next genuine one as REPEATED. */
static void test_forge_follows_each_genuine_frame(void **state)
{
    (void)state;
    bus_inject_config_t cfg;
    bus_inject_default_config(BUS_INJECT_FORGE, &cfg);
    cfg.at_s = 0.05;
    cfg.duration_s = 1.0;
    assert_int_equal(bus_inject_init(&inj, &cfg), BUS_INJECT_OK);
    rig_tx_state_t plant;
    rig_tx_init(&plant);
    const rig_rx_stream_config_t streams[] = {{.id = TANK_RIG_LEVEL2_FRAME_ID, .max_delta = 2}};
    const rig_rx_config_t rx_cfg = {.streams = streams, .n_streams = 1};
    static rig_rx_t rx;
    assert_int_equal(rig_rx_init(&rx, &rx_cfg), RIG_OK);
    unsigned forged = 0, repeated = 0;
    for (unsigned k = 0; k < 50; ++k) {
        const struct can_frame s = sync_frame((uint8_t)k);
        bus_inject_link_t link;
        assert_int_equal(bus_inject_on_frame(&inj, &s, out, BUS_INJECT_MAX_OUT, &link), 0);
        const struct can_frame genuine = level2_frame(&plant, 9.0);
        rig_msg_t m;
        e2e_verdict_t v;
        (void)rig_rx_process(&rx, &genuine, k * 10000u, &m, &v);
        repeated += v == E2E_REPEATED;
        const size_t n = bus_inject_on_frame(&inj, &genuine, out, BUS_INJECT_MAX_OUT, &link);
        if (k < 5) {
            assert_int_equal(n, 0);
            continue;
        }
        assert_int_equal(n, 1);
        assert_int_equal(rig_rx_process(&rx, &out[0], k * 10000u + 1u, &m, &v), RIG_OK);
        assert_int_equal(v, E2E_OK);
        assert_double_near(m.level.level_cm, 0.0, 0.0);
        ++forged;
    }
    assert_int_equal(forged, 45);
    assert_true(repeated >= 44);
}

/* A duplicate node keeps its own counter (0, 1, 2, ...) and copies the genuine reading. */
static void test_duplicate_has_its_own_counter(void **state)
{
    (void)state;
    bus_inject_config_t cfg;
    bus_inject_default_config(BUS_INJECT_DUPLICATE, &cfg);
    cfg.at_s = 0.0;
    assert_int_equal(bus_inject_init(&inj, &cfg), BUS_INJECT_OK);
    rig_tx_state_t plant;
    rig_tx_init(&plant);
    (void)rig_tx_set_counter(&plant, TANK_RIG_LEVEL2_FRAME_ID, 7);
    const struct can_frame s = sync_frame(0);
    bus_inject_link_t link;
    (void)bus_inject_on_frame(&inj, &s, out, BUS_INJECT_MAX_OUT, &link);
    for (unsigned k = 0; k < 3; ++k) {
        const struct can_frame genuine = level2_frame(&plant, 9.5);
        assert_int_equal(bus_inject_on_frame(&inj, &genuine, out, BUS_INJECT_MAX_OUT, &link), 1);
        rig_msg_t m;
        assert_int_equal(rig_decode(&out[0], &m), RIG_OK);
        assert_int_equal(m.e2e_counter, k);
        assert_double_near(m.level.level_cm, 9.5, 1e-9);
    }
}

/* Error frames and bus-off: CAN_ERR_FLAG frames the socket's error filter passes; bus-off asks once. */
static void test_error_frames_and_bus_off(void **state)
{
    (void)state;
    bus_inject_config_t cfg;
    bus_inject_default_config(BUS_INJECT_ERROR_FRAMES, &cfg);
    cfg.at_s = 0.0;
    assert_int_equal(bus_inject_init(&inj, &cfg), BUS_INJECT_OK);
    const struct can_frame s0 = sync_frame(0);
    bus_inject_link_t link;
    assert_int_equal(bus_inject_on_frame(&inj, &s0, out, BUS_INJECT_MAX_OUT, &link), 1);
    assert_true((out[0].can_id & CAN_ERR_FLAG) != 0u);
    assert_true((out[0].can_id & CAN_ERR_BUSERROR) != 0u);
    bus_inject_default_config(BUS_INJECT_BUS_OFF, &cfg);
    cfg.at_s = 0.02;
    assert_int_equal(bus_inject_init(&inj, &cfg), BUS_INJECT_OK);
    size_t n = 0;
    for (unsigned k = 0; k < 5; ++k) {
        const struct can_frame s = sync_frame((uint8_t)k);
        n = bus_inject_on_frame(&inj, &s, out, BUS_INJECT_MAX_OUT, &link);
        if (k == 2) {
            assert_int_equal(n, 1);
            assert_int_equal(link, BUS_INJECT_LINK_DOWN);
            assert_true((out[0].can_id & CAN_ERR_BUSOFF) != 0u);
        } else {
            assert_int_equal(link, BUS_INJECT_LINK_KEEP);
        }
    }
    assert_true(bus_inject_finished(&inj));
}

static void test_config_errors(void **state)
{
    (void)state;
    bus_inject_config_t cfg;
    bus_inject_default_config(BUS_INJECT_FLOOD, &cfg);
    cfg.rate_hz = 1e5; /* 1000 per 10 ms period */
    assert_int_equal(bus_inject_init(&inj, &cfg), BUS_INJECT_ERR_RATE);
    bus_inject_default_config(BUS_INJECT_FORGE, &cfg);
    cfg.value_cm = NAN;
    assert_int_equal(bus_inject_init(&inj, &cfg), BUS_INJECT_ERR_VALUE);
    bus_inject_default_config(BUS_INJECT_FLOOD, &cfg);
    cfg.at_s = -1.0;
    assert_int_equal(bus_inject_init(&inj, &cfg), BUS_INJECT_ERR_TIME);
    bus_inject_kind_t kind;
    assert_false(bus_inject_kind_from_name("babble", &kind));
    assert_true(bus_inject_kind_from_name("bus_off", &kind));
    assert_int_equal(kind, BUS_INJECT_BUS_OFF);
    assert_string_equal(bus_inject_kind_name(BUS_INJECT_ERROR_FRAMES), "error_frames");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_flood_in_its_window),
        cmocka_unit_test(test_garbage_is_never_valid),
        cmocka_unit_test(test_forge_follows_each_genuine_frame),
        cmocka_unit_test(test_duplicate_has_its_own_counter),
        cmocka_unit_test(test_error_frames_and_bus_off),
        cmocka_unit_test(test_config_errors),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
