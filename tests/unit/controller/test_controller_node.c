/* controller_node driven in-process with a fake bus, a fake clock and fake telemetry; every frame comes from
 * rig_encode (the real protocol library), as the plant or the HMI would send it. Covers: the frames of a
 * period and their order, every received frame ID, every E2E verdict and the supervisor's answer, commands
 * (CAN, LCM, events), the three time modes (lockstep handshake and timeout, realtime and scaled pacing,
 * overruns), bus failures, shutdown, and no allocation after init. */
#include "../test_util.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "controller_node.h"
#include "fis.h"

/* Counting allocator: after controller_node_init nothing may allocate. ASan brings its own malloc. */
#include "alloc_counter.h"

#define MAX_SENT 8192u
#define LOG_SIZE 65536u
#define PERIOD_US 10000u

typedef struct {
    controller_config_t cfg;
    fuzzy_config_t fis;
    controller_node_t node;
    struct can_frame sent[MAX_SENT];
    size_t n_sent;
    controller_node_bus_result_t result; /* what the fake bus answers */
    uint64_t clock_us;                   /* fake wall clock */
    uint64_t clock_step_us;              /* added after every read (compute time) */
    tankhil_controller_status_t status;  /* last TANK_CONTROLLER_STATUS */
    size_t n_status;
    size_t n_bus_stats;
    int64_t bus_stats_utime;
    char log[LOG_SIZE]; /* every log line, '\n'-terminated */
    size_t log_len;
    /* every send attempt (sent or not): its ID and the waits it was allowed */
    canid_t tried[MAX_SENT];
    unsigned tried_waits[MAX_SENT];
    size_t n_tried;
    /* the receive queue of bus.recv: frames and their ages; flood: it never empties */
    struct can_frame rxq[64];
    uint64_t rxq_age_us[64];
    size_t rxq_len;
    size_t rxq_pos;
    bool flood;
    struct can_frame flood_frame;
    size_t n_recv;
    rig_tx_state_t peer; /* the other nodes' senders */
    bool virtual_bus;    /* what the interface probe would say (controller_node_config_t.virtual_bus) */
    tank_config_events_t events;
    tank_config_event_t event_storage[8];
} fx_t;

/* A full TX queue (ENOBUFS) spends every wait it is allowed and drops the frame. */
static controller_node_bus_result_t fake_send(void *user, const struct can_frame *frame, unsigned max_waits,
                                              unsigned *waits)
{
    fx_t *f = user;
    if (f->n_tried < MAX_SENT) {
        f->tried[f->n_tried] = frame->can_id;
        f->tried_waits[f->n_tried++] = max_waits;
    }
    *waits = f->result == CONTROLLER_NODE_BUS_DROPPED ? max_waits : 0u;
    if (f->result == CONTROLLER_NODE_BUS_SENT && f->n_sent < MAX_SENT) {
        f->sent[f->n_sent++] = *frame;
    }
    return f->result;
}

/* Bounded even when flooding, so that a drain without a bound fails its test instead of hanging. */
#define FLOOD_GIVE_UP 100000u

static controller_node_rx_result_t fake_recv(void *user, struct can_frame *frame, uint64_t *age_us)
{
    fx_t *f = user;
    f->n_recv++;
    if (f->flood && f->n_recv < FLOOD_GIVE_UP) {
        *frame = f->flood_frame;
        *age_us = 0;
        return CONTROLLER_NODE_RX_FRAME;
    }
    if (f->rxq_pos >= f->rxq_len) {
        f->rxq_pos = f->rxq_len = 0;
        return CONTROLLER_NODE_RX_EMPTY;
    }
    *frame = f->rxq[f->rxq_pos];
    *age_us = f->rxq_age_us[f->rxq_pos++];
    return CONTROLLER_NODE_RX_FRAME;
}

static void fake_counters(void *user, can_bus_stats_t *out)
{
    (void)user;
    memset(out, 0, sizeof *out);
    out->error_frames = 7;
}

static uint64_t fake_now(void *user)
{
    fx_t *f = user;
    const uint64_t t = f->clock_us;
    f->clock_us += f->clock_step_us;
    return t;
}

static void fake_status(void *user, const tankhil_controller_status_t *msg)
{
    fx_t *f = user;
    f->status = *msg;
    f->n_status++;
}

static void fake_bus_stats(void *user, const tankhil_bus_stats_t *msg)
{
    fx_t *f = user;
    f->n_bus_stats++;
    f->bus_stats_utime = msg->utime;
    assert_string_equal(msg->node, "CONTROLLER");
    assert_string_equal(msg->iface, "vcanT");
    assert_int_equal(msg->error_frames, 7);
}

static void fake_log(void *user, const char *line)
{
    fx_t *f = user;
    const int n = snprintf(f->log + f->log_len, LOG_SIZE - f->log_len, "%s\n", line);
    assert_true(n > 0 && (size_t)n < LOG_SIZE - f->log_len);
    f->log_len += (size_t)n;
}

static fx_t *fx_new(controller_time_mode_t mode)
{
    fx_t *f = calloc(1, sizeof *f);
    assert_non_null(f);
    tank_error_t err;
    assert_int_equal(controller_config_defaults(&f->cfg, &err), TANK_CONFIG_OK);
    f->cfg.time.mode = (int)mode;
    tank_error_t fe;
    assert_int_equal(fis_load_file(TEST_FIS_PATH, &f->fis, &fe), FIS_OK);
    tank_config_events_init(&f->events, f->event_storage, 8);
    rig_tx_init(&f->peer);
    f->clock_us = 1000000;
    f->virtual_bus = true;
    return f;
}

static void fx_init(fx_t *f)
{
    const controller_node_config_t cfg = {
        .config = &f->cfg,
        .fis = &f->fis,
        .bus = {.send = fake_send, .recv = fake_recv, .counters = fake_counters, .user = f},
        .telemetry = {.status = fake_status, .bus_stats = fake_bus_stats, .log = fake_log, .user = f},
        .clock = {.now_us = fake_now, .user = f},
        .events = &f->events,
        .iface = "vcanT",
        .virtual_bus = f->virtual_bus,
    };
    tank_error_t err;
    if (controller_node_init(&f->node, &cfg, &err) != CONTROLLER_NODE_OK) {
        fail_msg("controller_node_init: %s", err.message);
    }
    controller_node_start(&f->node);
}

static int teardown(void **state)
{
    free(*state);
    return 0;
}

/* ---- the peers: frames as the plant and the HMI send them ---- */

static struct can_frame encode(fx_t *f, const rig_msg_t *msg)
{
    struct can_frame frame;
    assert_int_equal(rig_encode(msg, &f->peer, &frame, NULL), RIG_OK);
    return frame;
}

static void deliver(fx_t *f, const rig_msg_t *msg)
{
    const struct can_frame frame = encode(f, msg);
    controller_node_on_frame(&f->node, &frame);
}

/* Queues a frame for bus.recv, received by the kernel age_us ago. */
static void queue(fx_t *f, const rig_msg_t *msg, uint64_t age_us)
{
    assert_true(f->rxq_len < 64);
    f->rxq[f->rxq_len] = encode(f, msg);
    f->rxq_age_us[f->rxq_len++] = age_us;
}

static rig_msg_t level_msg(rig_node_t node, double level_cm)
{
    rig_msg_t m = {.kind = RIG_MSG_LEVEL, .node = node};
    m.level.level_cm = level_cm;
    return m;
}

static void send_level(fx_t *f, rig_node_t node, double level_cm)
{
    rig_msg_t m = {.kind = RIG_MSG_LEVEL, .node = node};
    m.level.level_cm = level_cm;
    deliver(f, &m);
}

static void send_pump_fb(fx_t *f, double flow, uint8_t echo)
{
    rig_msg_t m = {.kind = RIG_MSG_PUMP_FB, .node = RIG_NODE_PUMP};
    m.pump_fb.flow_cm3s = flow;
    m.pump_fb.status = RIG_PUMP_RUNNING;
    m.pump_fb.sync_echo = echo;
    deliver(f, &m);
}

static void send_heartbeat(fx_t *f, rig_node_t node)
{
    rig_msg_t m = {.kind = RIG_MSG_HEARTBEAT, .node = node};
    m.heartbeat.state = RIG_NMT_OPERATIONAL;
    deliver(f, &m);
}

static void send_heartbeats(fx_t *f)
{
    send_heartbeat(f, RIG_NODE_PUMP);
    send_heartbeat(f, RIG_NODE_LEVEL1);
    send_heartbeat(f, RIG_NODE_LEVEL2);
    send_heartbeat(f, RIG_NODE_SWITCH);
}

static void send_switch(fx_t *f, rig_switch_state_t tank1, rig_switch_state_t tank2)
{
    rig_msg_t m = {.kind = RIG_MSG_LEVEL_SWITCH, .node = RIG_NODE_SWITCH};
    m.level_switch.tank[0] = tank1;
    m.level_switch.tank[1] = tank2;
    deliver(f, &m);
}

static rig_msg_t setpoint_msg(double h2_cm)
{
    rig_msg_t m = {.kind = RIG_MSG_SETPOINT, .node = RIG_NODE_HMI};
    m.setpoint.h2_cm = h2_cm;
    return m;
}

static uint32_t faults(const fx_t *f)
{
    return (uint32_t)f->status.fault_bits;
}

static uint32_t safe_cause(const fx_t *f)
{
    return (uint32_t)f->status.safe_cause;
}

/* The last frame sent with this ID, decoded; false if none. */
static bool last_sent(const fx_t *f, canid_t id, rig_msg_t *out)
{
    for (size_t i = f->n_sent; i-- > 0;) {
        if (f->sent[i].can_id == id) {
            assert_int_equal(rig_decode(&f->sent[i], out), RIG_OK);
            return true;
        }
    }
    return false;
}

static uint8_t last_sync(const fx_t *f)
{
    rig_msg_t m;
    assert_true(last_sent(f, rig_can_id(RIG_MSG_SYNC, RIG_NODE_CONTROLLER), &m));
    return m.sync.counter;
}

static const rig_stream_stats_t *rx_stats(const fx_t *f, rig_msg_kind_t kind, rig_node_t node)
{
    const rig_stream_stats_t *st = rig_rx_stats(&f->node.rx, rig_can_id(kind, node));
    assert_non_null(st);
    return st;
}

