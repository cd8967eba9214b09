/* plant_runner driven in-process with a fake bus and a fake clock (tests/support/plant_fake.h): lockstep
 * handshake and determinism, commands and the drive watchdog, events, sensor communication faults, pacing,
 * model failure. */
#include "test_util.h"

#include <stdlib.h>
#include <string.h>

#include "plant_fake.h"
#include "plant_runner.h"

/* Counting allocator: after plant_runner_start nothing may allocate (docs: no allocation in the loop).
 * AddressSanitizer brings its own malloc: not counted there. */
#include "alloc_counter.h"
/* Allocations between the end of plant_runner_start and the end of the last scripted_run loop. */
static long allocs_in_loop;

/* Large: static storage instead of the test's stack. */
static plant_fake_t fake_a;
static plant_fake_t fake_b;
static plant_runner_t runner_a;
static plant_runner_t runner_b;
/* The caller-owned error record every runner call of these tests fills. */
static tank_error_t run_err;
static tank_config_event_t event_storage[16];

static void base_config(plant_config_t *cfg, plant_time_mode_t mode)
{
    plant_fake_config(cfg, mode);
    cfg->level1.quant_cm = 0.0;
    cfg->level2.quant_cm = 0.0;
}

static rig_msg_t decode(const struct can_frame *fr)
{
    rig_msg_t m;
    assert_int_equal(rig_decode(fr, &m), RIG_OK);
    return m;
}

static void test_lockstep_handshake(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    plant_fake_start(&runner_a, &fake_a, &cfg, NULL, &run_err);
    /* Instant 0: boot-up heartbeats of the four nodes, each followed by its NODE_INFO, then the first samples
     * and switch states (not ready yet). */
    assert_int_equal(fake_a.n_frames, 11);
    const canid_t boot_ids[11] = {0x702, 0x692, 0x703, 0x693, 0x704, 0x694,
                                  0x706, 0x696, 0x110, 0x111, 0x090};
    for (unsigned i = 0; i < 11; ++i) {
        assert_int_equal(fake_a.frames[i].can_id, boot_ids[i]);
        const rig_msg_t m = decode(&fake_a.frames[i]);
        if (i < 8 && i % 2u == 0u) {
            assert_int_equal(m.heartbeat.state, RIG_NMT_BOOT);
            assert_false(m.heartbeat.fault);
        } else if (i < 8) {
            assert_int_equal(m.kind, RIG_MSG_NODE_INFO);
            assert_int_equal(m.node_info.protocol_major, RIG_PROTOCOL_MAJOR);
            assert_int_equal(m.node_info.protocol_minor, RIG_PROTOCOL_MINOR);
            assert_int_equal(m.node_info.layout_hash, RIG_LAYOUT_HASH);
        } else if (i < 10) {
            assert_true(m.level.status & RIG_LEVEL_NOT_READY);
        } else {
            assert_true(m.level_switch.not_ready);
            assert_int_equal(m.level_switch.tank[0], RIG_SWITCH_HEALTHY);
            assert_int_equal(m.level_switch.tank[1], RIG_SWITCH_HEALTHY);
        }
    }
    assert_int_equal(fake_a.n_truth, 1);
    assert_int_equal(plant_runner_time_us(&runner_a), 0);

    /* Each SYNC: exactly one period, then LEVEL1, LEVEL2, LEVEL_SWITCH (every 100 ms; its NotReady clears at
     * 100 ms, on that grid) and PUMP_FB with the echo, in that order. The heartbeats (500 ms cycle) go out at
     * once on the NMT changes: PRE_OPERATIONAL at 10 ms, OPERATIONAL at 100 ms (nodes.preop). */
    for (unsigned k = 0; k < 30; ++k) {
        const size_t before = fake_a.n_frames;
        const struct can_frame s = plant_fake_sync((uint8_t)(250 + k));
        assert_int_equal(plant_runner_on_frame(&runner_a, &s, &run_err), PLANT_RUNNER_OK);
        assert_int_equal(plant_runner_time_us(&runner_a), (k + 1) * 10000u);
        assert_int_equal(fake_a.n_truth, k + 2);
        assert_int_equal(fake_a.last_truth.utime, (int64_t)(k + 1) * 10000);
        assert_int_equal(fake_a.last_truth.sample, k + 1);
        const size_t n = fake_a.n_frames - before;
        const struct can_frame *fr = &fake_a.frames[before];
        size_t i = 0;
        const uint64_t t_us = (k + 1) * 10000u;
        const bool switch_due = t_us % 100000u == 0;
        const size_t n_hb = t_us == 10000u || t_us == 100000u ? 4u : 0u; /* before the process data */
        assert_int_equal(n, n_hb + 3u + (switch_due ? 1u : 0u));
        for (unsigned h = 0; h < n_hb; ++h) {
            const rig_msg_t hb = decode(&fr[i++]);
            assert_int_equal(hb.kind, RIG_MSG_HEARTBEAT);
            assert_int_equal(hb.heartbeat.state,
                             t_us < 100000u ? RIG_NMT_PRE_OPERATIONAL : RIG_NMT_OPERATIONAL);
        }
        assert_int_equal(fr[i].can_id, 0x110);
        const rig_msg_t l1 = decode(&fr[i]);
        assert_int_equal(fr[i + 1].can_id, 0x111);
        if (switch_due) {
            assert_int_equal(fr[i + 2].can_id, 0x090);
            const rig_msg_t sw = decode(&fr[i + 2]);
            assert_int_equal(sw.level_switch.not_ready, t_us < 100000u);
            i++;
        }
        assert_int_equal(fr[i + 2].can_id, 0x120);
        const rig_msg_t fb = decode(&fr[i + 2]);
        assert_int_equal(fb.pump_fb.sync_echo, (uint8_t)(250 + k));
        assert_int_equal(fb.pump_fb.status, RIG_PUMP_STOPPED);
        /* Ready once the 100 ms pre-operational time is over. */
        assert_int_equal((l1.level.status & RIG_LEVEL_NOT_READY) != 0, (k + 1) * 10000u < 100000u);
        assert_double_near(l1.level.level_cm, fake_a.last_truth.h1_cm, 0.0005);
    }
    plant_runner_destroy(&runner_a);
}

/* A scripted lockstep session: commands with a step, noise, faults by events. */
static void scripted_run(plant_runner_t *r, plant_fake_t *f, unsigned periods)
{
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    cfg.level1.noise_std_cm = 0.05;
    cfg.level2.noise_std_cm = 0.05;
    cfg.level2.rate_hz = 50.0;
    cfg.run.seed = 7;
    static tank_config_events_t events;
    tank_config_events_init(&events, event_storage, 16);
    tank_error_t err;
    assert_int_equal(tank_config_events_load_string(&events, plant_config_schema(), "ev",
                                                    "0.5 disturbance.qd2 -20\n1.0 level1.fault spike\n"
                                                    "1.0 level1.fault_magnitude 3\n1.5 model.a2 18\n",
                                                    &err),
                     TANK_CONFIG_OK);
    plant_fake_start(r, f, &cfg, &events, &run_err);
    rig_tx_state_t ctrl;
    rig_tx_init(&ctrl);
    const long allocs_before = test_alloc_count();
    for (unsigned k = 0; k < periods; ++k) {
        const struct can_frame c = plant_fake_cmd(&ctrl, k < 100 ? 95.64 : 120.0, true);
        assert_int_equal(plant_runner_on_frame(r, &c, &run_err), PLANT_RUNNER_OK);
        const struct can_frame s = plant_fake_sync((uint8_t)k);
        assert_int_equal(plant_runner_on_frame(r, &s, &run_err), PLANT_RUNNER_OK);
    }
    allocs_in_loop = test_alloc_count() - allocs_before;
}

