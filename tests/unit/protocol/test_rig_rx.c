/* rig_rx_t: decode + per-stream E2E checking + statistics, driven with a fake clock. */
#include "test_util.h"

#include <string.h>

#include "rig.h"
#include "rig_rx.h"

#define LEVEL_TIMEOUT_US 50000u
#define HB_TIMEOUT_US 300000u

typedef struct {
    rig_rx_t rx;
    rig_tx_state_t tx;
} fixture_t;

static int setup(void **state)
{
    static fixture_t fx;
    memset(&fx, 0, sizeof fx);
    const rig_rx_stream_config_t streams[] = {
        {.id = 0x110, .timeout_us = LEVEL_TIMEOUT_US, .max_delta = 1},
        {.id = 0x111, .timeout_us = LEVEL_TIMEOUT_US, .max_delta = 2},
        {.id = 0x120, .timeout_us = 0, .max_delta = 0},
        {.id = 0x702, .timeout_us = HB_TIMEOUT_US, .max_delta = 0},
    };
    const rig_rx_config_t cfg = {.streams = streams, .n_streams = sizeof streams / sizeof streams[0]};
    if (rig_rx_init(&fx.rx, &cfg) != RIG_OK) {
        return -1;
    }
    rig_tx_init(&fx.tx);
    *state = &fx;
    return 0;
}

static struct can_frame level_frame(fixture_t *fx, rig_node_t node, double level_cm)
{
    const rig_msg_t m = {.kind = RIG_MSG_LEVEL, .node = node, .level = {.level_cm = level_cm}};
    struct can_frame f;
    assert_int_equal(rig_encode(&m, &fx->tx, &f, NULL), RIG_OK);
    return f;
}

static void test_init_rejects_bad_config(void **state)
{
    (void)state;
    rig_rx_t rx;
    const rig_rx_stream_config_t unknown[] = {{.id = 0x123}};
    rig_rx_config_t cfg = {.streams = unknown, .n_streams = 1};
    assert_int_equal(rig_rx_init(&rx, &cfg), RIG_ERR_CONFIG);
    const rig_rx_stream_config_t dup[] = {{.id = 0x110}, {.id = 0x110}};
    cfg = (rig_rx_config_t){.streams = dup, .n_streams = 2};
    assert_int_equal(rig_rx_init(&rx, &cfg), RIG_ERR_CONFIG);
    const rig_rx_stream_config_t bad_delta[] = {{.id = 0x110, .max_delta = 15}};
    cfg = (rig_rx_config_t){.streams = bad_delta, .n_streams = 1};
    assert_int_equal(rig_rx_init(&rx, &cfg), RIG_ERR_CONFIG);
    cfg = (rig_rx_config_t){.streams = dup, .n_streams = 0};
    assert_int_equal(rig_rx_init(&rx, &cfg), RIG_ERR_CONFIG);
    cfg = (rig_rx_config_t){.streams = dup, .n_streams = RIG_RX_MAX_STREAMS + 1u};
    assert_int_equal(rig_rx_init(&rx, &cfg), RIG_ERR_CONFIG);
}

static void test_sequence_of_verdicts(void **state)
{
    fixture_t *fx = *state;
    rig_msg_t out;
    e2e_verdict_t v;
    struct can_frame f0 = level_frame(fx, RIG_NODE_LEVEL1, 10.0);
    assert_int_equal(rig_rx_process(&fx->rx, &f0, 0, &out, &v), RIG_OK);
    assert_int_equal(v, E2E_INITIAL);
    assert_double_near(out.level.level_cm, 10.0, 1e-9);

    struct can_frame f1 = level_frame(fx, RIG_NODE_LEVEL1, 10.5);
    assert_int_equal(rig_rx_process(&fx->rx, &f1, 10000, &out, &v), RIG_OK);
    assert_int_equal(v, E2E_OK);
    assert_int_equal(rig_rx_process(&fx->rx, &f1, 20000, &out, &v), RIG_OK);
    assert_int_equal(v, E2E_REPEATED);

    (void)level_frame(fx, RIG_NODE_LEVEL1, 11.0); /* lost */
    (void)level_frame(fx, RIG_NODE_LEVEL1, 11.5); /* lost */
    struct can_frame f4 = level_frame(fx, RIG_NODE_LEVEL1, 12.0);
    assert_int_equal(rig_rx_process(&fx->rx, &f4, 30000, &out, &v), RIG_OK);
    assert_int_equal(v, E2E_WRONG_SEQUENCE);

    struct can_frame bad = level_frame(fx, RIG_NODE_LEVEL1, 12.5);
    bad.data[3] ^= 0x01; /* Level high byte, inside the 4-byte frame */
    assert_int_equal(rig_rx_process(&fx->rx, &bad, 40000, &out, &v), RIG_ERR_CRC);
    assert_int_equal(v, E2E_CRC_ERROR);

    const rig_stream_stats_t *s = rig_rx_stats(&fx->rx, 0x110);
    assert_non_null(s);
    assert_int_equal(s->frames, 5);
    assert_int_equal(s->bytes, 5u * TANK_RIG_LEVEL1_LENGTH);
    assert_int_equal(s->e2e[E2E_INITIAL], 1);
    assert_int_equal(s->e2e[E2E_OK], 1);
    assert_int_equal(s->e2e[E2E_REPEATED], 1);
    assert_int_equal(s->e2e[E2E_WRONG_SEQUENCE], 1);
    assert_int_equal(s->e2e[E2E_CRC_ERROR], 1);
    assert_int_equal(s->lost_frames, 2);
    assert_int_equal(s->drops, 1);
    assert_int_equal(s->decode_errors, 0);
}