/* One lockstep period with a healthy plant at a steady 9 cm: the plant answers the SYNC with levels,
 * heartbeats every 100 ms and PUMP_FB echoing it; the handshake completes. */
static void lockstep_period(fx_t *f)
{
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    controller_node_wait_t w;
    controller_node_wait(&f->node, &w);
    assert_false(w.ready);
    if (controller_node_time_us(&f->node) % 100000u == 0) {
        send_heartbeats(f);
    }
    send_switch(f, RIG_SWITCH_HEALTHY, RIG_SWITCH_HEALTHY);
    send_level(f, RIG_NODE_LEVEL1, 13.6);
    send_level(f, RIG_NODE_LEVEL2, 9.0);
    send_pump_fb(f, f->node.ctrl.telemetry.q_cmd_cm3s, last_sync(f));
    controller_node_wait(&f->node, &w);
    assert_true(w.ready);
}

static void run_to_run(fx_t *f)
{
    send_heartbeats(f);
    for (int i = 0; i < 50 && f->status.state != SUPERVISOR_RUN; i++) {
        lockstep_period(f);
    }
    assert_int_equal(f->status.state, SUPERVISOR_RUN);
}

/* ---- tests ---- */

static void test_rx_ids_are_the_subscribed_frames(void **state)
{
    (void)state;
    canid_t ids[CONTROLLER_NODE_RX_STREAMS];
    assert_int_equal(controller_node_rx_ids(ids, CONTROLLER_NODE_RX_STREAMS), CONTROLLER_NODE_RX_STREAMS);
    const canid_t want[] = {
        rig_can_id(RIG_MSG_LEVEL, RIG_NODE_LEVEL1),
        rig_can_id(RIG_MSG_LEVEL, RIG_NODE_LEVEL2),
        rig_can_id(RIG_MSG_PUMP_FB, RIG_NODE_PUMP),
        rig_can_id(RIG_MSG_SETPOINT, RIG_NODE_HMI),
        rig_can_id(RIG_MSG_CTRL_CMD, RIG_NODE_HMI),
        rig_can_id(RIG_MSG_EMCY, RIG_NODE_PUMP),
        rig_can_id(RIG_MSG_EMCY, RIG_NODE_LEVEL1),
        rig_can_id(RIG_MSG_EMCY, RIG_NODE_LEVEL2),
        rig_can_id(RIG_MSG_EMCY, RIG_NODE_HMI),
        rig_can_id(RIG_MSG_HEARTBEAT, RIG_NODE_PUMP),
        rig_can_id(RIG_MSG_HEARTBEAT, RIG_NODE_LEVEL1),
        rig_can_id(RIG_MSG_HEARTBEAT, RIG_NODE_LEVEL2),
        rig_can_id(RIG_MSG_LEVEL_SWITCH, RIG_NODE_SWITCH),
        rig_can_id(RIG_MSG_EMCY, RIG_NODE_SWITCH),
        rig_can_id(RIG_MSG_HEARTBEAT, RIG_NODE_SWITCH),
        rig_can_id(RIG_MSG_NODE_INFO, RIG_NODE_PUMP),
        rig_can_id(RIG_MSG_NODE_INFO, RIG_NODE_LEVEL1),
        rig_can_id(RIG_MSG_NODE_INFO, RIG_NODE_LEVEL2),
        rig_can_id(RIG_MSG_NODE_INFO, RIG_NODE_SWITCH),
        rig_can_id(RIG_MSG_NODE_INFO, RIG_NODE_HMI),
    };
    for (size_t i = 0; i < CONTROLLER_NODE_RX_STREAMS; i++) {
        assert_int_equal(ids[i], want[i]);
    }
    canid_t few[2];
    assert_int_equal(controller_node_rx_ids(few, 2), CONTROLLER_NODE_RX_STREAMS);
    assert_int_equal(few[1], want[1]);
}

static void test_period_frames_order_and_telemetry(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    f->clock_step_us = 3;
    fx_init(f);
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    /* NODE_INFO (first period only), PUMP_CMD, CTRL_STATUS, HEARTBEAT, SYNC: in that order, and nothing else.
     */
    assert_int_equal(f->n_sent, 5);
    assert_int_equal(f->sent[0].can_id, rig_can_id(RIG_MSG_NODE_INFO, RIG_NODE_CONTROLLER));
    assert_int_equal(f->sent[1].can_id, rig_can_id(RIG_MSG_PUMP_CMD, RIG_NODE_CONTROLLER));
    assert_int_equal(f->sent[2].can_id, rig_can_id(RIG_MSG_CTRL_STATUS, RIG_NODE_CONTROLLER));
    assert_int_equal(f->sent[3].can_id, rig_can_id(RIG_MSG_HEARTBEAT, RIG_NODE_CONTROLLER));
    assert_int_equal(f->sent[4].can_id, rig_can_id(RIG_MSG_SYNC, RIG_NODE_CONTROLLER));
    rig_msg_t info;
    assert_int_equal(rig_decode(&f->sent[0], &info), RIG_OK);
    assert_int_equal(info.node_info.protocol_major, RIG_PROTOCOL_MAJOR);
    assert_int_equal(info.node_info.layout_hash, RIG_LAYOUT_HASH);
    rig_msg_t m;
    assert_true(last_sent(f, rig_can_id(RIG_MSG_PUMP_CMD, RIG_NODE_CONTROLLER), &m));
    assert_false(m.pump_cmd.enable);
    assert_int_equal(f->n_status, 1);
    assert_int_equal(f->status.utime, 0);
    assert_int_equal(f->status.state, SUPERVISOR_WAIT_FOR_NODES);
    assert_int_equal(f->status.wall_utime, 1000000);
    assert_double_near(f->status.compute_time_us, 3.0, 0.0);
    assert_int_equal(f->n_bus_stats, 1);
    assert_non_null(strstr(f->log, "t=0.000 s: INIT -> WAIT_FOR_NODES\n"));
    assert_non_null(strstr(f->log, "faults now: "));
}

static void test_lockstep_handshake(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    fx_init(f);
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    /* Frames answering SYNC 0 carry the time of period 1. */
    assert_int_equal(controller_node_time_us(&f->node), PERIOD_US);
    controller_node_wait_t w;
    controller_node_wait(&f->node, &w);
    assert_false(w.ready);
    assert_false(w.timer);
    assert_int_equal(w.timeout_ms, 200); /* time.lockstep_timeout = 0.2 s of wall clock */
    f->clock_us += 150500;
    controller_node_wait(&f->node, &w);
    assert_int_equal(w.timeout_ms, 50); /* 49.5 ms rounded up */
    /* An echo of another SYNC does not complete the period. */
    send_pump_fb(f, 0.0, 7);
    controller_node_wait(&f->node, &w);
    assert_false(w.ready);
    send_pump_fb(f, 0.0, 0);
    controller_node_wait(&f->node, &w);
    assert_true(w.ready);
    assert_int_equal(f->node.ctrl.stats.lockstep_timeouts, 0);
    /* Lockstep time is n * period exactly, whatever the wall clock did. */
    for (int i = 0; i < 299; i++) {
        lockstep_period(f);
    }
    assert_int_equal(f->status.utime, 299 * PERIOD_US);
    assert_int_equal(f->status.cycle, 299);
    assert_int_equal(last_sync(f), 299 & 0xFF);
    assert_int_equal(f->node.ctrl.stats.lockstep_timeouts, 0);
    assert_int_equal(f->status.overruns, 0);
    /* TANK_BUS_STATS about once a second of controller time: at 0, 1 and 2 s. */
    assert_int_equal(f->n_bus_stats, 3);
    assert_int_equal(f->bus_stats_utime, 2000000);
}

static void test_lockstep_timeout(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    fx_init(f);
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    controller_node_wait_t w;
    f->clock_us += 199999;
    controller_node_wait(&f->node, &w);
    assert_false(w.ready);
    assert_int_equal(w.timeout_ms, 1);
    f->clock_us += 1;
    controller_node_wait(&f->node, &w);
    assert_true(w.ready);
    assert_int_equal(f->node.ctrl.stats.lockstep_timeouts, 1);
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    assert_int_equal(f->status.utime, PERIOD_US);
    assert_true((faults(f) & CTRL_FAULT_LOCKSTEP_TIMEOUT) != 0);
}

static void test_heartbeats_levels_pump_fb_bring_run(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    fx_init(f);
    /* Without the LEVEL2 node's heartbeat the supervisor waits. */
    send_heartbeat(f, RIG_NODE_PUMP);
    send_heartbeat(f, RIG_NODE_LEVEL1);
    for (int i = 0; i < 5; i++) {
        assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
        send_level(f, RIG_NODE_LEVEL1, 13.6);
        send_level(f, RIG_NODE_LEVEL2, 9.0);
        send_pump_fb(f, 0.0, last_sync(f));
    }
    assert_int_equal(f->status.state, SUPERVISOR_WAIT_FOR_NODES);
    assert_true((faults(f) & CTRL_FAULT_HB_LEVEL2) != 0);
    assert_false((faults(f) & CTRL_FAULT_HB_PUMP) != 0);
    /* Every subscribed stream of the plant: heartbeats, LEVEL1, LEVEL2, PUMP_FB. */
    run_to_run(f);
    assert_double_near(f->status.h1_cm, 13.6, 0.01);
    assert_double_near(f->status.h2_cm, 9.0, 0.01);
    rig_msg_t m;
    assert_true(last_sent(f, rig_can_id(RIG_MSG_PUMP_CMD, RIG_NODE_CONTROLLER), &m));
    assert_true(m.pump_cmd.enable);
    assert_true(m.pump_cmd.flow_cm3s > 50.0);
    assert_non_null(strstr(f->log, "WAIT_FOR_NODES -> RUN"));
    assert_int_equal(rx_stats(f, RIG_MSG_HEARTBEAT, RIG_NODE_LEVEL2)->frames,
                     rx_stats(f, RIG_MSG_HEARTBEAT, RIG_NODE_PUMP)->frames - 1);
}