/* Commands, SYNC, events (disturbance, sensor fault, outlet coefficient: CVODE restarts), sensor frames,
 * heartbeats, EMCY, truth and bus statistics: none of it allocates once the runner has started. */
/* The version handshake: the controller's NODE_INFO is a request every node answers with its own; a node
 * named by nodes.foreign_info announces another protocol; a dead node stays silent. */
static void test_node_info_on_request(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    cfg.nodes.foreign_info = (int)PLANT_NODE_LEVEL2 + 1;
    cfg.level_switch.node_fault = 1; /* dead */
    plant_fake_start(&runner_a, &fake_a, &cfg, NULL, &run_err);
    rig_tx_state_t ctl;
    rig_tx_init(&ctl);
    const rig_msg_t req = rig_node_info_ours(RIG_NODE_CONTROLLER);
    struct can_frame fr;
    assert_int_equal(rig_encode(&req, &ctl, &fr, NULL), RIG_OK);
    const size_t before = fake_a.n_frames;
    assert_int_equal(plant_runner_on_frame(&runner_a, &fr, &run_err), PLANT_RUNNER_OK);
    assert_int_equal(fake_a.n_frames - before, 3u);
    const rig_node_t want[3] = {RIG_NODE_PUMP, RIG_NODE_LEVEL1, RIG_NODE_LEVEL2};
    for (unsigned i = 0; i < 3u; ++i) {
        const rig_msg_t m = decode(&fake_a.frames[before + i]);
        assert_int_equal(m.kind, RIG_MSG_NODE_INFO);
        assert_int_equal(m.node, want[i]);
        const bool foreign = want[i] == RIG_NODE_LEVEL2;
        assert_int_equal(m.node_info.protocol_major, foreign ? RIG_PROTOCOL_MAJOR + 1u : RIG_PROTOCOL_MAJOR);
        assert_int_equal(m.node_info.layout_hash, foreign ? ~RIG_LAYOUT_HASH : RIG_LAYOUT_HASH);
    }
    /* A corrupted request is no request. */
    assert_int_equal(rig_encode(&req, &ctl, &fr, NULL), RIG_OK);
    fr.data[0] ^= 0x5Au;
    const size_t after = fake_a.n_frames;
    assert_int_equal(plant_runner_on_frame(&runner_a, &fr, &run_err), PLANT_RUNNER_OK);
    assert_int_equal(fake_a.n_frames, after);
    canid_t ids[PLANT_RUNNER_RX_IDS_MAX];
    assert_int_equal(plant_runner_rx_ids(&cfg, ids, PLANT_RUNNER_RX_IDS_MAX), 3u);
    assert_int_equal(ids[2], rig_can_id(RIG_MSG_NODE_INFO, RIG_NODE_CONTROLLER));
    plant_runner_destroy(&runner_a);
}

static void test_no_allocation_after_start(void **state)
{
    (void)state;
    if (!TEST_COUNTS_ALLOCATIONS) {
        skip();
    }
    const long before = test_alloc_count();
    scripted_run(&runner_a, &fake_a, 300);
    assert_true(test_alloc_count() > before); /* the counter sees the library: tank_model_init allocates */
    assert_true(runner_a.stats.events_applied == 4 && fake_a.n_stats == 4);
    assert_int_equal(allocs_in_loop, 0);
    plant_runner_destroy(&runner_a);
}

static void test_lockstep_determinism(void **state)
{
    (void)state;
    scripted_run(&runner_a, &fake_a, 300);
    scripted_run(&runner_b, &fake_b, 300);
    assert_int_equal(fake_a.n_frames, fake_b.n_frames);
    assert_memory_equal(fake_a.frames, fake_b.frames, fake_a.n_frames * sizeof(struct can_frame));
    assert_int_equal(fake_a.n_truth, 301);
    assert_int_equal(fake_a.n_truth, fake_b.n_truth);
    for (size_t i = 0; i < fake_a.n_truth; ++i) {
        assert_int_equal(fake_a.truth_len[i], fake_b.truth_len[i]);
        assert_memory_equal(fake_a.truth[i], fake_b.truth[i], (size_t)fake_a.truth_len[i]);
    }
    /* The pump followed the commands, the noise is there, and stats went out every second. */
    assert_double_near(fake_a.last_truth.q_cmd_cm3s, 120.0, 0.0);
    assert_true(fake_a.last_truth.q_pump_cm3s > 100.0);
    assert_int_equal(fake_a.n_stats, 4);                  /* t = 0, 1, 2, 3 s */
    assert_int_equal(runner_a.stats.commands_valid, 290); /* not the 10 while pre-operational */
    plant_runner_destroy(&runner_a);
    plant_runner_destroy(&runner_b);
}

static void test_events_at_exact_time(void **state)
{
    (void)state;
    scripted_run(&runner_a, &fake_a, 200);
    /* truth[n] is instant n * 10 ms: qd2 changes at 0.5 s, a2 at 1.5 s, the spike fault at 1.0 s. */
    tankhil_plant_truth_t t;
    assert_true(tankhil_plant_truth_t_decode(fake_a.truth[49], 0, fake_a.truth_len[49], &t) > 0);
    assert_double_near(t.qd2_cm3s, 0.0, 0.0);
    assert_true(tankhil_plant_truth_t_decode(fake_a.truth[50], 0, fake_a.truth_len[50], &t) > 0);
    assert_double_near(t.qd2_cm3s, -20.0, 0.0);
    assert_true(tankhil_plant_truth_t_decode(fake_a.truth[99], 0, fake_a.truth_len[99], &t) > 0);
    assert_int_equal(t.sensor1_fault, LEVEL_SENSOR_FAULT_NONE);
    assert_true(tankhil_plant_truth_t_decode(fake_a.truth[100], 0, fake_a.truth_len[100], &t) > 0);
    assert_int_equal(t.sensor1_fault, LEVEL_SENSOR_FAULT_SPIKE);
    assert_double_near(t.a2, 14.3, 0.0);
    assert_true(tankhil_plant_truth_t_decode(fake_a.truth[150], 0, fake_a.truth_len[150], &t) > 0);
    assert_double_near(t.a2, 18.0, 0.0);
    assert_int_equal(runner_a.stats.events_applied, 4);
    plant_runner_destroy(&runner_a);
}