static void test_max_delta_per_stream(void **state)
{
    fixture_t *fx = *state;
    rig_msg_t out;
    e2e_verdict_t v;
    struct can_frame f = level_frame(fx, RIG_NODE_LEVEL2, 5.0);
    assert_int_equal(rig_rx_process(&fx->rx, &f, 0, &out, &v), RIG_OK);
    (void)level_frame(fx, RIG_NODE_LEVEL2, 5.0); /* one lost: within max_delta 2 */
    f = level_frame(fx, RIG_NODE_LEVEL2, 5.0);
    assert_int_equal(rig_rx_process(&fx->rx, &f, 10000, &out, &v), RIG_OK);
    assert_int_equal(v, E2E_OK);
    assert_int_equal(rig_rx_stats(&fx->rx, 0x111)->lost_frames, 1);
}

static void test_decode_errors_are_counted(void **state)
{
    fixture_t *fx = *state;
    rig_msg_t out;
    e2e_verdict_t v;
    struct can_frame f = level_frame(fx, RIG_NODE_LEVEL1, 5.0);
    f.can_dlc = 6;
    assert_int_equal(rig_rx_process(&fx->rx, &f, 0, &out, &v), RIG_ERR_DLC);
    assert_int_equal(v, E2E_NONE);
    f = level_frame(fx, RIG_NODE_LEVEL1, 5.0);
    f.data[2] = 0xFF;
    f.data[3] = 0xFF;
    f.data[0] = e2e_payload_crc(0x110, f.data, TANK_RIG_LEVEL1_LENGTH);
    assert_int_equal(rig_rx_process(&fx->rx, &f, 0, &out, &v), RIG_ERR_RANGE);
    assert_string_equal(out.bad_signal, "Level");
    assert_int_equal(v, E2E_INITIAL); /* the transport was fine */
    const rig_stream_stats_t *s = rig_rx_stats(&fx->rx, 0x110);
    assert_int_equal(s->decode_errors, 2);
    assert_int_equal(s->drops, 2);

    struct can_frame unknown = {.can_id = 0x7FF, .can_dlc = 8};
    assert_int_equal(rig_rx_process(&fx->rx, &unknown, 0, &out, &v), RIG_ERR_UNKNOWN_ID);
    assert_int_equal(fx->rx.unknown_frames, 1);
    const rig_msg_t sp = {.kind = RIG_MSG_SETPOINT, .node = RIG_NODE_HMI, .setpoint = {.h2_cm = 10.0}};
    struct can_frame sf;
    assert_int_equal(rig_encode(&sp, &fx->tx, &sf, NULL), RIG_OK);
    assert_int_equal(rig_rx_process(&fx->rx, &sf, 0, &out, &v), RIG_ERR_NOT_SUBSCRIBED);
    assert_int_equal(fx->rx.unsubscribed_frames, 1);
    assert_null(rig_rx_stats(&fx->rx, 0x150));
}