/* [level1]/[level2] calibration: the supervisor and the telemetry see (reading - offset) / gain. */
static void test_level_calibration_applied_before_the_supervisor(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    f->cfg.level1.offset_cm = 2.0;
    f->cfg.level1.gain = 1.25;
    f->cfg.level2.offset_cm = -0.5;
    f->cfg.level2.gain = 0.95;
    fx_init(f);
    send_heartbeats(f);
    for (int i = 0; i < 3; i++) {
        lockstep_period(f); /* the sensors read 13.6 and 9.0 cm */
    }
    assert_double_near(f->status.h1_cm, (13.6 - 2.0) / 1.25, 1e-9);
    assert_double_near(f->status.h2_cm, (9.0 + 0.5) / 0.95, 1e-9);
    assert_double_near(controller_config_level_cm(&f->cfg, 3, 7.0), 7.0, 0.0);
}

/* Every E2E verdict on a supervised stream (LEVEL2) and what the supervisor does with it. */
static void test_e2e_verdicts_on_levels(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    fx_init(f);
    run_to_run(f);
    const canid_t id = rig_can_id(RIG_MSG_LEVEL, RIG_NODE_LEVEL2);
    const rig_stream_stats_t *st = rx_stats(f, RIG_MSG_LEVEL, RIG_NODE_LEVEL2);
    assert_int_equal(st->e2e[E2E_INITIAL], 1);
    assert_true(st->e2e[E2E_OK] > 0);
    const uint64_t ok = st->e2e[E2E_OK];

    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    send_level(f, RIG_NODE_LEVEL2, 9.2); /* OK: taken */
    assert_int_equal(st->e2e[E2E_OK], ok + 1);
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    assert_double_near(f->status.h2_cm, 9.2, 0.01);
    assert_false((faults(f) & CTRL_FAULT_E2E_ERRORS) != 0);

    /* REPEATED: the same counter again; the level is not used, an E2E error is shown. */
    size_t idx = 0;
    while (rig_frame_at(idx)->id != id) {
        idx++;
    }
    const uint8_t next = f->peer.e2e[idx].counter; /* the counter the peer sends next */
    assert_true(
        rig_tx_set_counter(&f->peer, id, (uint8_t)((next + E2E_COUNTER_MAX) % (E2E_COUNTER_MAX + 1u))));
    send_level(f, RIG_NODE_LEVEL2, 12.0);
    assert_int_equal(st->e2e[E2E_REPEATED], 1);
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    assert_double_near(f->status.h2_cm, 9.2, 0.01);
    assert_true((faults(f) & CTRL_FAULT_E2E_ERRORS) != 0);

    /* WRONG_SEQUENCE: a jump beyond the allowed step of 2; a stale sample, not used. */
    assert_true(rig_tx_set_counter(&f->peer, id, (uint8_t)((next + 5u) % (E2E_COUNTER_MAX + 1u))));
    send_level(f, RIG_NODE_LEVEL2, 12.5);
    assert_int_equal(st->e2e[E2E_WRONG_SEQUENCE], 1);
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    assert_double_near(f->status.h2_cm, 9.2, 0.01);
    assert_int_equal(f->status.state, SUPERVISOR_RUN);

    /* CRC_ERROR: a corrupted payload; nothing used. */
    rig_msg_t m = {.kind = RIG_MSG_LEVEL, .node = RIG_NODE_LEVEL2};
    m.level.level_cm = 13.0;
    struct can_frame bad = encode(f, &m);
    bad.data[2] ^= 0x40u;
    controller_node_on_frame(&f->node, &bad);
    assert_int_equal(st->e2e[E2E_CRC_ERROR], 1);
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    assert_double_near(f->status.h2_cm, 9.2, 0.01);
    /* REPEATED, WRONG_SEQUENCE, CRC_ERROR: three errors in a row, the limit, are a trip: SAFE. */
    assert_int_equal(f->status.state, SUPERVISOR_SAFE);
    assert_true((safe_cause(f) & CTRL_FAULT_E2E_LEVEL2) != 0);
    assert_non_null(strstr(f->log, "RUN -> SAFE (cause E2E_LEVEL2"));
    assert_true(last_sent(f, rig_can_id(RIG_MSG_EMCY, RIG_NODE_CONTROLLER), &m));
    assert_int_equal(m.emcy.code, RIG_EMCY_E2E_FAILURE);
    assert_int_equal(m.emcy.info, 5); /* E2E_LEVEL2 is bit 4: Info is the bit number + 1 */
}

/* TIMEOUT: no valid LEVEL1 for longer than supervisor.level_timeout (0.1 s) is a trip. */
static void test_level_timeout(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    fx_init(f);
    run_to_run(f);
    for (int i = 0; i < 12 && f->status.state == SUPERVISOR_RUN; i++) {
        assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
        send_level(f, RIG_NODE_LEVEL2, 9.0);
        send_switch(f, RIG_SWITCH_HEALTHY, RIG_SWITCH_HEALTHY);
        send_pump_fb(f, f->node.ctrl.telemetry.q_cmd_cm3s, last_sync(f));
    }
    assert_int_equal(f->status.state, SUPERVISOR_SAFE);
    assert_true((safe_cause(f) & CTRL_FAULT_LEVEL1_TIMEOUT) != 0);
}

/* The independent high-high switch: a TRIPPED state in LEVEL_SWITCH is the trip HH_SWITCH with EMCY
 * LEVEL_HIGH_HIGH, whatever the level sensors say (here a healthy 9 cm). */
static void test_switch_trip_from_frame(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    fx_init(f);
    run_to_run(f);
    assert_false((faults(f) & CTRL_FAULT_HH_SWITCH) != 0);
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    send_switch(f, RIG_SWITCH_HEALTHY, RIG_SWITCH_TRIPPED);
    send_level(f, RIG_NODE_LEVEL1, 13.6);
    send_level(f, RIG_NODE_LEVEL2, 9.0);
    send_pump_fb(f, f->node.ctrl.telemetry.q_cmd_cm3s, last_sync(f));
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    assert_int_equal(f->status.state, SUPERVISOR_SAFE);
    assert_int_equal(safe_cause(f), CTRL_FAULT_HH_SWITCH);
    assert_non_null(strstr(f->log, "RUN -> SAFE (cause HH_SWITCH"));
    rig_msg_t m;
    assert_true(last_sent(f, rig_can_id(RIG_MSG_EMCY, RIG_NODE_CONTROLLER), &m));
    assert_int_equal(m.emcy.code, RIG_EMCY_LEVEL_HIGH_HIGH);
    assert_int_equal(m.emcy.info, 29); /* bit 28 does not fit the 24-bit Info: its number + 1 does */
    assert_true(last_sent(f, rig_can_id(RIG_MSG_PUMP_CMD, RIG_NODE_CONTROLLER), &m));
    assert_false(m.pump_cmd.enable);
}

/* The switch node's heartbeat stops while its frames go on: the loop must not run without its independent
 * protection, HH_SWITCH with EMCY HEARTBEAT_TIMEOUT after supervisor.heartbeat_timeout (1.75 s). A
 * corrupted switch frame is counted as an E2E error on the way. */
static void test_switch_missing_heartbeat(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    fx_init(f);
    run_to_run(f);
    rig_msg_t m = {.kind = RIG_MSG_LEVEL_SWITCH, .node = RIG_NODE_SWITCH};
    struct can_frame bad = encode(f, &m);
    bad.data[2] ^= 0x01u;
    controller_node_on_frame(&f->node, &bad);
    assert_int_equal(rx_stats(f, RIG_MSG_LEVEL_SWITCH, RIG_NODE_SWITCH)->e2e[E2E_CRC_ERROR], 1);
    const uint64_t t0 = controller_node_time_us(&f->node);
    for (int i = 0; i < 250 && f->status.state == SUPERVISOR_RUN; i++) {
        assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
        if (controller_node_time_us(&f->node) % 100000u == 0) {
            send_heartbeat(f, RIG_NODE_PUMP);
            send_heartbeat(f, RIG_NODE_LEVEL1);
            send_heartbeat(f, RIG_NODE_LEVEL2);
        }
        /* One switch frame per period: two would trip the rate check (DUPLICATE_NODE) within 1.75 s. */
        send_level(f, RIG_NODE_LEVEL1, 13.6);
        send_level(f, RIG_NODE_LEVEL2, 9.0);
        send_switch(f, RIG_SWITCH_HEALTHY, RIG_SWITCH_HEALTHY);
        send_pump_fb(f, f->node.ctrl.telemetry.q_cmd_cm3s, last_sync(f));
    }
    assert_int_equal(f->status.state, SUPERVISOR_SAFE);
    assert_int_equal(safe_cause(f), CTRL_FAULT_HH_SWITCH);
    /* supervisor.heartbeat_timeout 1.75 s (3.5 of the DBC's 500 ms heartbeat cycles). */
    assert_true((uint64_t)f->status.utime - t0 >= 1650000u && (uint64_t)f->status.utime - t0 <= 1860000u);
    assert_true(last_sent(f, rig_can_id(RIG_MSG_EMCY, RIG_NODE_CONTROLLER), &m));
    assert_int_equal(m.emcy.code, RIG_EMCY_HEARTBEAT_TIMEOUT);
}

static void send_node_info(fx_t *f, rig_node_t node, uint8_t major, uint32_t layout_hash)
{
    rig_msg_t m = rig_node_info_ours(node);
    m.node_info.protocol_major = major;
    m.node_info.layout_hash = layout_hash;
    deliver(f, &m);
}

/* The version handshake: nodes that announce this build's protocol (or none at all: a third-party node)
 * change nothing; one with another major or layout hash is not OPERATIONAL for the supervisor: SAFE with its
 * heartbeat bit, no reset while it lasts, and back to normal once it announces the right protocol. */