static void test_watchdog_and_invalid_commands(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    cfg.nodes.preop_s = 0.05;
    plant_fake_start(&runner_a, &fake_a, &cfg, NULL, &run_err);
    rig_tx_state_t ctrl;
    rig_tx_init(&ctrl);
    /* Commands during pre-operational (first 50 ms here) are not followed. */
    for (unsigned k = 0; k < 5; ++k) {
        const struct can_frame c = plant_fake_cmd(&ctrl, 100.0, true);
        assert_int_equal(plant_runner_on_frame(&runner_a, &c, &run_err), PLANT_RUNNER_OK);
        const struct can_frame s = plant_fake_sync((uint8_t)k);
        assert_int_equal(plant_runner_on_frame(&runner_a, &s, &run_err), PLANT_RUNNER_OK);
    }
    assert_int_equal(runner_a.stats.commands_valid, 0);
    assert_double_near(fake_a.last_truth.q_cmd_cm3s, 0.0, 0.0);
    for (unsigned k = 5; k < 20; ++k) {
        const struct can_frame c = plant_fake_cmd(&ctrl, 100.0, true);
        assert_int_equal(plant_runner_on_frame(&runner_a, &c, &run_err), PLANT_RUNNER_OK);
        const struct can_frame s = plant_fake_sync((uint8_t)k);
        assert_int_equal(plant_runner_on_frame(&runner_a, &s, &run_err), PLANT_RUNNER_OK);
    }
    assert_int_equal(runner_a.stats.commands_valid, 15);
    assert_double_near(fake_a.last_truth.q_cmd_cm3s, 100.0, 0.0);
    /* A corrupted CRC and a repeated counter are not valid commands. */
    struct can_frame bad = plant_fake_cmd(&ctrl, 10.0, true);
    bad.data[0] ^= 0xFFu;
    assert_int_equal(plant_runner_on_frame(&runner_a, &bad, &run_err), PLANT_RUNNER_OK);
    struct can_frame good = plant_fake_cmd(&ctrl, 50.0, true);
    assert_int_equal(plant_runner_on_frame(&runner_a, &good, &run_err), PLANT_RUNNER_OK);
    assert_int_equal(plant_runner_on_frame(&runner_a, &good, &run_err), PLANT_RUNNER_OK);
    assert_int_equal(runner_a.stats.commands_valid, 16);
    assert_int_equal(runner_a.stats.commands_invalid, 5 + 2);
    /* Commands stop at t = 0.2 s: the drive's 0.5 s watchdog trips at 0.7 s. */
    size_t emcy_at = 0;
    unsigned trip_period = 0;
    for (unsigned k = 20; k < 80; ++k) {
        const size_t before = fake_a.n_frames;
        const struct can_frame s = plant_fake_sync((uint8_t)k);
        assert_int_equal(plant_runner_on_frame(&runner_a, &s, &run_err), PLANT_RUNNER_OK);
        for (size_t i = before; i < fake_a.n_frames; ++i) {
            if (fake_a.frames[i].can_id == 0x082 && emcy_at == 0) {
                emcy_at = i;
                trip_period = k + 1;
                const rig_msg_t e = decode(&fake_a.frames[i]);
                assert_int_equal(e.emcy.code, RIG_EMCY_COMMAND_TIMEOUT);
                assert_int_equal(e.emcy.severity, RIG_SEVERITY_ERROR);
                assert_true(fake_a.last_truth.pump_watchdog_tripped);
                assert_double_near(fake_a.last_truth.q_cmd_cm3s, 0.0, 0.0);
            }
        }
    }
    assert_int_equal(trip_period, 70);
    /* The receive statistics saw the bad frames and the silence. */
    const rig_stream_stats_t *cmd_stats = rig_rx_stats(&runner_a.rx, 0x100);
    assert_int_equal(cmd_stats->e2e[E2E_CRC_ERROR], 1);
    assert_int_equal(cmd_stats->e2e[E2E_REPEATED], 1);
    assert_int_equal(cmd_stats->e2e[E2E_TIMEOUT], 1);
    const rig_msg_t fb = decode(&fake_a.frames[fake_a.n_frames - 1]);
    assert_int_equal(fb.pump_fb.status, RIG_PUMP_FAULT);
    assert_int_equal(fb.pump_fb.faults, RIG_PUMP_FAULT_WATCHDOG);
    assert_true(fake_a.last_truth.q_pump_cm3s < 60.0);
    /* Recovery: the next valid command clears the trip, an EMCY error reset goes out. */
    const struct can_frame c = plant_fake_cmd(&ctrl, 80.0, true);
    assert_int_equal(plant_runner_on_frame(&runner_a, &c, &run_err), PLANT_RUNNER_OK);
    const size_t before = fake_a.n_frames;
    const struct can_frame s = plant_fake_sync(80);
    assert_int_equal(plant_runner_on_frame(&runner_a, &s, &run_err), PLANT_RUNNER_OK);
    assert_int_equal(fake_a.frames[before].can_id, 0x082);
    assert_int_equal(decode(&fake_a.frames[before]).emcy.code, RIG_EMCY_NO_ERROR);
    const rig_msg_t fb2 = decode(&fake_a.frames[fake_a.n_frames - 1]);
    assert_int_equal(fb2.pump_fb.status, RIG_PUMP_RUNNING);
    assert_int_equal(fb2.pump_fb.faults, 0);
    assert_false(fake_a.last_truth.pump_watchdog_tripped);
    plant_runner_destroy(&runner_a);
}

/* Runs `periods` lockstep periods commanding `flow`; returns the last PUMP_FB. */
static rig_msg_t run_commanded(rig_tx_state_t *ctrl, unsigned first, unsigned periods, double flow)
{
    rig_msg_t fb;
    memset(&fb, 0, sizeof(fb));
    for (unsigned k = first; k < first + periods; ++k) {
        const struct can_frame c = plant_fake_cmd(ctrl, flow, true);
        assert_int_equal(plant_runner_on_frame(&runner_a, &c, &run_err), PLANT_RUNNER_OK);
        const struct can_frame s = plant_fake_sync((uint8_t)k);
        assert_int_equal(plant_runner_on_frame(&runner_a, &s, &run_err), PLANT_RUNNER_OK);
        fb = decode(&fake_a.frames[fake_a.n_frames - 1]);
        assert_int_equal(fb.kind, RIG_MSG_PUMP_FB);
    }
    return fb;
}