static void test_timeouts_with_fake_clock(void **state)
{
    fixture_t *fx = *state;
    rig_msg_t out;
    e2e_verdict_t v;
    canid_t ids[4];
    uint64_t now_us = 1000000u;
    assert_int_equal(rig_rx_poll_timeouts(&fx->rx, now_us, ids, 4), 0);

    /* Level 1 keeps sending, level 2 and the heartbeat stay silent. */
    for (int i = 1; i <= 6; ++i) {
        now_us += 10000u;
        struct can_frame f = level_frame(fx, RIG_NODE_LEVEL1, 9.0);
        assert_int_equal(rig_rx_process(&fx->rx, &f, now_us, &out, &v), RIG_OK);
    }
    assert_int_equal(rig_rx_poll_timeouts(&fx->rx, now_us, ids, 4), 1);
    assert_int_equal(ids[0], 0x111);

    /* The heartbeat (no E2E) times out after its own timeout; a heartbeat frame refreshes it. */
    now_us = 1000000u + HB_TIMEOUT_US + 1u;
    const size_t n = rig_rx_poll_timeouts(&fx->rx, now_us, ids, 4);
    assert_int_equal(n, 3);
    const rig_msg_t hb = {
        .kind = RIG_MSG_HEARTBEAT, .node = RIG_NODE_PUMP, .heartbeat = {.state = RIG_NMT_OPERATIONAL}};
    struct can_frame hf;
    assert_int_equal(rig_encode(&hb, &fx->tx, &hf, NULL), RIG_OK);
    assert_int_equal(rig_rx_process(&fx->rx, &hf, now_us, &out, &v), RIG_OK);
    assert_int_equal(v, E2E_NONE);
    assert_int_equal(rig_rx_poll_timeouts(&fx->rx, now_us, NULL, 0), 2);
    assert_int_equal(rig_rx_stats(&fx->rx, 0x111)->e2e[E2E_TIMEOUT], 1);
    assert_int_equal(rig_rx_stats(&fx->rx, 0x702)->e2e[E2E_TIMEOUT], 1);
    /* A level frame after a long silence that nobody polled: INITIAL, and one more timeout episode. */
    struct can_frame late = level_frame(fx, RIG_NODE_LEVEL2, 9.0);
    assert_int_equal(rig_rx_process(&fx->rx, &late, now_us, &out, &v), RIG_OK);
    assert_int_equal(v, E2E_INITIAL);
    late = level_frame(fx, RIG_NODE_LEVEL2, 9.0);
    assert_int_equal(rig_rx_process(&fx->rx, &late, now_us + 10u * LEVEL_TIMEOUT_US, &out, &v), RIG_OK);
    assert_int_equal(v, E2E_INITIAL);
    assert_int_equal(rig_rx_stats(&fx->rx, 0x111)->e2e[E2E_TIMEOUT], 2);
    /* PUMP_FB has no timeout configured. */
    assert_int_equal(rig_rx_stats(&fx->rx, 0x120)->e2e[E2E_TIMEOUT], 0);
}

/* One-shot senders (each `tank-bus send-reset` is a new process, counter 0) on an event-driven command
 * stream configured as the controller does: accepted after 0.5 s of silence, a reused counter within it is
 * a duplicate, another counter is OK. Never a TIMEOUT. */
static void test_one_shot_senders_on_an_event_stream(void **state)
{
    (void)state;
    const rig_rx_stream_config_t streams[] = {
        {.id = 0x151, .timeout_us = 500000u, .max_delta = 14, .event_driven = true}};
    rig_rx_t rx;
    assert_int_equal(rig_rx_init(&rx, &(rig_rx_config_t){.streams = streams, .n_streams = 1}), RIG_OK);
    const rig_msg_t reset = {
        .kind = RIG_MSG_CTRL_CMD, .node = RIG_NODE_HMI, .ctrl_cmd = {RIG_CTRL_CMD_RESET}};
    const struct {
        uint64_t t_us;
        uint8_t counter;
        e2e_verdict_t verdict;
    } sends[] = {
        {1000000u, 0, E2E_INITIAL},  /* first sender */
        {1300000u, 0, E2E_REPEATED}, /* second sender within 0.5 s, same counter: a duplicate */
        {1400000u, 1, E2E_OK},       /* third sender within 0.5 s with --counter 1 */
        {1900001u, 0, E2E_INITIAL},  /* fourth sender after more than 0.5 s: new sequence */
        {9000000u, 0, E2E_INITIAL},  /* long silence is normal on an event stream */
    };
    for (size_t i = 0; i < sizeof sends / sizeof sends[0]; ++i) {
        rig_tx_state_t tx;
        rig_tx_init(&tx);
        assert_true(rig_tx_set_counter(&tx, 0x151, sends[i].counter));
        struct can_frame f;
        assert_int_equal(rig_encode(&reset, &tx, &f, NULL), RIG_OK);
        rig_msg_t out;
        e2e_verdict_t v;
        assert_int_equal(rig_rx_process(&rx, &f, sends[i].t_us, &out, &v), RIG_OK);
        assert_int_equal(v, sends[i].verdict);
        assert_int_equal(out.ctrl_cmd.command, RIG_CTRL_CMD_RESET);
        assert_int_equal(rig_rx_poll_timeouts(&rx, sends[i].t_us + 5000000u, NULL, 0), 0);
    }
    const rig_stream_stats_t *st = rig_rx_stats(&rx, 0x151);
    assert_int_equal(st->e2e[E2E_INITIAL], 3);
    assert_int_equal(st->e2e[E2E_REPEATED], 1);
    assert_int_equal(st->e2e[E2E_OK], 1);
    assert_int_equal(st->e2e[E2E_TIMEOUT], 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_init_rejects_bad_config),
        cmocka_unit_test_setup(test_sequence_of_verdicts, setup),
        cmocka_unit_test_setup(test_max_delta_per_stream, setup),
        cmocka_unit_test_setup(test_decode_errors_are_counted, setup),
        cmocka_unit_test_setup(test_timeouts_with_fake_clock, setup),
        cmocka_unit_test(test_one_shot_senders_on_an_event_stream),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