static void test_node_info_mismatch_keeps_out_of_run(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    fx_init(f);
    send_node_info(f, RIG_NODE_PUMP, RIG_PROTOCOL_MAJOR, RIG_LAYOUT_HASH);
    send_node_info(f, RIG_NODE_LEVEL1, RIG_PROTOCOL_MAJOR, RIG_LAYOUT_HASH);
    /* LEVEL2 and SWITCH send none. */
    run_to_run(f);
    for (int i = 0; i < 150; i++) {
        lockstep_period(f);
    }
    assert_int_equal(f->status.state, SUPERVISOR_RUN);
    assert_int_equal(faults(f) & CTRL_FAULT_TRIP_MASK, 0u);
    assert_non_null(strstr(f->log, "NODE_INFO from PUMP: protocol"));
    assert_non_null(strstr(f->log, "no NODE_INFO from LEVEL2"));
    assert_non_null(strstr(f->log, "no NODE_INFO from SWITCH"));
    assert_null(strstr(f->log, "no NODE_INFO from PUMP"));
    /* Logged once. */
    const char *first = strstr(f->log, "no NODE_INFO from LEVEL2");
    assert_null(strstr(first + 1, "no NODE_INFO from LEVEL2"));

    /* A minor version alone is a compatible addition. */
    send_node_info(f, RIG_NODE_LEVEL2, RIG_PROTOCOL_MAJOR, RIG_LAYOUT_HASH);
    rig_msg_t minor = rig_node_info_ours(RIG_NODE_SWITCH);
    minor.node_info.protocol_minor = (uint8_t)(RIG_PROTOCOL_MINOR + 1u);
    deliver(f, &minor);
    lockstep_period(f);
    assert_int_equal(f->status.state, SUPERVISOR_RUN);

    /* LEVEL1 restarts with firmware from another DBC: another layout hash. */
    send_node_info(f, RIG_NODE_LEVEL1, RIG_PROTOCOL_MAJOR, RIG_LAYOUT_HASH ^ 0x1u);
    lockstep_period(f);
    assert_int_equal(f->status.state, SUPERVISOR_SAFE);
    assert_int_equal(safe_cause(f), CTRL_FAULT_HB_LEVEL1);
    assert_non_null(strstr(f->log, "NODE_INFO from LEVEL1: protocol"));
    assert_non_null(strstr(f->log, "a node built from another tank_rig.dbc"));
    rig_msg_t m;
    assert_true(last_sent(f, rig_can_id(RIG_MSG_EMCY, RIG_NODE_CONTROLLER), &m));
    assert_int_equal(m.emcy.code, RIG_EMCY_HEARTBEAT_TIMEOUT);
    /* Another major on the pump: its bit too, and a reset is refused while they last. */
    send_node_info(f, RIG_NODE_PUMP, (uint8_t)(RIG_PROTOCOL_MAJOR + 1u), RIG_LAYOUT_HASH);
    lockstep_period(f);
    assert_true((faults(f) & CTRL_FAULT_HB_PUMP) != 0);
    rig_msg_t reset = {.kind = RIG_MSG_CTRL_CMD, .node = RIG_NODE_HMI};
    reset.ctrl_cmd.command = RIG_CTRL_CMD_RESET;
    deliver(f, &reset);
    lockstep_period(f);
    lockstep_period(f);
    assert_int_equal(f->status.state, SUPERVISOR_SAFE);
    /* Both come back with this build's protocol: the reset is accepted and the loop runs again. */
    send_node_info(f, RIG_NODE_LEVEL1, RIG_PROTOCOL_MAJOR, RIG_LAYOUT_HASH);
    send_node_info(f, RIG_NODE_PUMP, RIG_PROTOCOL_MAJOR, RIG_LAYOUT_HASH);
    lockstep_period(f);
    /* fault_bits still carries safe_cause (HB_LEVEL1) while in SAFE; the pump's bit is gone. */
    assert_int_equal(faults(f) & CTRL_FAULT_HB_PUMP, 0u);
    reset.ctrl_cmd.command = RIG_CTRL_CMD_RESET;
    deliver(f, &reset);
    for (int i = 0; i < 5; i++) {
        lockstep_period(f);
    }
    assert_int_equal(f->status.state, SUPERVISOR_RUN);
}

/* An HMI built from another DBC: its commands are refused (it may mean something else by them). */
static void test_node_info_foreign_hmi_is_refused(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    fx_init(f);
    run_to_run(f);
    send_node_info(f, RIG_NODE_HMI, (uint8_t)(RIG_PROTOCOL_MAJOR + 1u), RIG_LAYOUT_HASH);
    rig_msg_t sp = setpoint_msg(12.0);
    deliver(f, &sp);
    lockstep_period(f);
    assert_int_equal(f->status.state, SUPERVISOR_RUN);
    assert_non_null(strstr(f->log, "SETPOINT_CMD refused: the HMI announced another protocol"));
    assert_true(fabs(f->node.ctrl.setpoint_cm - 12.0) > 0.5);
}

static void test_bad_frames(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    fx_init(f);
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    /* A PUMP_FB with the wrong DLC: a decode error of a supervised stream. */
    rig_msg_t m = {.kind = RIG_MSG_PUMP_FB, .node = RIG_NODE_PUMP};
    struct can_frame fr = encode(f, &m);
    fr.can_dlc = 2;
    controller_node_on_frame(&f->node, &fr);
    assert_int_equal(rx_stats(f, RIG_MSG_PUMP_FB, RIG_NODE_PUMP)->decode_errors, 1);
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    assert_true((faults(f) & CTRL_FAULT_E2E_ERRORS) != 0);
    /* A SETPOINT_CMD that does not decode is logged as rejected. */
    m = setpoint_msg(10.0);
    fr = encode(f, &m);
    fr.can_dlc = 1;
    controller_node_on_frame(&f->node, &fr);
    assert_non_null(strstr(f->log, "CAN SETPOINT_CMD rejected: "));
    /* A frame the controller does not subscribe to (a PUMP_CMD) changes nothing. */
    m = (rig_msg_t){.kind = RIG_MSG_PUMP_CMD, .node = RIG_NODE_CONTROLLER};
    fr = encode(f, &m);
    controller_node_on_frame(&f->node, &fr);
    assert_int_equal(f->node.rx.unsubscribed_frames, 1);
}

/* SETPOINT_CMD through every verdict: INITIAL, OK, WRONG_SEQUENCE carried out; REPEATED, CRC_ERROR not. */
static void test_setpoint_frames(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    fx_init(f);
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    const canid_t id = rig_can_id(RIG_MSG_SETPOINT, RIG_NODE_HMI);
    const rig_stream_stats_t *st = rx_stats(f, RIG_MSG_SETPOINT, RIG_NODE_HMI);
    rig_msg_t m = setpoint_msg(10.0);
    deliver(f, &m); /* INITIAL */
    assert_int_equal(st->e2e[E2E_INITIAL], 1);
    assert_int_equal(f->node.ctrl.stats.setpoints_accepted, 1);
    assert_double_near(f->node.ctrl.setpoint_cm, 10.0, 1e-9);
    assert_non_null(strstr(f->log, "t=0.010 s: CAN SETPOINT_CMD: "));
    m = setpoint_msg(11.0);
    deliver(f, &m); /* OK */
    assert_int_equal(st->e2e[E2E_OK], 1);
    assert_double_near(f->node.ctrl.setpoint_cm, 11.0, 1e-9);
    /* REPEATED: dropped. */
    assert_true(rig_tx_set_counter(&f->peer, id, 1));
    m = setpoint_msg(12.0);
    deliver(f, &m);
    assert_int_equal(st->e2e[E2E_REPEATED], 1);
    assert_double_near(f->node.ctrl.setpoint_cm, 11.0, 1e-9);
    /* WRONG_SEQUENCE (counter 15 is never valid in sequence): the newest command still counts. */
    assert_true(rig_tx_set_counter(&f->peer, id, 14));
    m = setpoint_msg(12.5);
    deliver(f, &m);
    const uint64_t ws = st->e2e[E2E_WRONG_SEQUENCE] + st->e2e[E2E_OK];
    assert_true(ws >= 2);
    assert_double_near(f->node.ctrl.setpoint_cm, 12.5, 1e-9);
    /* CRC_ERROR: dropped. */
    m = setpoint_msg(13.0);
    struct can_frame bad = encode(f, &m);
    bad.data[3] ^= 0x01u;
    controller_node_on_frame(&f->node, &bad);
    assert_int_equal(st->e2e[E2E_CRC_ERROR], 1);
    assert_double_near(f->node.ctrl.setpoint_cm, 12.5, 1e-9);
    /* Out of the setpoint range: refused, the old one stays, the refusal counted and shown. */
    m = setpoint_msg(25.0);
    deliver(f, &m);
    assert_int_equal(f->node.ctrl.stats.setpoints_rejected, 1);
    assert_double_near(f->node.ctrl.setpoint_cm, 12.5, 1e-9);
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    assert_true((faults(f) & CTRL_FAULT_SETPOINT_REJECTED) != 0);
    assert_double_near(f->status.setpoint_cm, 12.5, 1e-9);
}

/* An on-demand stream re-synchronises after 0.5 s of silence: a new sender starting at counter 0 is
 * INITIAL, not REPEATED (each `tank-bus send-*` is such a sender). */
static void test_on_demand_gap_resynchronises(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    fx_init(f);
    const canid_t id = rig_can_id(RIG_MSG_SETPOINT, RIG_NODE_HMI);
    const rig_stream_stats_t *st = rx_stats(f, RIG_MSG_SETPOINT, RIG_NODE_HMI);
    rig_msg_t m = setpoint_msg(10.0);
    deliver(f, &m);
    for (int i = 0; i < 10; i++) {
        lockstep_period(f);
    }
    assert_true(rig_tx_set_counter(&f->peer, id, 0));
    m = setpoint_msg(10.5);
    deliver(f, &m); /* 0.1 s later: a duplicate */
    assert_int_equal(st->e2e[E2E_REPEATED], 1);
    for (int i = 0; i < 50; i++) {
        lockstep_period(f);
    }
    assert_true(rig_tx_set_counter(&f->peer, id, 0));
    deliver(f, &m); /* 0.6 s of silence: a new sequence */
    assert_int_equal(st->e2e[E2E_INITIAL], 2);
    assert_double_near(f->node.ctrl.setpoint_cm, 10.5, 1e-9);
}