static void test_pump_faults_by_events(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    static tank_config_events_t events;
    tank_config_events_init(&events, event_storage, 16);
    tank_error_t err;
    assert_int_equal(tank_config_events_load_string(&events, plant_config_schema(), "ev",
                                                    "3 pump.fault dead\n6 pump.fault stuck\n", &err),
                     TANK_CONFIG_OK);
    plant_fake_start(&runner_a, &fake_a, &cfg, &events, &run_err);
    rig_tx_state_t ctrl;
    rig_tx_init(&ctrl);
    rig_msg_t fb = run_commanded(&ctrl, 0, 300, 100.0);
    assert_double_near(fb.pump_fb.flow_cm3s, 100.0 * (1.0 - exp(-2.95)), 0.3);
    assert_int_equal(fb.pump_fb.status, RIG_PUMP_RUNNING);
    /* Dead from 3 s: the flow decays with Tc = 1 s while the drive still says RUNNING, and no EMCY. */
    fb = run_commanded(&ctrl, 300, 299, 100.0); /* up to t = 5.99 s */
    assert_int_equal(fb.pump_fb.status, RIG_PUMP_RUNNING);
    assert_true(fb.pump_fb.flow_cm3s < 100.0 * exp(-2.9) + 0.5);
    assert_double_near(fake_a.last_truth.q_cmd_cm3s, 0.0, 0.0);
    for (size_t i = 0; i < fake_a.n_frames; ++i) {
        assert_int_not_equal(fake_a.frames[i].can_id, 0x082);
    }
    /* Stuck from 6 s: it holds the flow it had then, whatever is commanded. */
    fb = run_commanded(&ctrl, 599, 1, 250.0); /* the instant t = 6 s: the fault starts */
    assert_int_equal(fb.pump_fb.status, RIG_PUMP_RUNNING);
    const double held = fake_a.last_truth.q_pump_cm3s;
    assert_double_near(fake_a.last_truth.q_cmd_cm3s, held, 0.0);
    fb = run_commanded(&ctrl, 600, 100, 250.0);
    assert_double_near(fb.pump_fb.flow_cm3s, held, 0.01); /* the flow meter reports the stuck flow */
    assert_double_near(fake_a.last_truth.q_cmd_cm3s, held, 1e-3);
    assert_double_near(fake_a.last_truth.q_pump_cm3s, held, 0.01);
    plant_runner_destroy(&runner_a);

    /* Announced: State FAULT, EMCY HARDWARE with the fault code, heartbeat fault flag. */
    cfg.pump.fault_reported = true;
    cfg.pump.fault = PUMP_NODE_FAULT_DEAD;
    plant_fake_start(&runner_a, &fake_a, &cfg, NULL, &run_err);
    rig_tx_init(&ctrl);
    fb = run_commanded(&ctrl, 0, 20, 100.0);
    assert_int_equal(fb.pump_fb.status, RIG_PUMP_FAULT);
    bool emcy = false;
    bool hb_fault = false;
    for (size_t i = 0; i < fake_a.n_frames; ++i) {
        const rig_msg_t m = decode(&fake_a.frames[i]);
        if (m.kind == RIG_MSG_EMCY) {
            assert_int_equal(m.emcy.code, RIG_EMCY_HARDWARE);
            assert_int_equal(m.emcy.info, PUMP_NODE_FAULT_DEAD);
            emcy = true;
        }
        if (m.kind == RIG_MSG_HEARTBEAT && m.node == RIG_NODE_PUMP) {
            hb_fault = m.heartbeat.fault;
        }
    }
    assert_true(emcy && hb_fault);
    plant_runner_destroy(&runner_a);
}

static void test_sensor_faults_on_the_wire(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    cfg.level1.fault_reported = false; /* silent */
    static tank_config_events_t events;
    tank_config_events_init(&events, event_storage, 16);
    tank_error_t err;
    assert_int_equal(tank_config_events_load_string(&events, plant_config_schema(), "ev",
                                                    "0.2 level1.fault stuck\n0.2 level2.fault drift\n"
                                                    "0.2 level2.fault_magnitude 2\n0.4 level2.fault none\n",
                                                    &err),
                     TANK_CONFIG_OK);
    plant_fake_start(&runner_a, &fake_a, &cfg, &events, &run_err);
    double stuck_value = NAN;
    unsigned emcy2 = 0;
    for (unsigned k = 0; k < 60; ++k) {
        const size_t before = fake_a.n_frames;
        const struct can_frame s = plant_fake_sync((uint8_t)k);
        assert_int_equal(plant_runner_on_frame(&runner_a, &s, &run_err), PLANT_RUNNER_OK);
        const double t = (k + 1) * 0.01;
        for (size_t i = before; i < fake_a.n_frames; ++i) {
            const rig_msg_t m = decode(&fake_a.frames[i]);
            if (m.kind == RIG_MSG_LEVEL && m.node == RIG_NODE_LEVEL1) {
                if (t >= 0.2 - 1e-9) {
                    if (!isfinite(stuck_value)) {
                        stuck_value = m.level.level_cm;
                    }
                    assert_double_near(m.level.level_cm, stuck_value, 0.0);
                }
                assert_false(m.level.status & RIG_LEVEL_SENSOR_FAULT); /* silent */
            } else if (m.kind == RIG_MSG_LEVEL && m.node == RIG_NODE_LEVEL2) {
                const bool drifting = t >= 0.2 - 1e-9 && t < 0.4 - 1e-9;
                const double drift = drifting ? 2.0 * (t - 0.2) : 0.0;
                assert_double_near(m.level.level_cm, fake_a.last_truth.h2_cm + drift, 0.001);
                assert_int_equal((m.level.status & RIG_LEVEL_SENSOR_FAULT) != 0, drifting);
            } else if (m.kind == RIG_MSG_EMCY) {
                assert_int_equal(m.node, RIG_NODE_LEVEL2);
                assert_int_equal(m.emcy.code, emcy2 == 0 ? RIG_EMCY_SENSOR : RIG_EMCY_NO_ERROR);
                ++emcy2;
            }
        }
    }
    assert_int_equal(emcy2, 2);
    assert_true(isfinite(stuck_value) != 0);
    plant_runner_destroy(&runner_a);
}

static void test_sensor_communication_faults(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    cfg.level1.fault = LEVEL_SENSOR_FAULT_BAD_CRC;
    cfg.level2.fault = LEVEL_SENSOR_FAULT_WRONG_COUNTER;
    cfg.level2.fault_reported = true;
    plant_fake_start(&runner_a, &fake_a, &cfg, NULL, &run_err);
    unsigned crc_errors = 0;
    int last_counter = -1;
    unsigned repeats = 0;
    unsigned jumps = 0;
    unsigned level2_emcy = 0;
    for (unsigned k = 0; k < 10; ++k) {
        const struct can_frame s = plant_fake_sync((uint8_t)k);
        assert_int_equal(plant_runner_on_frame(&runner_a, &s, &run_err), PLANT_RUNNER_OK);
    }
    for (size_t i = 0; i < fake_a.n_frames; ++i) {
        const struct can_frame *fr = &fake_a.frames[i];
        rig_msg_t m;
        if (fr->can_id == 0x110) {
            crc_errors += rig_decode(fr, &m) == RIG_ERR_CRC;
        } else if (fr->can_id == 0x111) {
            m = decode(fr);
            const int counter = fr->data[1] & 0x0F;
            if (last_counter >= 0) {
                repeats += counter == last_counter;
                jumps += counter == (last_counter + (int)LEVEL_SENSOR_COUNTER_JUMP) % 15;
            }
            last_counter = counter;
            assert_true(m.level.status & RIG_LEVEL_SENSOR_FAULT);
        } else if (fr->can_id == 0x084) {
            m = decode(fr);
            assert_int_equal(m.emcy.code, RIG_EMCY_SENSOR);
            assert_int_equal(m.emcy.info, LEVEL_SENSOR_FAULT_WRONG_COUNTER);
            ++level2_emcy;
        }
    }
    assert_int_equal(crc_errors, 11);
    assert_int_equal(repeats + jumps, 10);
    assert_in_range(repeats, 5, 6);
    assert_int_equal(level2_emcy, 1);
    plant_runner_destroy(&runner_a);
}

