#include "plant_fake.h"

#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <string.h>

static plant_bus_result_t plant_fake_send(void *user, const struct can_frame *frame)
{
    plant_fake_t *f = user;
    if (f->result == PLANT_BUS_SENT) {
        assert_true(f->n_frames < PLANT_FAKE_MAX_FRAMES);
        f->frames[f->n_frames++] = *frame;
    }
    return f->result;
}

static void plant_fake_truth(void *user, const tankhil_plant_truth_t *msg)
{
    plant_fake_t *f = user;
    assert_true(f->n_truth < PLANT_FAKE_MAX_TRUTH);
    const int len = tankhil_plant_truth_t_encode(f->truth[f->n_truth], 0, PLANT_FAKE_TRUTH_BYTES, msg);
    assert_true(len > 0);
    f->truth_len[f->n_truth] = len;
    f->last_truth = *msg;
    ++f->n_truth;
}

static void plant_fake_stats(void *user, const tankhil_bus_stats_t *msg)
{
    plant_fake_t *f = user;
    assert_int_equal(msg->num_streams, PLANT_RUNNER_STATS_STREAMS);
    assert_string_equal(msg->node, "PLANT");
    assert_string_equal(msg->streams[1].name, "PUMP_CMD");
    ++f->n_stats;
}

static uint64_t plant_fake_now(void *user)
{
    return ((const plant_fake_t *)user)->now_us;
}

void plant_fake_config(plant_config_t *cfg, plant_time_mode_t mode)
{
    tank_error_t err;
    assert_int_equal(plant_config_defaults(cfg, &err), TANK_CONFIG_OK);
    cfg->time.mode = (int)mode;
    cfg->model.h1_init_cm = 13.6;
    cfg->model.h2_init_cm = 9.0;
    cfg->level1.noise_std_cm = 0.0;
    cfg->level2.noise_std_cm = 0.0;
}

plant_runner_config_t plant_fake_runner_config(plant_fake_t *f, const plant_config_t *cfg,
                                               tank_config_events_t *events)
{
    const plant_runner_config_t rc = {
        .config = cfg,
        .bus = {.send = plant_fake_send, .counters = NULL, .user = f},
        .telemetry = {.truth = plant_fake_truth, .bus_stats = plant_fake_stats, .user = f},
        .clock = {.now_us = plant_fake_now, .user = f},
        .events = events,
    };
    return rc;
}

void plant_fake_start(plant_runner_t *r, plant_fake_t *f, const plant_config_t *cfg,
                      tank_config_events_t *events, tank_error_t *err)
{
    memset(f, 0, sizeof(*f));
    const plant_runner_config_t rc = plant_fake_runner_config(f, cfg, events);
    if (plant_runner_init(r, &rc, err) != PLANT_RUNNER_OK) {
        fail_msg("plant_runner_init: %s", err->message);
    }
    if (plant_runner_start(r, err) != PLANT_RUNNER_OK) {
        fail_msg("plant_runner_start: %s", err->message);
    }
}

struct can_frame plant_fake_sync(uint8_t n)
{
    struct can_frame fr;
    memset(&fr, 0, sizeof(fr));
    fr.can_id = 0x080;
    fr.can_dlc = 1;
    fr.data[0] = n;
    return fr;
}

struct can_frame plant_fake_cmd(rig_tx_state_t *tx, double flow_cm3s, bool enable)
{
    rig_msg_t m;
    memset(&m, 0, sizeof(m));
    m.kind = RIG_MSG_PUMP_CMD;
    m.node = RIG_NODE_CONTROLLER;
    m.pump_cmd.flow_cm3s = flow_cm3s;
    m.pump_cmd.enable = enable;
    m.pump_cmd.mode = RIG_PUMP_MODE_AUTO;
    struct can_frame fr;
    assert_int_equal(rig_encode(&m, tx, &fr, NULL), RIG_OK);
    return fr;
}