static void test_ctrl_cmd_frames(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    fx_init(f);
    run_to_run(f);
    rig_msg_t m = {.kind = RIG_MSG_CTRL_CMD, .node = RIG_NODE_HMI};
    m.ctrl_cmd.command = RIG_CTRL_CMD_SET_ALGORITHM;
    m.ctrl_cmd.algorithm = RIG_ALGO_FUZZY_PID;
    deliver(f, &m);
    assert_int_equal(f->node.ctrl.algorithm, CONTROLLER_ALGORITHM_FUZZY);
    assert_non_null(strstr(f->log, "CAN CTRL_CMD: "));
    lockstep_period(f);
    assert_int_equal(f->status.algorithm, CONTROLLER_ALGORITHM_FUZZY);
    /* RESET outside SAFE is refused (and says so); in SAFE with the cause gone it leads back to RUN. */
    m.ctrl_cmd.command = RIG_CTRL_CMD_RESET;
    m.ctrl_cmd.algorithm = RIG_ALGO_PID;
    const size_t before = f->log_len;
    deliver(f, &m);
    assert_non_null(strstr(f->log + before, "CAN CTRL_CMD: "));
    assert_int_equal(f->node.ctrl.algorithm, CONTROLLER_ALGORITHM_FUZZY);
    /* Drive it to SAFE: no LEVEL1 for 0.2 s. */
    for (int i = 0; i < 20; i++) {
        assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
        send_level(f, RIG_NODE_LEVEL2, 9.0);
        send_pump_fb(f, 0.0, last_sync(f));
    }
    assert_int_equal(f->status.state, SUPERVISOR_SAFE);
    lockstep_period(f);
    lockstep_period(f);
    deliver(f, &m);
    for (int i = 0; i < 3; i++) {
        lockstep_period(f);
    }
    assert_int_equal(f->status.state, SUPERVISOR_RUN);
}

static void test_emcy_of_each_node_is_logged(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    fx_init(f);
    const rig_node_t nodes[] = {RIG_NODE_PUMP, RIG_NODE_LEVEL1, RIG_NODE_LEVEL2, RIG_NODE_HMI};
    const char *const names[] = {"PUMP", "LEVEL1", "LEVEL2", "HMI"};
    for (size_t i = 0; i < 4; i++) {
        rig_msg_t m = {.kind = RIG_MSG_EMCY, .node = nodes[i]};
        m.emcy.code = RIG_EMCY_SENSOR;
        m.emcy.severity = RIG_SEVERITY_CRITICAL;
        m.emcy.info = 0x12u;
        deliver(f, &m);
        char want[96];
        (void)snprintf(want, sizeof want, "t=0.000 s: EMCY from %s: code 0x%04X severity %d info 0x000012",
                       names[i], (unsigned)RIG_EMCY_SENSOR, (int)RIG_SEVERITY_CRITICAL);
        assert_non_null(strstr(f->log, want));
        assert_int_equal(rx_stats(f, RIG_MSG_EMCY, nodes[i])->e2e[E2E_INITIAL], 1);
    }
    /* A repeated EMCY is not logged again. */
    assert_true(rig_tx_set_counter(&f->peer, rig_can_id(RIG_MSG_EMCY, RIG_NODE_PUMP), 0));
    rig_msg_t m = {.kind = RIG_MSG_EMCY, .node = RIG_NODE_PUMP};
    const size_t before = f->log_len;
    deliver(f, &m);
    assert_int_equal(f->log_len, before);
    assert_int_equal(rx_stats(f, RIG_MSG_EMCY, RIG_NODE_PUMP)->e2e[E2E_REPEATED], 1);
}

static void test_lcm_commands_and_events(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    tank_error_t err;
    assert_int_equal(tank_config_events_load_string(&f->events, controller_config_schema(), "ev",
                                                    "0.02 setpoint.h2 11\n0.02 control.algorithm fuzzy\n",
                                                    &err),
                     TANK_CONFIG_OK);
    fx_init(f);
    tankhil_controller_command_t cmd = {.command = TANKHIL_CONTROLLER_COMMAND_T_SET_SETPOINT,
                                        .setpoint_cm = 10.0};
    controller_node_lcm_command(&f->node, &cmd);
    assert_double_near(f->node.ctrl.setpoint_cm, 10.0, 1e-9);
    assert_non_null(strstr(f->log, "t=0.000 s: LCM command: "));
    cmd = (tankhil_controller_command_t){.command = 42};
    controller_node_lcm_command(&f->node, &cmd);
    assert_non_null(strstr(f->log, "LCM command: unknown command 42 ignored; allowed: 1 SET_SETPOINT"));
    lockstep_period(f);
    lockstep_period(f);
    assert_double_near(f->status.setpoint_cm, 10.0, 1e-9);
    lockstep_period(f); /* t = 0.02 s: both events, in file order */
    assert_double_near(f->status.setpoint_cm, 11.0, 1e-9);
    assert_int_equal(f->status.algorithm, CONTROLLER_ALGORITHM_FUZZY);
    assert_non_null(strstr(f->log, "t=0.020 s: event line 1 (setpoint.h2 11): "));
    assert_non_null(strstr(f->log, "t=0.020 s: event line 2 (control.algorithm fuzzy): "));
    cmd = (tankhil_controller_command_t){.command = TANKHIL_CONTROLLER_COMMAND_T_SET_ALGORITHM,
                                         .algorithm = CONTROLLER_ALGORITHM_PID};
    controller_node_lcm_command(&f->node, &cmd);
    assert_int_equal(f->node.ctrl.algorithm, CONTROLLER_ALGORITHM_PID);
}

/* Defect 8: HMI commands and a stall are events carried out in the period of their time; an error frame
 * is the BUS_ERROR warning of the next period. */
static void test_timed_actions_and_bus_error(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    tank_error_t err;
    assert_int_equal(tank_config_events_load_string(&f->events, controller_config_schema(), "ev",
                                                    "0.02 hmi.setpoint 10.5\n0.03 hmi.setpoint 40\n"
                                                    "0.03 inject.stall 2.5\n",
                                                    &err),
                     TANK_CONFIG_OK);
    fx_init(f);
    lockstep_period(f);
    lockstep_period(f);
    assert_double_near(f->status.setpoint_cm, 9.0, 1e-9);
    assert_double_near(controller_node_take_stall(&f->node), 0.0, 0.0);
    lockstep_period(f); /* t = 0.02 s */
    assert_double_near(f->status.setpoint_cm, 10.5, 1e-9);
    assert_non_null(strstr(f->log, "t=0.020 s: LCM command: "));
    lockstep_period(f); /* t = 0.03 s: 40 cm is refused by the controller, the stall is left for main.c */
    assert_double_near(f->status.setpoint_cm, 10.5, 1e-9);
    assert_double_near(controller_node_take_stall(&f->node), 2.5, 0.0);
    assert_double_near(controller_node_take_stall(&f->node), 0.0, 0.0);
    assert_int_equal(faults(f) & CTRL_FAULT_BUS_ERROR, 0);
    const can_bus_event_t ev = {.flags = CAN_BUS_EV_BUS_OFF};
    controller_node_on_bus_error(&f->node, &ev);
    lockstep_period(f);
    assert_true((faults(f) & CTRL_FAULT_BUS_ERROR) != 0);
    assert_non_null(strstr(f->log, "CAN error frame: bus-off"));
    lockstep_period(f);
    assert_int_equal(faults(f) & CTRL_FAULT_BUS_ERROR, 0);
}

/* Issue 11 defect 7d: LCM and the events file reset the supervisor and changed setpoints unauthenticated.
 * On an interface that is not virtual, remote.* = auto refuses them: counted, logged, REMOTE_REFUSED. */
static void test_remote_commands_refused_on_a_real_bus(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_REALTIME);
    *state = f;
    f->virtual_bus = false;
    tank_error_t err;
    assert_int_equal(tank_config_events_load_string(&f->events, controller_config_schema(), "ev",
                                                    "0 setpoint.h2 11\n0 supervisor.reset 1\n", &err),
                     TANK_CONFIG_OK);
    fx_init(f);
    for (int i = 0; i < 5; i++) {
        tankhil_controller_command_t cmd = {.command = TANKHIL_CONTROLLER_COMMAND_T_SET_SETPOINT,
                                            .setpoint_cm = 10.0};
        controller_node_lcm_command(&f->node, &cmd);
    }
    tankhil_controller_command_t reset = {.command = TANKHIL_CONTROLLER_COMMAND_T_RESET};
    controller_node_lcm_command(&f->node, &reset);
    assert_double_near(f->node.ctrl.setpoint_cm, 9.0, 1e-9);
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    assert_double_near(f->status.setpoint_cm, 9.0, 1e-9);
    assert_true((faults(f) & CTRL_FAULT_REMOTE_REFUSED) != 0);
    assert_int_equal(f->node.remote_refused, 8);
    /* The first refusal of each source is logged at once; the LCM flood is not logged line by line. */
    assert_non_null(strstr(f->log, "t=0.000 s: LCM command SET_SETPOINT refused: remote.lcm_commands = auto "
                                   "and can.iface is not a virtual CAN interface"));
    assert_non_null(
        strstr(f->log, "t=0.000 s: event line 1 (setpoint.h2 11) refused: remote.events_commands"));
    assert_non_null(strstr(f->log, "t=0.000 s: event line 2 (supervisor.reset 1) refused"));
    assert_null(
        strstr(strstr(f->log, "LCM command SET_SETPOINT refused") + 1, "LCM command SET_SETPOINT refused"));
    controller_node_shutdown(&f->node, "test");
    assert_non_null(strstr(f->log, "remote commands refused 8"));
}

static void test_remote_settings(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    /* off refuses even on a virtual bus; on accepts on any bus. */
    f->cfg.remote.lcm_commands = CONTROLLER_REMOTE_OFF;
    fx_init(f);
    tankhil_controller_command_t cmd = {.command = TANKHIL_CONTROLLER_COMMAND_T_SET_SETPOINT,
                                        .setpoint_cm = 10.0};
    controller_node_lcm_command(&f->node, &cmd);
    assert_double_near(f->node.ctrl.setpoint_cm, 9.0, 1e-9);
    assert_non_null(strstr(f->log, "refused: remote.lcm_commands = off"));
    lockstep_period(f);
    assert_true((faults(f) & CTRL_FAULT_REMOTE_REFUSED) != 0);
    for (int i = 0; i < 101; i++) {
        lockstep_period(f);
    }
    assert_false((faults(f) & CTRL_FAULT_REMOTE_REFUSED) != 0);

    fx_t *g = fx_new(CONTROLLER_TIME_REALTIME);
    g->virtual_bus = false;
    g->cfg.remote.lcm_commands = CONTROLLER_REMOTE_ON;
    fx_init(g);
    controller_node_lcm_command(&g->node, &cmd);
    assert_double_near(g->node.ctrl.setpoint_cm, 10.0, 1e-9);
    assert_int_equal(g->node.remote_refused, 0);
    free(g);
}