static void test_dropout_silences_node(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    cfg.level1.fault = LEVEL_SENSOR_FAULT_DROPOUT;
    plant_fake_start(&runner_a, &fake_a, &cfg, NULL, &run_err);
    for (unsigned k = 0; k < 50; ++k) {
        const struct can_frame s = plant_fake_sync((uint8_t)k);
        assert_int_equal(plant_runner_on_frame(&runner_a, &s, &run_err), PLANT_RUNNER_OK);
    }
    unsigned level2 = 0;
    unsigned hb_pump = 0;
    for (size_t i = 0; i < fake_a.n_frames; ++i) {
        assert_int_not_equal(fake_a.frames[i].can_id, 0x110);
        assert_int_not_equal(fake_a.frames[i].can_id, 0x703);
        level2 += fake_a.frames[i].can_id == 0x111;
        hb_pump += fake_a.frames[i].can_id == 0x702;
    }
    assert_int_equal(level2, 51);
    assert_int_equal(hb_pump, 4); /* boot-up, PRE_OPERATIONAL, OPERATIONAL, the 500 ms cycle */
    plant_runner_destroy(&runner_a);
}

/* Starts runner_a on cfg with fake_a as bus, truth and clock (no bus statistics), the clock at now_us. */
static void start_clocked(const plant_config_t *cfg, uint64_t now_us)
{
    memset(&fake_a, 0, sizeof(fake_a));
    fake_a.now_us = now_us;
    plant_runner_config_t rc = plant_fake_runner_config(&fake_a, cfg, NULL);
    rc.telemetry.bus_stats = NULL;
    assert_int_equal(plant_runner_init(&runner_a, &rc, &run_err), PLANT_RUNNER_OK);
    assert_int_equal(plant_runner_start(&runner_a, &run_err), PLANT_RUNNER_OK);
}

/* time.start = first_sync: instant 0 goes out at start, then plant time waits for the controller's first SYNC
 * however late it comes (here 2 s of wall time), and the pacer counts from that SYNC. */
static void test_realtime_first_sync_start_holds_the_initial_state(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_REALTIME);
    cfg.time.start = PLANT_START_FIRST_SYNC;
    cfg.model.qp_init_cm3s = 95.64;
    start_clocked(&cfg, 1000000);
    const size_t boot_frames = fake_a.n_frames;
    assert_true(boot_frames > 0); /* boot-up heartbeats and the first samples */
    assert_int_equal(fake_a.n_truth, 1);
    fake_a.now_us = 3000000;
    assert_int_equal(plant_runner_next_deadline_us(&runner_a), 3010000);
    assert_int_equal(plant_runner_poll(&runner_a, &run_err), PLANT_RUNNER_OK);
    assert_int_equal(plant_runner_time_us(&runner_a), 0);
    assert_int_equal(fake_a.n_frames, boot_frames);
    assert_int_equal(fake_a.n_truth, 1);
    assert_double_near(fake_a.last_truth.q_pump_cm3s, 95.64, 1e-12); /* held, not decayed */

    const struct can_frame s = plant_fake_sync(0);
    assert_int_equal(plant_runner_on_frame(&runner_a, &s, &run_err), PLANT_RUNNER_OK);
    assert_int_equal(fake_a.n_frames, boot_frames + 1);
    assert_int_equal(decode(&fake_a.frames[boot_frames]).pump_fb.sync_echo, 0);
    assert_int_equal(plant_runner_time_us(&runner_a), 0);
    assert_int_equal(plant_runner_next_deadline_us(&runner_a), 3010000);
    fake_a.now_us = 3010000;
    assert_int_equal(plant_runner_poll(&runner_a, &run_err), PLANT_RUNNER_OK);
    assert_int_equal(plant_runner_time_us(&runner_a), 10000);
    assert_int_equal(runner_a.stats.overruns, 0);
    plant_runner_destroy(&runner_a);

    /* The default starts the pacer at start-up: the same 2 s is 200 periods of drift, caught up as overruns.
     */
    cfg.time.start = PLANT_START_IMMEDIATE;
    start_clocked(&cfg, 1000000);
    fake_a.now_us = 3000000;
    assert_int_equal(plant_runner_poll(&runner_a, &run_err), PLANT_RUNNER_OK);
    assert_int_equal(plant_runner_time_us(&runner_a), 2000000);
    plant_runner_destroy(&runner_a);
}

static void test_realtime_pacing_with_fake_clock(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_SCALED);
    cfg.time.scale = 4.0; /* 10 ms of plant time every 2.5 ms of wall time */
    start_clocked(&cfg, 1000000);
    assert_int_equal(plant_runner_next_deadline_us(&runner_a), 1002500);
    fake_a.now_us = 1002499;
    assert_int_equal(plant_runner_poll(&runner_a, &run_err), PLANT_RUNNER_OK);
    assert_int_equal(plant_runner_time_us(&runner_a), 0);
    fake_a.now_us = 1002500;
    assert_int_equal(plant_runner_poll(&runner_a, &run_err), PLANT_RUNNER_OK);
    assert_int_equal(plant_runner_time_us(&runner_a), 10000);
    assert_int_equal(fake_a.last_truth.overruns, 0);
    /* A stall of 3 periods: one overrun, and plant time catches up with the wall clock. */
    fake_a.now_us = 1002500 + 3 * 2500 + 100;
    assert_int_equal(plant_runner_poll(&runner_a, &run_err), PLANT_RUNNER_OK);
    assert_int_equal(plant_runner_time_us(&runner_a), 40000);
    assert_int_equal(fake_a.last_truth.overruns, 1);
    assert_int_equal(runner_a.stats.overruns, 1);
    /* A SYNC is answered at once and does not advance time. */
    const struct can_frame s = plant_fake_sync(9);
    const size_t before = fake_a.n_frames;
    assert_int_equal(plant_runner_on_frame(&runner_a, &s, &run_err), PLANT_RUNNER_OK);
    assert_int_equal(fake_a.n_frames, before + 1);
    assert_int_equal(decode(&fake_a.frames[before]).pump_fb.sync_echo, 9);
    assert_int_equal(plant_runner_time_us(&runner_a), 40000);
    plant_runner_destroy(&runner_a);

    cfg.time.mode = PLANT_TIME_LOCKSTEP;
    plant_fake_start(&runner_a, &fake_a, &cfg, NULL, &run_err);
    assert_int_equal(plant_runner_poll(&runner_a, &run_err), PLANT_RUNNER_ERR_STATE);
    assert_string_equal(run_err.message, "plant_runner_poll is for started realtime/scaled runs");
    assert_int_equal(plant_runner_start(&runner_a, &run_err), PLANT_RUNNER_ERR_STATE);
    assert_string_equal(run_err.message, "plant_runner_start called twice");
    assert_int_equal(plant_runner_start(&runner_a, NULL), PLANT_RUNNER_ERR_STATE); /* no detail wanted */
    plant_runner_destroy(&runner_a);
}

static void test_duration(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    cfg.time.duration_s = 0.05;
    plant_fake_start(&runner_a, &fake_a, &cfg, NULL, &run_err);
    for (unsigned k = 0; k < 5; ++k) {
        assert_false(plant_runner_done(&runner_a));
        assert_int_equal(plant_runner_step(&runner_a, &run_err), PLANT_RUNNER_OK);
    }
    assert_true(plant_runner_done(&runner_a));
    plant_runner_destroy(&runner_a);
}

static void test_model_failure_stops(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    cfg.model.max_steps = 1;
    plant_fake_start(&runner_a, &fake_a, &cfg, NULL, &run_err);
    const size_t before = fake_a.n_frames;
    const size_t truths = fake_a.n_truth;
    assert_int_equal(fake_a.last_truth.model_status, TANK_MODEL_OK);
    const struct can_frame s = plant_fake_sync(0);
    assert_int_equal(plant_runner_on_frame(&runner_a, &s, &run_err), PLANT_RUNNER_ERR_MODEL);
    assert_int_equal(fake_a.n_frames, before + 1);
    const rig_msg_t e = decode(&fake_a.frames[before]);
    assert_int_equal(e.kind, RIG_MSG_EMCY);
    assert_int_equal(e.node, RIG_NODE_PUMP);
    assert_int_equal(e.emcy.code, RIG_EMCY_SOFTWARE);
    assert_int_equal(e.emcy.severity, RIG_SEVERITY_CRITICAL);
    assert_int_equal(e.emcy.info, TANK_MODEL_ERR_SOLVER);
    assert_int_equal(fake_a.n_truth, truths + 1);
    assert_int_equal(fake_a.last_truth.model_status, TANK_MODEL_ERR_SOLVER);
    assert_non_null(strstr(run_err.message, "plant model failed at t = 0.000000 s (advance)"));
    assert_non_null(strstr(run_err.message, "CV_TOO_MUCH_WORK"));
    assert_string_equal(run_err.file, "");
    assert_int_equal(run_err.sys_errno, 0);
    /* Stopped for good. */
    assert_int_equal(plant_runner_on_frame(&runner_a, &s, &run_err), PLANT_RUNNER_ERR_MODEL);
    assert_string_equal(run_err.message,
                        "plant_runner_on_frame: the runner has stopped after an earlier failure");
    assert_int_equal(plant_runner_step(&runner_a, &run_err), PLANT_RUNNER_ERR_MODEL);
    assert_string_equal(run_err.message,
                        "plant_runner_step: the runner has stopped after an earlier failure");
    plant_runner_destroy(&runner_a);
}

/* A bus that fails while the model's EMCY goes out must not hide the model failure (the reason to stop). */
static void test_model_failure_with_bus_gone(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    cfg.model.max_steps = 1;
    plant_fake_start(&runner_a, &fake_a, &cfg, NULL, &run_err);
    fake_a.result = PLANT_BUS_FAILED;
    assert_int_equal(plant_runner_step(&runner_a, &run_err), PLANT_RUNNER_ERR_MODEL);
    assert_int_equal(runner_a.model_status, TANK_MODEL_ERR_SOLVER);
    assert_non_null(strstr(run_err.message, "plant model failed at t = 0.000000 s (advance)"));
    assert_non_null(strstr(run_err.message, "CV_TOO_MUCH_WORK"));
    fake_a.result = PLANT_BUS_SENT;
    plant_runner_destroy(&runner_a);
}

/* A fault code the libraries refuse (only possible by bypassing the key table) stops the start with a
 * message instead of being ignored. */
static void test_refused_fault_codes_stop(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    cfg.pump.fault = 9;
    memset(&fake_a, 0, sizeof(fake_a));
    plant_runner_config_t rc = plant_fake_runner_config(&fake_a, &cfg, NULL);
    rc.telemetry.bus_stats = NULL;
    rc.clock = (tank_clock_t){0};
    assert_int_equal(plant_runner_init(&runner_a, &rc, &run_err), PLANT_RUNNER_OK);
    assert_int_equal(plant_runner_start(&runner_a, &run_err), PLANT_RUNNER_ERR_CONFIG);
    assert_string_equal(run_err.message, "pump: fault 9 refused: unknown pump fault or non-finite flow");
    assert_int_equal(plant_runner_step(&runner_a, &run_err), PLANT_RUNNER_ERR_CONFIG);
    plant_runner_destroy(&runner_a);
    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    cfg.level2.fault = 42;
    assert_int_equal(plant_runner_init(&runner_a, &rc, &run_err), PLANT_RUNNER_OK);
    assert_int_equal(plant_runner_start(&runner_a, &run_err), PLANT_RUNNER_ERR_CONFIG);
    assert_non_null(strstr(run_err.message, "level2: fault 42, magnitude 1 refused"));
    plant_runner_destroy(&runner_a);
}

static void test_bus_failure_and_drops(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    plant_fake_start(&runner_a, &fake_a, &cfg, NULL, &run_err);
    fake_a.result = PLANT_BUS_DROPPED;
    const struct can_frame s = plant_fake_sync(0);
    assert_int_equal(plant_runner_on_frame(&runner_a, &s, &run_err), PLANT_RUNNER_OK);
    /* LEVEL1, LEVEL2, PUMP_FB and the four PRE_OPERATIONAL heartbeats of the first step. */
    assert_int_equal(runner_a.stats.frames_dropped, 7);
    assert_int_equal(rig_tx_stats(&runner_a.tx, 0x120)->drops, 1);
    fake_a.result = PLANT_BUS_FAILED;
    assert_int_equal(plant_runner_on_frame(&runner_a, &s, &run_err), PLANT_RUNNER_ERR_BUS);
    assert_string_equal(run_err.message, "CAN bus failed while sending frame 0x110");
    plant_runner_destroy(&runner_a);
}

/* init refuses what the libraries refuse, with "what: problem" in the caller's record. */
/* What a run of the overfill test saw. */
typedef struct {
    double h1_max_cm, h2_max_cm;
    double spilled_cm3;
    bool switch_tripped_seen; /* a LEVEL_SWITCH frame said TRIPPED for tank 1 */
    bool interlock_seen;      /* a PUMP_FB frame said State INTERLOCK */
    uint64_t trip_us;         /* plant time of the first TRIPPED frame */
} overfill_t;

/* A controller that commands `flow` with enable on at every SYNC for `periods` periods (the fake's frame and
 * truth stores are emptied every period, the maxima kept). */
static void command_forever(plant_runner_t *r, plant_fake_t *f, rig_tx_state_t *tx, double flow,
                            unsigned periods, overfill_t *o)
{
    for (unsigned k = 0; k < periods; ++k) {
        f->n_frames = 0;
        f->n_truth = 0;
        const struct can_frame c = plant_fake_cmd(tx, flow, true);
        assert_int_equal(plant_runner_on_frame(r, &c, &run_err), PLANT_RUNNER_OK);
        const struct can_frame s = plant_fake_sync((uint8_t)k);
        assert_int_equal(plant_runner_on_frame(r, &s, &run_err), PLANT_RUNNER_OK);
        o->h1_max_cm = fmax(o->h1_max_cm, f->last_truth.h1_cm);
        o->h2_max_cm = fmax(o->h2_max_cm, f->last_truth.h2_cm);
        o->spilled_cm3 = f->last_truth.spilled1_cm3 + f->last_truth.spilled2_cm3;
        for (size_t i = 0; i < f->n_frames; ++i) {
            const rig_msg_t m = decode(&f->frames[i]);
            if (m.kind == RIG_MSG_LEVEL_SWITCH && m.level_switch.tank[0] == RIG_SWITCH_TRIPPED &&
                !o->switch_tripped_seen) {
                o->switch_tripped_seen = true;
                o->trip_us = plant_runner_time_us(r);
            }
            if (m.kind == RIG_MSG_PUMP_FB && m.pump_fb.status == RIG_PUMP_INTERLOCK) {
                o->interlock_seen = true;
            }
        }
    }
}