/* Issue 11 defect 7a: lockstep (and scaled) time on a real interface ran the watchdogs in simulated time.
 * The node refuses it unless time.allow_simulated_on_real_bus; the interface's kind is injected here
 * (main.c asks tank_netif). */
static void test_simulated_time_refused_on_a_real_bus(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    controller_node_config_t cfg = {.config = &f->cfg,
                                    .fis = &f->fis,
                                    .bus = {.send = fake_send, .user = f},
                                    .clock = {.now_us = fake_now, .user = f},
                                    .iface = "can0",
                                    .virtual_bus = false};
    snprintf(f->cfg.can.iface, sizeof f->cfg.can.iface, "can0");
    tank_error_t err;
    assert_int_equal(controller_node_init(&f->node, &cfg, &err), CONTROLLER_NODE_ERR_CONFIG);
    assert_non_null(strstr(err.message,
                           "time.mode = lockstep on can.iface = can0, which is not a virtual CAN "
                           "interface"));
    assert_non_null(strstr(err.message, "time.allow_simulated_on_real_bus = true"));
    f->cfg.time.mode = (int)CONTROLLER_TIME_SCALED;
    assert_int_equal(controller_node_init(&f->node, &cfg, &err), CONTROLLER_NODE_ERR_CONFIG);
    f->cfg.time.allow_simulated_on_real_bus = true;
    assert_int_equal(controller_node_init(&f->node, &cfg, &err), CONTROLLER_NODE_OK);
    f->cfg.time.allow_simulated_on_real_bus = false;
    f->cfg.time.mode = (int)CONTROLLER_TIME_REALTIME;
    assert_int_equal(controller_node_init(&f->node, &cfg, &err), CONTROLLER_NODE_OK);
    f->cfg.time.mode = (int)CONTROLLER_TIME_LOCKSTEP;
    cfg.virtual_bus = true;
    assert_int_equal(controller_node_init(&f->node, &cfg, &err), CONTROLLER_NODE_OK);
}

/* Issue 11 defect 7c: a failed LCM receive ended the control process. The node keeps controlling: LCM
 * failures are logged at once, then at most every CONTROLLER_NODE_LCM_WARN_US with a count, and a
 * reconnect is due at most every CONTROLLER_NODE_LCM_RETRY_US of wall clock. */
static void test_lcm_failure_does_not_stop_control(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    fx_init(f);
    run_to_run(f);
    assert_false(controller_node_lcm_retry_due(&f->node));
    const size_t before = f->log_len;
    controller_node_lcm_failed(&f->node, "receive failed");
    assert_non_null(strstr(f->log + before, "warning: LCM receive failed; control goes on without LCM"));
    assert_true(controller_node_lcm_retry_due(&f->node)); /* the first retry at once */
    const size_t after_first = f->log_len;
    for (int i = 0; i < 50; i++) {
        for (int k = 0; k < 10; k++) {
            controller_node_lcm_failed(&f->node, "publish on TANK_CONTROLLER_STATUS failed");
        }
        lockstep_period(f);
        f->clock_us += 10000; /* 10 ms of wall clock per period */
    }
    if (f->status.state != SUPERVISOR_RUN) {
        char names[128];
        fail_msg("SAFE: %s", supervisor_fault_names((uint32_t)f->status.safe_cause, names, sizeof names));
    }
    /* 0.5 s of wall clock: no new warning yet, and one reconnect due after 1 s. */
    assert_null(strstr(f->log + after_first, "LCM"));
    assert_false(controller_node_lcm_retry_due(&f->node));
    f->clock_us += CONTROLLER_NODE_LCM_RETRY_US;
    assert_true(controller_node_lcm_retry_due(&f->node));
    assert_false(controller_node_lcm_retry_due(&f->node));
    f->clock_us += CONTROLLER_NODE_LCM_WARN_US;
    controller_node_lcm_failed(&f->node, "reconnect failed");
    assert_non_null(strstr(f->log + after_first, "warning: LCM reconnect failed (501 LCM failures since the "
                                                 "last message); control goes on without LCM"));
    /* Reconnected: said once the rate limit allows, in a later period. */
    controller_node_lcm_restored(&f->node);
    assert_false(controller_node_lcm_retry_due(&f->node));
    lockstep_period(f);
    assert_null(strstr(f->log + after_first, "LCM reconnected"));
    f->clock_us += CONTROLLER_NODE_LCM_WARN_US;
    lockstep_period(f);
    assert_non_null(strstr(f->log + after_first, "LCM reconnected after 502 failures"));
    /* A connection that fails again right after each reconnect: no flood, one reconnect per second. */
    const size_t flapping = f->log_len;
    int reconnects = 0;
    for (int i = 0; i < 600; i++) { /* 6 s of wall clock */
        controller_node_lcm_failed(&f->node, "receive failed");
        if (controller_node_lcm_retry_due(&f->node)) {
            reconnects++;
            controller_node_lcm_restored(&f->node);
        }
        lockstep_period(f);
        f->clock_us += 10000;
    }
    assert_in_range(reconnects, 6, 7);
    size_t lines = 0;
    for (const char *p = f->log + flapping; (p = strstr(p, " s: warning: LCM ")) != NULL; p++) {
        lines++;
    }
    for (const char *p = f->log + flapping; (p = strstr(p, " s: LCM reconnected")) != NULL; p++) {
        lines++;
    }
    assert_in_range(lines, 1, 2);
}

static void test_realtime_pacing(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_REALTIME);
    *state = f;
    fx_init(f); /* start: wall 1 000 000 */
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    controller_node_wait_t w;
    /* Before the process waited, no tick is taken even if the deadline passed. */
    f->clock_us = 1010000;
    controller_node_wait(&f->node, &w);
    assert_false(w.ready);
    assert_true(w.timer);
    assert_int_equal(w.deadline_us, 1010000);
    f->clock_us = 1004000;
    controller_node_woke(&f->node);
    /* Frames are stamped with the controller time of the wake. */
    assert_int_equal(controller_node_time_us(&f->node), 4000);
    controller_node_wait(&f->node, &w);
    assert_false(w.ready);
    f->clock_us = 1010300;
    controller_node_woke(&f->node);
    controller_node_wait(&f->node, &w);
    assert_true(w.ready);
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    assert_int_equal(f->status.utime, 10000);
    assert_double_near(f->status.period_jitter_us, 300.0, 0.0);
    assert_int_equal(f->status.overruns, 0);
    /* 2.5 periods late: an overrun; the missed periods are skipped, time is the last deadline reached. */
    f->clock_us = 1045000;
    controller_node_woke(&f->node);
    controller_node_wait(&f->node, &w);
    assert_true(w.ready);
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    assert_int_equal(f->status.utime, 40000);
    assert_int_equal(f->status.cycle, 2);
    assert_int_equal(f->status.overruns, 1);
    assert_double_near(f->status.period_jitter_us, 25000.0, 0.0);
    controller_node_wait(&f->node, &w);
    assert_int_equal(w.deadline_us, 1050000);
    /* Shutdown: the final PUMP_CMD (off, SAFE) and the summary. */
    f->n_sent = 0;
    controller_node_shutdown(&f->node, "signal");
    assert_int_equal(f->n_sent, 1);
    rig_msg_t m;
    assert_true(last_sent(f, rig_can_id(RIG_MSG_PUMP_CMD, RIG_NODE_CONTROLLER), &m));
    assert_false(m.pump_cmd.enable);
    assert_int_equal(m.pump_cmd.mode, RIG_PUMP_MODE_SAFE);
    assert_non_null(
        strstr(f->log, "stopped at t=0.040 s after 3 periods (signal); overruns 1, worst lateness 25000 us"));
    assert_non_null(strstr(f->log, "\nLEVEL1 received 0: E2E initial 0"));
    assert_non_null(strstr(f->log, "\nPUMP_FB received 0: "));
}

static void test_scaled_pacing(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_SCALED);
    *state = f;
    f->cfg.time.scale = 4.0;
    f->cfg.time.duration_s = 0.03;
    fx_init(f);
    uint64_t deadlines[3];
    for (int i = 0; i < 3; i++) {
        assert_false(controller_node_done(&f->node));
        assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
        controller_node_wait_t w;
        controller_node_wait(&f->node, &w);
        assert_true(w.timer);
        deadlines[i] = w.deadline_us;
        f->clock_us = w.deadline_us;
        controller_node_woke(&f->node);
        controller_node_wait(&f->node, &w);
        assert_true(w.ready);
    }
    /* 10 ms of controller time every 2.5 ms of wall clock. */
    assert_int_equal(deadlines[0], 1002500);
    assert_int_equal(deadlines[1], 1005000);
    assert_int_equal(deadlines[2], 1007500);
    assert_int_equal(f->status.utime, 20000);
    assert_true(controller_node_done(&f->node)); /* time.duration 0.03 s reached */
}

static void test_bus_drop_and_failure(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    fx_init(f);
    f->result = CONTROLLER_NODE_BUS_DROPPED;
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    assert_int_equal(f->node.ctrl.stats.tx_errors, 4);
    const rig_stream_stats_t *tx = rig_tx_stats(&f->node.tx, rig_can_id(RIG_MSG_SYNC, RIG_NODE_CONTROLLER));
    assert_int_equal(tx->drops, 1);
    f->result = CONTROLLER_NODE_BUS_SENT;
    f->clock_us += 300000; /* no echo of the dropped SYNC: lockstep timeout */
    controller_node_wait_t w;
    controller_node_wait(&f->node, &w);
    assert_true(w.ready);
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    assert_true((faults(f) & CTRL_FAULT_TX_ERROR) != 0);
    f->result = CONTROLLER_NODE_BUS_FAILED;
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_ERR_BUS);
    assert_int_equal(f->status.cycle, 2);
    controller_node_shutdown(&f->node, "fault");
    assert_non_null(strstr(f->log, "warning: the final PUMP_CMD (flow 0, enable off) could not be sent"));
    assert_non_null(strstr(f->log, "after 2 periods (fault)"));
}