/* The independent protection: a controller commanding 300 cm^3/s forever (its level sensors may say
 * anything: the switch looks at the true level). Tank 1 trips its switch at 29.3 cm, the drive stops on the
 * hard-wired trip and PUMP_FB says INTERLOCK; the pump coasts down (pump.coast_down, 0.2 s) and H1 peaks at
 * about 29.65 cm, below the 30 cm rim; nothing spills. The drive stays off though the switch releases, until
 * one command of 0; then it follows again. With the switch stuck healthy the same controller overfills
 * tank 1, and so does a drive that stops only through its 1 s ramp (coast_down = model.tc). */
static void test_switch_stops_overfill(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    plant_fake_start(&runner_a, &fake_a, &cfg, NULL, &run_err);
    rig_tx_state_t tx;
    rig_tx_init(&tx);
    overfill_t o;
    memset(&o, 0, sizeof(o));
    command_forever(&runner_a, &fake_a, &tx, 300.0, 3000u, &o);
    print_message("300 cm^3/s forever: switch tripped at t = %.2f s, H1 max %.3f cm, H2 max %.3f cm\n",
                  (double)o.trip_us * 1e-6, o.h1_max_cm, o.h2_max_cm);
    assert_true(o.switch_tripped_seen);
    assert_true(o.interlock_seen);
    assert_true(o.h1_max_cm >= cfg.level_switch.trip1_cm && o.h1_max_cm < cfg.model.rim1_cm);
    assert_true(o.h2_max_cm < cfg.model.rim2_cm);
    assert_double_near(o.spilled_cm3, 0.0, 0.0);
    /* 30 s on: the level fell far below the release point (28 cm), the drive is still held off. */
    assert_true(fake_a.last_truth.h1_cm < 27.0);
    assert_double_near(fake_a.last_truth.q_cmd_cm3s, 0.0, 0.0);
    assert_true(pump_node_interlocked(&runner_a.pump));
    /* One command of 0, then the drive follows the controller again. */
    command_forever(&runner_a, &fake_a, &tx, 0.0, 1u, &o);
    command_forever(&runner_a, &fake_a, &tx, 120.0, 1u, &o);
    assert_false(pump_node_interlocked(&runner_a.pump));
    assert_double_near(fake_a.last_truth.q_cmd_cm3s, 120.0, 0.0);
    plant_runner_destroy(&runner_a);

    /* A trip that only removes the command (the drive ramps down with Tc = 1 s) comes too late. */
    cfg.pump.coast_down_s = cfg.model.tc_s;
    plant_fake_start(&runner_a, &fake_a, &cfg, NULL, &run_err);
    rig_tx_init(&tx);
    memset(&o, 0, sizeof(o));
    command_forever(&runner_a, &fake_a, &tx, 300.0, 1000u, &o);
    assert_true(o.interlock_seen);
    assert_true(o.spilled_cm3 > 0.0);
    plant_runner_destroy(&runner_a);
    cfg.pump.coast_down_s = 0.2;

    /* Without the protection (switch 1 stuck healthy) the same controller spills tank 1. */
    cfg.level_switch.fault1 = LEVEL_SWITCH_FAULT_STUCK_HEALTHY;
    plant_fake_start(&runner_a, &fake_a, &cfg, NULL, &run_err);
    rig_tx_init(&tx);
    memset(&o, 0, sizeof(o));
    command_forever(&runner_a, &fake_a, &tx, 300.0, 1000u, &o);
    assert_false(o.interlock_seen);
    assert_true(o.spilled_cm3 > 0.0);
    plant_runner_destroy(&runner_a);
}

/* Switch faults by events: a wire break reports FAULT (EMCY SENSOR, heartbeat fault flag) and opens the
 * drive's enable; a dead node sends no LEVEL_SWITCH and no heartbeat, and its trip output still works. */
static void test_switch_faults_by_events(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    tank_config_events_t events;
    tank_config_events_init(&events, event_storage, 16);
    tank_error_t err;
    assert_int_equal(tank_config_events_load_string(&events, plant_config_schema(), "ev",
                                                    "0.5 switch.fault2 wire_break\n"
                                                    "1.0 switch.fault2 none\n"
                                                    "1.0 switch.node_fault dead\n"
                                                    "1.0 switch.fault1 spurious_trip\n",
                                                    &err),
                     TANK_CONFIG_OK);
    plant_fake_start(&runner_a, &fake_a, &cfg, &events, &run_err);
    rig_tx_state_t tx;
    rig_tx_init(&tx);
    overfill_t o;
    memset(&o, 0, sizeof(o));
    command_forever(&runner_a, &fake_a, &tx, 50.0, 49u, &o);
    assert_false(pump_node_interlocked(&runner_a.pump));
    /* t = 0.5 s: the wire break. */
    command_forever(&runner_a, &fake_a, &tx, 50.0, 1u, &o);
    bool fault_frame = false, emcy = false, fb_interlock = false;
    for (size_t i = 0; i < fake_a.n_frames; ++i) {
        const rig_msg_t m = decode(&fake_a.frames[i]);
        fault_frame |= m.kind == RIG_MSG_LEVEL_SWITCH && m.level_switch.tank[1] == RIG_SWITCH_FAULT;
        emcy |= m.kind == RIG_MSG_EMCY && m.node == RIG_NODE_SWITCH && m.emcy.code == RIG_EMCY_SENSOR &&
                m.emcy.info == 2u;
        fb_interlock |= m.kind == RIG_MSG_PUMP_FB && m.pump_fb.status == RIG_PUMP_INTERLOCK;
    }
    assert_true(fault_frame);
    assert_true(emcy);
    assert_true(fb_interlock);
    assert_double_near(fake_a.last_truth.q_cmd_cm3s, 0.0, 0.0);
    /* t = 1.0 s: dead node, spurious trip of switch 1: nothing from the node for 1 s, the drive stays off. */
    command_forever(&runner_a, &fake_a, &tx, 50.0, 50u, &o);
    fake_a.n_frames = 0;
    size_t from_switch = 0;
    for (unsigned k = 0; k < 100; ++k) {
        const size_t before = fake_a.n_frames;
        const struct can_frame c = plant_fake_cmd(&tx, 50.0, true);
        assert_int_equal(plant_runner_on_frame(&runner_a, &c, &run_err), PLANT_RUNNER_OK);
        const struct can_frame s = plant_fake_sync((uint8_t)k);
        assert_int_equal(plant_runner_on_frame(&runner_a, &s, &run_err), PLANT_RUNNER_OK);
        for (size_t i = before; i < fake_a.n_frames; ++i) {
            const canid_t id = fake_a.frames[i].can_id;
            from_switch += id == 0x090 || id == 0x086 || id == 0x706;
        }
    }
    assert_int_equal(from_switch, 0);
    assert_true(pump_node_interlocked(&runner_a.pump));
    assert_double_near(fake_a.last_truth.q_cmd_cm3s, 0.0, 0.0);
    plant_runner_destroy(&runner_a);
}

static void test_init_errors_name_the_problem(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_REALTIME);
    plant_runner_config_t rc = {.config = &cfg};
    assert_int_equal(plant_runner_init(&runner_a, &rc, &run_err), PLANT_RUNNER_ERR_CONFIG);
    assert_string_equal(run_err.message, "bus: no send function");
    plant_runner_destroy(&runner_a);
    rc.bus = plant_fake_runner_config(&fake_a, &cfg, NULL).bus;
    assert_int_equal(plant_runner_init(&runner_a, &rc, &run_err), PLANT_RUNNER_ERR_CONFIG);
    assert_string_equal(run_err.message, "time.mode: realtime and scaled need a clock");
    plant_runner_destroy(&runner_a);
}

/* Runs n lockstep periods with a PUMP_CMD of flow (enabled) before each SYNC; returns the last status. */
static plant_runner_status_t commanded_run(plant_runner_t *r, unsigned n, double flow)
{
    rig_tx_state_t ctrl;
    rig_tx_init(&ctrl);
    plant_runner_status_t st = PLANT_RUNNER_OK;
    for (unsigned k = 0; k < n && st == PLANT_RUNNER_OK; ++k) {
        const struct can_frame c = plant_fake_cmd(&ctrl, flow, true);
        st = plant_runner_on_frame(r, &c, &run_err);
        if (st == PLANT_RUNNER_OK) {
            const struct can_frame s = plant_fake_sync((uint8_t)k);
            st = plant_runner_on_frame(r, &s, &run_err);
        }
    }
    return st;
}

/* run.die: the plant stops at its own instant, before that instant's frames and truth (defect 8). */
static void test_die_event_lands_at_its_instant(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    tank_config_events_t events;
    tank_config_events_init(&events, event_storage, 16);
    assert_int_equal(
        tank_config_events_load_string(&events, plant_config_schema(), "ev", "0.5 run.die true\n", &run_err),
        TANK_CONFIG_OK);
    plant_fake_start(&runner_a, &fake_a, &cfg, &events, &run_err);
    size_t frames_before = 0;
    plant_runner_status_t st = PLANT_RUNNER_OK;
    unsigned k = 0;
    for (; k < 100 && st == PLANT_RUNNER_OK; ++k) {
        frames_before = fake_a.n_frames;
        const struct can_frame s = plant_fake_sync((uint8_t)k);
        st = plant_runner_on_frame(&runner_a, &s, &run_err);
    }
    assert_int_equal(st, PLANT_RUNNER_DIED);
    assert_int_equal(k, 50);                          /* SYNC 49 advances to instant 50 = 0.5 s */
    assert_int_equal(fake_a.n_truth, 50);             /* instants 0 .. 49 */
    assert_int_equal(fake_a.n_frames, frames_before); /* not even PUMP_FB */
    assert_string_equal(run_err.message, "run.die at t = 0.500000 s");
    const struct can_frame s = plant_fake_sync(50);
    assert_int_equal(plant_runner_on_frame(&runner_a, &s, &run_err), PLANT_RUNNER_DIED);
    plant_runner_destroy(&runner_a);
}

/* bus.loss: about that fraction of the frames never reaches the bus, the same ones for the same seed. */
static void test_frame_loss_is_seeded(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    cfg.bus.loss = 0.1;
    plant_fake_start(&runner_a, &fake_a, &cfg, NULL, &run_err);
    plant_fake_start(&runner_b, &fake_b, &cfg, NULL, &run_err);
    for (unsigned k = 0; k < 500; ++k) {
        const struct can_frame s = plant_fake_sync((uint8_t)k);
        assert_int_equal(plant_runner_on_frame(&runner_a, &s, &run_err), PLANT_RUNNER_OK);
        assert_int_equal(plant_runner_on_frame(&runner_b, &s, &run_err), PLANT_RUNNER_OK);
    }
    const double lost = (double)runner_a.stats.frames_lost;
    const double all = lost + (double)runner_a.stats.frames_sent;
    assert_true(lost / all > 0.07 && lost / all < 0.13);
    assert_int_equal(fake_a.n_frames, fake_b.n_frames);
    assert_memory_equal(fake_a.frames, fake_b.frames, fake_a.n_frames * sizeof(struct can_frame));
    plant_runner_destroy(&runner_a);
    plant_runner_destroy(&runner_b);
}

/* A leak drains its tank faster than the outlet alone; a reversed pump drains tank 1 by the command. */
static void test_leak_and_reversed_pump(void **state)
{
    (void)state;
    plant_config_t cfg;
    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    plant_fake_start(&runner_b, &fake_b, &cfg, NULL, &run_err);
    assert_int_equal(commanded_run(&runner_b, 200, 95.64), PLANT_RUNNER_OK);
    const double h1_nominal = fake_b.last_truth.h1_cm;
    const double h2_nominal = fake_b.last_truth.h2_cm;
    plant_runner_destroy(&runner_b);

    cfg.leak.a2 = 5.0;
    plant_fake_start(&runner_a, &fake_a, &cfg, NULL, &run_err);
    assert_int_equal(commanded_run(&runner_a, 200, 95.64), PLANT_RUNNER_OK);
    assert_true(fake_a.last_truth.h2_cm < h2_nominal - 0.1);
    assert_double_near(fake_a.last_truth.a2, 14.3, 0.0); /* the outlet, not the leak */
    plant_runner_destroy(&runner_a);

    base_config(&cfg, PLANT_TIME_LOCKSTEP);
    cfg.pump.fault = PUMP_NODE_FAULT_REVERSED;
    cfg.model.qp_init_cm3s = 0.0;
    plant_fake_start(&runner_a, &fake_a, &cfg, NULL, &run_err);
    assert_int_equal(commanded_run(&runner_a, 200, 95.64), PLANT_RUNNER_OK);
    /* 2 s of -95.64 cm^3/s and no inflow: tank 1 falls by far more than the outlets alone drain it. */
    assert_true(fake_a.last_truth.h1_cm < h1_nominal - 5.0);
    assert_double_near(fake_a.last_truth.q_pump_cm3s, 0.0, 1e-9);
    plant_runner_destroy(&runner_a);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_init_errors_name_the_problem),
        cmocka_unit_test(test_lockstep_handshake),
        cmocka_unit_test(test_node_info_on_request),
        cmocka_unit_test(test_lockstep_determinism),
        cmocka_unit_test(test_no_allocation_after_start),
        cmocka_unit_test(test_events_at_exact_time),
        cmocka_unit_test(test_watchdog_and_invalid_commands),
        cmocka_unit_test(test_pump_faults_by_events),
        cmocka_unit_test(test_sensor_faults_on_the_wire),
        cmocka_unit_test(test_sensor_communication_faults),
        cmocka_unit_test(test_dropout_silences_node),
        cmocka_unit_test(test_realtime_pacing_with_fake_clock),
        cmocka_unit_test(test_realtime_first_sync_start_holds_the_initial_state),
        cmocka_unit_test(test_duration),
        cmocka_unit_test(test_model_failure_stops),
        cmocka_unit_test(test_model_failure_with_bus_gone),
        cmocka_unit_test(test_refused_fault_codes_stop),
        cmocka_unit_test(test_bus_failure_and_drops),
        cmocka_unit_test(test_die_event_lands_at_its_instant),
        cmocka_unit_test(test_frame_loss_is_seeded),
        cmocka_unit_test(test_leak_and_reversed_pump),
        cmocka_unit_test(test_switch_stops_overfill),
        cmocka_unit_test(test_switch_faults_by_events),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