static void test_no_allocation_after_init(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    fx_init(f);
    const long before = test_alloc_count();
    run_to_run(f);
    for (int i = 0; i < 200; i++) {
        lockstep_period(f);
    }
    rig_msg_t m = setpoint_msg(10.0);
    deliver(f, &m);
    controller_node_shutdown(&f->node, "duration reached");
    if (TEST_COUNTS_ALLOCATIONS) {
        assert_int_equal(test_alloc_count(), before);
    }
}

/* ---- issue 11: stalls, kernel receive times, the PUMP_FB watchdog in time, output check, TX priority,
 * receive budget ---- */

/* One realtime period with a healthy plant: the process wakes 5 ms after the period, the plant's frames
 * come in (stamped with the wake), then the deadline. */
static void rt_period(fx_t *f, bool plant)
{
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    controller_node_wait_t w;
    controller_node_wait(&f->node, &w);
    assert_true(w.timer);
    f->clock_us = w.deadline_us - 5000u;
    controller_node_woke(&f->node);
    if (plant) {
        send_heartbeats(f);
        send_level(f, RIG_NODE_LEVEL1, 13.6);
        send_level(f, RIG_NODE_LEVEL2, 9.0);
        send_switch(f, RIG_SWITCH_HEALTHY, RIG_SWITCH_HEALTHY);
        /* The drive delivers what the supervisor's lag model expects: no PUMP_FEEDBACK disagreement. */
        send_pump_fb(f, f->node.ctrl.sup.q_lagged_cm3s, last_sync(f));
    }
    f->clock_us = w.deadline_us;
    controller_node_woke(&f->node);
    controller_node_wait(&f->node, &w);
    assert_true(w.ready);
}

static void rt_to_run(fx_t *f)
{
    for (int i = 0; i < 50 && f->status.state != SUPERVISOR_RUN; i++) {
        rt_period(f, true);
    }
    assert_int_equal(f->status.state, SUPERVISOR_RUN);
}

/* The process stops for 10 s (SIGSTOP, a blocked call). What queued meanwhile is fresh by its kernel time,
 * and the pump answered the last SYNC: only the gap itself tells. The first period after it is SAFE with
 * STALL and pump-off, and the algorithm is not run on the data of before the gap. */
static void test_stall_trips_at_the_first_period_after_the_gap(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_REALTIME);
    *state = f;
    fx_init(f);
    rt_to_run(f);
    for (int i = 0; i < 5; i++) {
        rt_period(f, true);
    }
    assert_int_equal(f->status.state, SUPERVISOR_RUN);
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    assert_true(f->status.pump_enable);
    const pid_terms_t last = f->node.ctrl.pid.last; /* the PID's last update, before the gap */
    const double integral = f->node.ctrl.pid.integral;
    const uint8_t sync = last_sync(f);
    const int64_t cycle = f->status.cycle;
    f->clock_us += 10000000u; /* the stall */
    rig_msg_t m = {.kind = RIG_MSG_PUMP_FB, .node = RIG_NODE_PUMP};
    m.pump_fb.status = RIG_PUMP_RUNNING;
    m.pump_fb.flow_cm3s = f->node.ctrl.sup.q_lagged_cm3s;
    m.pump_fb.sync_echo = sync;
    queue(f, &m, 9999000u); /* the answer to the last SYNC, 1 ms after it */
    for (rig_node_t n = RIG_NODE_PUMP; n <= RIG_NODE_LEVEL2; n++) {
        rig_msg_t hb = {.kind = RIG_MSG_HEARTBEAT, .node = n};
        hb.heartbeat.state = RIG_NMT_OPERATIONAL;
        queue(f, &hb, 3000u);
    }
    rig_msg_t l1 = level_msg(RIG_NODE_LEVEL1, 13.6);
    rig_msg_t l2 = level_msg(RIG_NODE_LEVEL2, 9.0);
    queue(f, &l1, 2000u);
    queue(f, &l2, 2000u);
    controller_node_woke(&f->node);
    assert_int_equal(controller_node_drain(&f->node), CONTROLLER_NODE_OK);
    controller_node_wait_t w;
    controller_node_wait(&f->node, &w);
    assert_true(w.ready);
    f->n_sent = 0;
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    assert_int_equal(f->status.cycle, cycle + 1);
    assert_int_equal(f->status.state, SUPERVISOR_SAFE);
    assert_int_equal(safe_cause(f), CTRL_FAULT_STALL);
    assert_true((faults(f) & CTRL_FAULT_STALL) != 0);
    assert_false(f->status.pump_enable);
    assert_double_near(f->status.q_cmd_cm3s, 0.0, 0.0);
    assert_int_equal(f->sent[0].can_id, rig_can_id(RIG_MSG_PUMP_CMD, RIG_NODE_CONTROLLER));
    rig_msg_t cmd;
    assert_int_equal(rig_decode(&f->sent[0], &cmd), RIG_OK);
    assert_false(cmd.pump_cmd.enable);
    assert_int_equal(cmd.pump_cmd.mode, RIG_PUMP_MODE_SAFE);
    assert_double_near(cmd.pump_cmd.flow_cm3s, 0.0, 0.0);
    /* The period before the gap was the last the PID computed. */
    assert_memory_equal(&f->node.ctrl.pid.last, &last, sizeof last);
    assert_double_near(f->node.ctrl.pid.integral, integral, 0.0);
    assert_int_equal(controller_node_stats(&f->node)->stalls, 1);
    assert_non_null(strstr(f->log, "the controller stalled: 10.000 s since the last period"));
    /* SAFE holds; a reset is needed (the trip is an event, cleared by it). */
    rt_period(f, true);
    assert_int_equal(f->status.state, SUPERVISOR_SAFE);
    assert_memory_equal(&f->node.ctrl.pid.last, &last, sizeof last);
}

/* Frames read late carry their kernel receive time: levels that queued 0.5 s ago are 0.5 s old, so the level
 * watchdog trips although they are read just before the period. */
static void test_queued_frames_are_as_old_as_their_kernel_time(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_REALTIME);
    *state = f;
    fx_init(f);
    rt_to_run(f);
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    controller_node_wait_t w;
    controller_node_wait(&f->node, &w);
    f->clock_us = w.deadline_us - 1000u;
    const uint64_t t_read = tank_timebase_at_wall_us(&f->node.timebase, f->clock_us);
    rig_msg_t l1 = level_msg(RIG_NODE_LEVEL1, 13.6);
    queue(f, &l1, 4000u);
    controller_node_woke(&f->node);
    assert_int_equal(controller_node_drain(&f->node), CONTROLLER_NODE_OK);
    assert_int_equal(f->node.ctrl.sup.streams[SUPERVISOR_STREAM_LEVEL1].last_valid_us, t_read - 4000u);
    /* The stall case without a stall: 0.5 s old levels, read now. */
    for (int i = 0; i < 60; i++) {
        rt_period(f, true);
    }
    assert_int_equal(f->status.state, SUPERVISOR_RUN);
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    controller_node_wait(&f->node, &w);
    f->clock_us = w.deadline_us - 1000u;
    rig_msg_t l2 = level_msg(RIG_NODE_LEVEL2, 9.0);
    l1 = level_msg(RIG_NODE_LEVEL1, 13.6);
    queue(f, &l1, 500000u);
    queue(f, &l2, 500000u);
    controller_node_woke(&f->node);
    assert_int_equal(controller_node_drain(&f->node), CONTROLLER_NODE_OK);
    f->clock_us = w.deadline_us;
    controller_node_woke(&f->node);
    controller_node_wait(&f->node, &w);
    assert_true(w.ready);
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    assert_int_equal(f->status.state, SUPERVISOR_SAFE);
    assert_true((faults(f) & (CTRL_FAULT_LEVEL1_TIMEOUT | CTRL_FAULT_LEVEL2_TIMEOUT)) != 0);
    /* Lockstep: the node's (simulated) time, whatever the age. */
    fx_t *g = fx_new(CONTROLLER_TIME_LOCKSTEP);
    fx_init(g);
    assert_int_equal(controller_node_period(&g->node), CONTROLLER_NODE_OK);
    rig_msg_t l = level_msg(RIG_NODE_LEVEL1, 13.6);
    queue(g, &l, 500000u);
    assert_int_equal(controller_node_drain(&g->node), CONTROLLER_NODE_OK);
    assert_int_equal(g->node.ctrl.sup.streams[SUPERVISOR_STREAM_LEVEL1].last_valid_us, PERIOD_US);
    free(g);
}

/* The PUMP_FB watchdog runs in controller time: a controller that overruns (a period every 50 ms of wall
 * clock, the missed ones skipped) and gets no PUMP_FB trips once 0.1 s passed since the unanswered SYNC, not
 * after 10 of its periods (0.5 s). */
static void test_pump_fb_watchdog_counts_time_not_periods(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_REALTIME);
    *state = f;
    fx_init(f);
    rt_to_run(f);
    const uint64_t t0 = (uint64_t)f->status.utime;
    for (int i = 0; i < 10 && f->status.state == SUPERVISOR_RUN; i++) {
        controller_node_wait_t w;
        controller_node_wait(&f->node, &w);
        f->clock_us = w.deadline_us + 40000u;
        controller_node_woke(&f->node);
        send_heartbeats(f);
        send_level(f, RIG_NODE_LEVEL1, 13.6);
        send_level(f, RIG_NODE_LEVEL2, 9.0);
        send_switch(f, RIG_SWITCH_HEALTHY, RIG_SWITCH_HEALTHY);
        controller_node_wait(&f->node, &w);
        assert_true(w.ready);
        assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    }
    assert_int_equal(f->status.state, SUPERVISOR_SAFE);
    assert_int_equal(safe_cause(f), CTRL_FAULT_PUMP_FB_TIMEOUT);
    /* Oldest unanswered SYNC about 50 ms after t0; the first period more than 0.1 s later: about 4 periods
     * (counting 10 periods would take over 0.5 s). */
    assert_true((uint64_t)f->status.utime - t0 <= 210000u);
    assert_int_equal(controller_node_stats(&f->node)->stalls, 0);
}

/* A NaN from the algorithm is not sent: flow 0, enable off, OUTPUT_INVALID, and SAFE at the next period. */
static void test_nan_output_is_not_sent(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    f->cfg.control.feedforward = false;
    fx_init(f);
    run_to_run(f);
    f->node.ctrl.pid.integral = NAN; /* what an overflowing gain or a broken state gives */
    f->n_sent = 0;
    lockstep_period(f);
    rig_msg_t m;
    assert_true(last_sent(f, rig_can_id(RIG_MSG_PUMP_CMD, RIG_NODE_CONTROLLER), &m));
    assert_false(m.pump_cmd.enable);
    assert_double_near(m.pump_cmd.flow_cm3s, 0.0, 0.0);
    assert_true((faults(f) & CTRL_FAULT_OUTPUT_INVALID) != 0);
    assert_double_near(f->status.q_cmd_cm3s, 0.0, 0.0);
    lockstep_period(f);
    assert_int_equal(f->status.state, SUPERVISOR_SAFE);
    assert_int_equal(safe_cause(f), CTRL_FAULT_OUTPUT_INVALID);
}

/* ENOBUFS (the TX queue stays full): PUMP_CMD goes first with its waits, the period blocks at most
 * CONTROLLER_NODE_TX_WAITS_PER_PERIOD waits instead of 3 per frame, CTRL_STATUS and HEARTBEAT are not
 * tried, and every period tries the pump-off first again. */
static void test_enobufs_pump_off_first_and_bounded(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    fx_init(f);
    run_to_run(f);
    f->result = CONTROLLER_NODE_BUS_DROPPED;
    const canid_t pump = rig_can_id(RIG_MSG_PUMP_CMD, RIG_NODE_CONTROLLER);
    for (int period = 0; period < 3; period++) {
        f->n_tried = 0;
        assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
        f->clock_us += 300000u; /* the lockstep timeout: nothing answers */
        controller_node_wait_t w;
        controller_node_wait(&f->node, &w);
        assert_true(w.ready);
        assert_true(f->n_tried >= 2);
        assert_int_equal(f->tried[0], pump);
        assert_int_equal(f->tried_waits[0], CAN_BUS_SEND_RETRIES);
        unsigned waits = 0;
        for (size_t i = 0; i < f->n_tried; i++) {
            waits += f->tried_waits[i];
            assert_int_not_equal(f->tried[i], rig_can_id(RIG_MSG_CTRL_STATUS, RIG_NODE_CONTROLLER));
            assert_int_not_equal(f->tried[i], rig_can_id(RIG_MSG_HEARTBEAT, RIG_NODE_CONTROLLER));
        }
        assert_true(waits <= CONTROLLER_NODE_TX_WAITS_PER_PERIOD);
        assert_int_equal(f->tried[f->n_tried - 1], rig_can_id(RIG_MSG_SYNC, RIG_NODE_CONTROLLER));
    }
    /* The PUMP_FB watchdog and the lockstep timeouts send it to SAFE; pump-off is still tried first. */
    for (int i = 0; i < 20 && f->status.state != SUPERVISOR_SAFE; i++) {
        assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
        f->clock_us += 300000u;
        controller_node_wait_t w;
        controller_node_wait(&f->node, &w);
    }
    assert_int_equal(f->status.state, SUPERVISOR_SAFE);
    f->n_tried = 0;
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    assert_int_equal(f->tried[0], pump);
    assert_true(controller_node_stats(&f->node)->tx_deferred > 0);
    /* The final pump-off may wait longer. */
    f->n_tried = 0;
    controller_node_shutdown(&f->node, "signal");
    assert_int_equal(f->n_tried, 1);
    assert_int_equal(f->tried_waits[0], CONTROLLER_NODE_SHUTDOWN_WAITS);
}

/* A node floods a subscribed ID: the drain stops after its budget, the loop stops polling the bus until the
 * next period, and the control step runs every period. */
static void test_flood_does_not_starve_the_control_step(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_REALTIME);
    *state = f;
    fx_init(f);
    rt_to_run(f);
    rig_msg_t emcy = {.kind = RIG_MSG_EMCY, .node = RIG_NODE_HMI};
    f->flood_frame = encode(f, &emcy);
    f->flood = true;
    const int64_t cycle = f->status.cycle;
    for (int i = 0; i < 20; i++) {
        assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
        controller_node_wait_t w;
        controller_node_wait(&f->node, &w);
        assert_false(w.skip_bus);
        f->clock_us = w.deadline_us - 5000u;
        controller_node_woke(&f->node);
        f->n_recv = 0;
        assert_int_equal(controller_node_drain(&f->node), CONTROLLER_NODE_OK);
        assert_int_equal(f->n_recv, CONTROLLER_NODE_RX_PER_PERIOD);
        send_heartbeats(f);
        send_level(f, RIG_NODE_LEVEL1, 13.6);
        send_level(f, RIG_NODE_LEVEL2, 9.0);
        send_switch(f, RIG_SWITCH_HEALTHY, RIG_SWITCH_HEALTHY);
        send_pump_fb(f, f->node.ctrl.telemetry.q_cmd_cm3s, last_sync(f));
        controller_node_wait(&f->node, &w);
        assert_true(w.skip_bus);
        assert_false(w.ready);
        f->clock_us = w.deadline_us;
        controller_node_woke(&f->node);
        controller_node_wait(&f->node, &w);
        assert_true(w.ready);
    }
    assert_int_equal(controller_node_period(&f->node), CONTROLLER_NODE_OK);
    assert_int_equal(f->status.cycle, cycle + 21);
    assert_int_equal(f->status.state, SUPERVISOR_RUN);
    assert_int_equal(controller_node_stats(&f->node)->rx_capped_periods, 20);
    assert_non_null(strstr(f->log, "64 frames read this period, the rest waits for the next one"));
}

static void test_init_errors(void **state)
{
    fx_t *f = fx_new(CONTROLLER_TIME_LOCKSTEP);
    *state = f;
    controller_node_config_t cfg = {
        .config = &f->cfg, .fis = &f->fis, .clock = {.now_us = fake_now, .user = f}, .virtual_bus = true};
    tank_error_t err;
    assert_int_equal(controller_node_init(&f->node, &cfg, &err), CONTROLLER_NODE_ERR_CONFIG);
    assert_non_null(strstr(err.message, "send function"));
    cfg.bus.send = fake_send;
    f->cfg.setpoint.h2_cm = 29.0;
    assert_int_equal(controller_node_init(&f->node, &cfg, &err), CONTROLLER_NODE_ERR_CONFIG);
    assert_non_null(strstr(err.message, "setpoint"));
    f->cfg.setpoint.h2_cm = 9.0;
    f->cfg.time.scale = -1.0; /* the time base refuses it */
    f->cfg.time.mode = (int)CONTROLLER_TIME_SCALED;
    assert_int_equal(controller_node_init(&f->node, &cfg, &err), CONTROLLER_NODE_ERR_CONFIG);
    assert_string_not_equal(err.message, "");
    assert_string_equal(controller_node_strerror(CONTROLLER_NODE_ERR_CONFIG), "configuration refused");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_rx_ids_are_the_subscribed_frames),
        cmocka_unit_test_teardown(test_period_frames_order_and_telemetry, teardown),
        cmocka_unit_test_teardown(test_lockstep_handshake, teardown),
        cmocka_unit_test_teardown(test_node_info_mismatch_keeps_out_of_run, teardown),
        cmocka_unit_test_teardown(test_node_info_foreign_hmi_is_refused, teardown),
        cmocka_unit_test_teardown(test_lockstep_timeout, teardown),
        cmocka_unit_test_teardown(test_heartbeats_levels_pump_fb_bring_run, teardown),
        cmocka_unit_test_teardown(test_level_calibration_applied_before_the_supervisor, teardown),
        cmocka_unit_test_teardown(test_e2e_verdicts_on_levels, teardown),
        cmocka_unit_test_teardown(test_level_timeout, teardown),
        cmocka_unit_test_teardown(test_bad_frames, teardown),
        cmocka_unit_test_teardown(test_setpoint_frames, teardown),
        cmocka_unit_test_teardown(test_on_demand_gap_resynchronises, teardown),
        cmocka_unit_test_teardown(test_ctrl_cmd_frames, teardown),
        cmocka_unit_test_teardown(test_emcy_of_each_node_is_logged, teardown),
        cmocka_unit_test_teardown(test_lcm_commands_and_events, teardown),
        cmocka_unit_test_teardown(test_timed_actions_and_bus_error, teardown),
        cmocka_unit_test_teardown(test_remote_commands_refused_on_a_real_bus, teardown),
        cmocka_unit_test_teardown(test_remote_settings, teardown),
        cmocka_unit_test_teardown(test_simulated_time_refused_on_a_real_bus, teardown),
        cmocka_unit_test_teardown(test_lcm_failure_does_not_stop_control, teardown),
        cmocka_unit_test_teardown(test_realtime_pacing, teardown),
        cmocka_unit_test_teardown(test_scaled_pacing, teardown),
        cmocka_unit_test_teardown(test_bus_drop_and_failure, teardown),
        cmocka_unit_test_teardown(test_no_allocation_after_init, teardown),
        cmocka_unit_test_teardown(test_init_errors, teardown),
        cmocka_unit_test_teardown(test_stall_trips_at_the_first_period_after_the_gap, teardown),
        cmocka_unit_test_teardown(test_queued_frames_are_as_old_as_their_kernel_time, teardown),
        cmocka_unit_test_teardown(test_pump_fb_watchdog_counts_time_not_periods, teardown),
        cmocka_unit_test_teardown(test_nan_output_is_not_sent, teardown),
        cmocka_unit_test_teardown(test_enobufs_pump_off_first_and_bounded, teardown),
        cmocka_unit_test_teardown(test_flood_does_not_starve_the_control_step, teardown),
        cmocka_unit_test_teardown(test_switch_trip_from_frame, teardown),
        cmocka_unit_test_teardown(test_switch_missing_heartbeat, teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
