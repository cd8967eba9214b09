#include "plant_runner.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static const rig_node_t plant_runner_rig_node[PLANT_NODE_COUNT] = {RIG_NODE_PUMP, RIG_NODE_LEVEL1,
                                                                   RIG_NODE_LEVEL2, RIG_NODE_SWITCH};

_Static_assert((int)LEVEL_SWITCH_HEALTHY == (int)RIG_SWITCH_HEALTHY &&
                   (int)LEVEL_SWITCH_TRIPPED == (int)RIG_SWITCH_TRIPPED &&
                   (int)LEVEL_SWITCH_FAULT == (int)RIG_SWITCH_FAULT,
               "level_switch states are the DBC's SwitchState table");

/* Period of LEVEL_SWITCH (the DBC cycle); a change of what it says goes out at once as well. */
#define PLANT_RUNNER_SWITCH_PERIOD_US ((uint64_t)TANK_RIG_LEVEL_SWITCH_CYCLE_TIME_MS * 1000u)

/* The frames of TANK_BUS_STATS: the two streams received, then the twelve sent. */
static const canid_t plant_runner_stats_ids[PLANT_RUNNER_STATS_STREAMS] = {
    TANK_RIG_SYNC_FRAME_ID,
    TANK_RIG_PUMP_CMD_FRAME_ID,
    TANK_RIG_EMCY_PUMP_FRAME_ID,
    TANK_RIG_EMCY_LEVEL1_FRAME_ID,
    TANK_RIG_EMCY_LEVEL2_FRAME_ID,
    TANK_RIG_LEVEL1_FRAME_ID,
    TANK_RIG_LEVEL2_FRAME_ID,
    TANK_RIG_PUMP_FB_FRAME_ID,
    TANK_RIG_HEARTBEAT_PUMP_FRAME_ID,
    TANK_RIG_HEARTBEAT_LEVEL1_FRAME_ID,
    TANK_RIG_HEARTBEAT_LEVEL2_FRAME_ID,
    TANK_RIG_EMCY_SWITCH_FRAME_ID,
    TANK_RIG_LEVEL_SWITCH_FRAME_ID,
    TANK_RIG_HEARTBEAT_SWITCH_FRAME_ID,
};

static double plant_runner_clamp(double x, double lo, double hi)
{
    return fmin(fmax(x, lo), hi);
}

/* Uniform in [0, 1) from a splitmix64 sequence: enough for independent per-frame loss draws. */
static double plant_runner_loss_draw(uint64_t *x)
{
    uint64_t z = (*x += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return (double)(z >> 11) * 0x1.0p-53;
}

static plant_runner_status_t plant_runner_stop(plant_runner_t *self, plant_runner_status_t status)
{
    self->stopped = true;
    self->stop_status = status;
    return status;
}

static int plant_runner_frame_index(canid_t id)
{
    for (size_t i = 0; i < rig_frame_count(); ++i) {
        if (rig_frame_at(i)->id == id) {
            return (int)i;
        }
    }
    return -1;
}

/* Encodes and sends one message. counter/corrupt_crc carry a sensor's communication fault. */
static plant_runner_status_t plant_runner_send(plant_runner_t *self, const rig_msg_t *msg,
                                               level_sensor_counter_t counter, bool corrupt_crc,
                                               tank_error_t *err)
{
    const canid_t id = rig_can_id(msg->kind, msg->node);
    const int idx = plant_runner_frame_index(id);
    if (idx >= 0 && counter != LEVEL_SENSOR_COUNTER_NORMAL) {
        /* rig_encode sends the stream's next counter and advances it: stepping it first repeats or skips. */
        const unsigned modulo = E2E_COUNTER_MAX + 1u;
        const unsigned shift =
            counter == LEVEL_SENSOR_COUNTER_REPEAT ? modulo - 1u : LEVEL_SENSOR_COUNTER_JUMP - 1u;
        e2e_tx_t *e2e = &self->tx.e2e[idx];
        e2e->counter = (uint8_t)((e2e->counter + shift) % modulo);
    }
    struct can_frame frame;
    tank_error_t rig_err;
    const rig_status_t st = rig_encode(msg, &self->tx, &frame, &rig_err);
    if (st != RIG_OK) {
        tank_error_set(err, "cannot encode %s: %s", rig_node_name(msg->node), rig_err.message);
        return plant_runner_stop(self, PLANT_RUNNER_ERR_BUS);
    }
    if (corrupt_crc) {
        frame.data[0] ^= 0xA5u;
    }
    /* A frame lost on the wire: the sender's counter has advanced, the receivers see a gap. */
    if (self->cfg.bus.loss > 0.0 && plant_runner_loss_draw(&self->loss_rng) < self->cfg.bus.loss) {
        ++self->stats.frames_lost;
        return PLANT_RUNNER_OK;
    }
    switch (self->bus.send(self->bus.user, &frame)) {
    case PLANT_BUS_SENT:
        ++self->stats.frames_sent;
        return PLANT_RUNNER_OK;
    case PLANT_BUS_DROPPED:
        ++self->stats.frames_dropped;
        rig_tx_record_drop(&self->tx, frame.can_id);
        return PLANT_RUNNER_OK;
    case PLANT_BUS_FAILED:
        break;
    }
    tank_error_set(err, "CAN bus failed while sending frame 0x%03X", (unsigned)frame.can_id);
    return plant_runner_stop(self, PLANT_RUNNER_ERR_BUS);
}

/* Sends the frames the CiA 401 module queued, with bus.loss as for every frame. */
static plant_runner_status_t plant_runner_module_flush(plant_runner_t *self, tank_error_t *err)
{
    struct can_frame frame;
    while (cia401_node_pop(&self->module, &frame)) {
        if (self->cfg.bus.loss > 0.0 && plant_runner_loss_draw(&self->loss_rng) < self->cfg.bus.loss) {
            ++self->stats.frames_lost;
            continue;
        }
        switch (self->bus.send(self->bus.user, &frame)) {
        case PLANT_BUS_SENT:
            ++self->stats.frames_sent;
            continue;
        case PLANT_BUS_DROPPED:
            ++self->stats.frames_dropped;
            continue;
        case PLANT_BUS_FAILED:
            break;
        }
        tank_error_set(err, "CAN bus failed while sending frame 0x%03X", (unsigned)frame.can_id);
        return plant_runner_stop(self, PLANT_RUNNER_ERR_BUS);
    }
    return PLANT_RUNNER_OK;
}

/* One frame of the vendor's nodes, with bus.loss as for every frame. */
static plant_runner_status_t plant_runner_send_raw(plant_runner_t *self, const struct can_frame *frame,
                                                   tank_error_t *err)
{
    if (self->cfg.bus.loss > 0.0 && plant_runner_loss_draw(&self->loss_rng) < self->cfg.bus.loss) {
        ++self->stats.frames_lost;
        return PLANT_RUNNER_OK;
    }
    switch (self->bus.send(self->bus.user, frame)) {
    case PLANT_BUS_SENT:
        ++self->stats.frames_sent;
        return PLANT_RUNNER_OK;
    case PLANT_BUS_DROPPED:
        ++self->stats.frames_dropped;
        return PLANT_RUNNER_OK;
    case PLANT_BUS_FAILED:
        break;
    }
    tank_error_set(err, "CAN bus failed while sending frame 0x%03X", (unsigned)frame->can_id);
    return plant_runner_stop(self, PLANT_RUNNER_ERR_BUS);
}

/* The drive follows the module's analogue output (a reference signal: no frames, no watchdog of its own). */
static void plant_runner_module_drive(plant_runner_t *self)
{
    const double q = cia401_node_flow_cm3s(&self->module);
    (void)pump_node_command(&self->pump, self->t_us, q, q > 0.0, PUMP_NODE_MODE_AUTO);
}

/* Steps 3 and 4 of an instant in the cia401 profile (the header). */
static plant_runner_status_t plant_runner_module_instant(plant_runner_t *self, tank_error_t *err)
{
    const double levels[2] = {self->state.h1_cm, self->state.h2_cm};
    for (unsigned i = 0; i < 2u; ++i) {
        level_sensor_sample_t sample;
        level_sensor_step(&self->sensors[i], self->t_us, levels[i], &sample);
        if (level_sensor_fault(&self->sensors[i]) == LEVEL_SENSOR_FAULT_DROPOUT) {
            self->module_ma[i] = 0.0; /* a dead transmitter: nothing flows in its loop */
        } else if (sample.send) {
            self->module_ma[i] = sample.current_ma;
        }
    }
    uint8_t di = 0;
    for (unsigned i = 0; i < 2u; ++i) {
        if (level_switch_state(&self->level_switch, i) == LEVEL_SWITCH_HEALTHY) {
            di |= (uint8_t)(1u << i);
        }
    }
    cia401_node_set_inputs(&self->module, self->module_ma, di);
    cia401_node_tick(&self->module, self->t_us);
    plant_runner_module_drive(self);
    return plant_runner_module_flush(self, err);
}

size_t plant_runner_rx_ids(const plant_config_t *cfg, canid_t *ids, size_t cap)
{
    vendor_map_t map;
    if (cfg->rig.profile == PLANT_PROFILE_VENDOR && plant_config_vendor(cfg, &map, NULL) == VENDOR_MAP_OK) {
        const canid_t vendor[] = {TANK_RIG_SYNC_FRAME_ID, (canid_t)map.sig[VENDOR_MAP_FLOW_CMD].can_id};
        for (size_t i = 0; i < 2u && i < cap; i++) {
            ids[i] = vendor[i];
        }
        return 2u;
    }
    if (cfg->rig.profile == PLANT_PROFILE_CIA401) {
        return cia401_node_rx_ids((uint8_t)cfg->cia401.node_id, (uint8_t)RIG_NODE_CONTROLLER, ids, cap);
    }
    const canid_t native[] = {TANK_RIG_SYNC_FRAME_ID, TANK_RIG_PUMP_CMD_FRAME_ID,
                              TANK_RIG_NODE_INFO_CONTROLLER_FRAME_ID};
    const size_t n = sizeof native / sizeof native[0];
    for (size_t i = 0; i < n && i < cap; i++) {
        ids[i] = native[i];
    }
    return n;
}

static plant_runner_status_t plant_runner_send_emcy(plant_runner_t *self, unsigned node, uint16_t code,
                                                    rig_severity_t severity, uint32_t info, tank_error_t *err)
{
    rig_msg_t msg;
    memset(&msg, 0, sizeof(msg));
    msg.kind = RIG_MSG_EMCY;
    msg.node = plant_runner_rig_node[node];
    msg.emcy.code = code;
    msg.emcy.severity = severity;
    msg.emcy.info = info & RIG_EMCY_INFO_MAX;
    return plant_runner_send(self, &msg, LEVEL_SENSOR_COUNTER_NORMAL, false, err);
}

static bool plant_runner_sensor_silent(const plant_runner_t *self, unsigned sensor)
{
    return level_sensor_fault(&self->sensors[sensor]) == LEVEL_SENSOR_FAULT_DROPOUT;
}

static bool plant_runner_node_silent(const plant_runner_t *self, unsigned node)
{
    if (node == PLANT_NODE_SWITCH) {
        return level_switch_dead(&self->level_switch);
    }
    return node != PLANT_NODE_PUMP && plant_runner_sensor_silent(self, node - 1u);
}

/* The fault a node's self-diagnosis announces now: EMCY code (0 none) and info. */
static uint16_t plant_runner_node_fault(const plant_runner_t *self, unsigned node, uint32_t *info)
{
    *info = 0;
    if (node == PLANT_NODE_PUMP) {
        if (self->pump.tripped) {
            *info = TANK_RIG_PUMP_CMD_FRAME_ID; /* the command stream that timed out */
            return RIG_EMCY_COMMAND_TIMEOUT;
        }
        if (self->cfg.pump.fault_reported && self->pump.fault != PUMP_NODE_FAULT_NONE) {
            *info = (uint32_t)self->pump.fault;
            return RIG_EMCY_HARDWARE;
        }
        return RIG_EMCY_NO_ERROR;
    }
    if (node == PLANT_NODE_SWITCH) {
        /* Line monitoring finds a broken wire; a stuck or spurious switch looks healthy to the node. */
        for (unsigned i = 0; i < 2u; ++i) {
            if (level_switch_state(&self->level_switch, i) == LEVEL_SWITCH_FAULT) {
                *info |= 1u << i; /* bit 0: tank 1, bit 1: tank 2 */
            }
        }
        return *info != 0 ? RIG_EMCY_SENSOR : RIG_EMCY_NO_ERROR;
    }
    const plant_sensor_keys_t *keys = plant_config_sensor_keys(&self->cfg, node - 1u);
    const level_sensor_fault_t fault = level_sensor_fault(&self->sensors[node - 1u]);
    if (keys->fault_reported && level_sensor_reported(fault)) {
        *info = (uint32_t)fault;
        return RIG_EMCY_SENSOR;
    }
    return RIG_EMCY_NO_ERROR;
}

static plant_runner_status_t plant_runner_plant_failed(plant_runner_t *self, tank_model_status_t st,
                                                       const char *status_text, const char *what,
                                                       const tank_error_t *model_err, tank_error_t *err)
{
    self->model_status = st;
    /* Tell the bus before stopping. The model's failure is what stops the plant, so a bus error now is
     * not reported: the message below is written after the send, which would overwrite it. */
    (void)plant_runner_send_emcy(self, PLANT_NODE_PUMP, RIG_EMCY_SOFTWARE, RIG_SEVERITY_CRITICAL,
                                 (uint32_t)st, err);
    tank_error_set(err, "plant model failed at t = %.6f s (%s): %s: %s", (double)self->t_us * 1e-6, what,
                   status_text, model_err->message);
    if (self->telemetry.truth != NULL) {
        tankhil_plant_truth_t truth;
        plant_runner_truth(self, &truth);
        self->telemetry.truth(self->telemetry.user, &truth);
    }
    return plant_runner_stop(self, PLANT_RUNNER_ERR_MODEL);
}

static plant_runner_status_t plant_runner_model_failed(plant_runner_t *self, tank_model_status_t st,
                                                       const char *what, const tank_error_t *model_err,
                                                       tank_error_t *err)
{
    return plant_runner_plant_failed(self, st, tank_model_strerror(st), what, model_err, err);
}

/* model.kind = fmu: the state the nodes see, from the FMU's outputs: the levels, and the pump flow when the
 * FMU has that output (else the command in force). The builtin model's flows, volumes and flags have no
 * counterpart in an arbitrary FMU and stay 0. */
static void plant_runner_fmu_state(plant_runner_t *self, double qc_cm3s)
{
    fmu_host_outputs_t o;
    fmu_host_outputs(self->fmu, &o);
    memset(&self->state, 0, sizeof(self->state));
    self->state.t_s = o.t_s;
    self->state.h1_cm = o.h1_cm;
    self->state.h2_cm = o.h2_cm;
    self->state.qc_cm3s = qc_cm3s;
    self->state.qp_cm3s = o.has_qp ? o.qp_cm3s : qc_cm3s;
    self->state.last_event_t_s = -1.0;
}

/* One period of the FMU plant. A failed step stops the runner as a CVODE failure does (EMCY, the last truth,
 * ERR_MODEL): the nodes go silent and the controller's timeouts take it to SAFE. */
static plant_runner_status_t plant_runner_advance_fmu(plant_runner_t *self, double qc, double qd1, double qd2,
                                                      tank_error_t *err)
{
    tank_error_t fmu_err;
    fmu_host_status_t st = fmu_host_set_inputs(self->fmu, qc, qd1, qd2, &fmu_err);
    if (st == FMU_HOST_OK) {
        st = fmu_host_step(self->fmu, (double)self->timebase.period_us * 1e-6, &fmu_err);
    }
    plant_runner_fmu_state(self, qc);
    if (st != FMU_HOST_OK) {
        return plant_runner_plant_failed(self, TANK_MODEL_ERR_SOLVER, fmu_host_strerror(st), "FMU step",
                                         &fmu_err, err);
    }
    self->t_us = tank_timebase_advance(&self->timebase);
    return PLANT_RUNNER_OK;
}

/* Brings the libraries in line with the run-time keys of cfg after events changed them. */
static plant_runner_status_t plant_runner_sync_runtime(plant_runner_t *self, tank_error_t *err)
{
    /* A leak is a second hole beside the outlet: the coefficients add (a + 0 is a, bit for bit). */
    const double a[3] = {self->cfg.model.a1 + self->cfg.leak.a1, self->cfg.model.a2 + self->cfg.leak.a2,
                         self->cfg.model.a3};
    if (self->fmu == NULL && memcmp(a, self->model_a, sizeof(a)) != 0) {
        tank_error_t model_err;
        const tank_model_status_t st =
            tank_model_set_coefficients(&self->model, a[0], a[1], a[2], &model_err);
        if (st != TANK_MODEL_OK) {
            return plant_runner_model_failed(self, st, "new outlet coefficients", &model_err, err);
        }
        memcpy(self->model_a, a, sizeof(a));
    }
    /* The values come validated from the key table; a refusal here is a bug between table and library. */
    for (unsigned i = 0; i < 2u; ++i) {
        const plant_sensor_keys_t *keys = plant_config_sensor_keys(&self->cfg, i);
        level_sensor_status_t lst =
            level_sensor_set_fault_magnitude(&self->sensors[i], keys->fault_magnitude);
        if (lst == LEVEL_SENSOR_OK) {
            lst = level_sensor_set_fault(&self->sensors[i], (level_sensor_fault_t)keys->fault, self->t_us);
        }
        if (lst != LEVEL_SENSOR_OK) {
            tank_error_set(err, "level%u: fault %d, magnitude %g refused: %s", i + 1u, keys->fault,
                           keys->fault_magnitude, level_sensor_strerror(lst));
            return plant_runner_stop(self, PLANT_RUNNER_ERR_CONFIG);
        }
    }
    const int switch_faults[2] = {self->cfg.level_switch.fault1, self->cfg.level_switch.fault2};
    for (unsigned i = 0; i < 2u; ++i) {
        const level_switch_status_t sst =
            level_switch_set_fault(&self->level_switch, i, (level_switch_fault_t)switch_faults[i]);
        if (sst != LEVEL_SWITCH_OK) {
            tank_error_set(err, "switch%u: fault %d refused: %s", i + 1u, switch_faults[i],
                           level_switch_strerror(sst));
            return plant_runner_stop(self, PLANT_RUNNER_ERR_CONFIG);
        }
    }
    level_switch_set_dead(&self->level_switch, self->cfg.level_switch.node_fault == PLANT_SWITCH_NODE_DEAD);
    pump_node_status_t pst = pump_node_set_fault_magnitude(&self->pump, self->cfg.pump.fault_magnitude_cm3s);
    if (pst == PUMP_NODE_OK) {
        pst = pump_node_set_fault(&self->pump, (pump_node_fault_t)self->cfg.pump.fault, self->state.qp_cm3s);
    }
    if (pst != PUMP_NODE_OK) {
        tank_error_set(err, "pump: fault %d refused: %s", self->cfg.pump.fault, pump_node_strerror(pst));
        return plant_runner_stop(self, PLANT_RUNNER_ERR_CONFIG);
    }
    return PLANT_RUNNER_OK;
}

static void plant_runner_fill_stream(tankhil_bus_stream_t *out, const rig_stream_stats_t *s, bool rx)
{
    out->rx = rx;
    if (s == NULL) {
        return;
    }
    out->frames = (int64_t)s->frames;
    out->bytes = (int64_t)s->bytes;
    out->drops = (int64_t)s->drops;
    out->e2e_ok = (int64_t)(s->e2e[E2E_OK] + s->e2e[E2E_INITIAL]);
    out->e2e_repeated = (int64_t)s->e2e[E2E_REPEATED];
    out->e2e_wrong_sequence = (int64_t)s->e2e[E2E_WRONG_SEQUENCE];
    out->e2e_lost_frames = (int64_t)s->lost_frames;
    out->e2e_crc_error = (int64_t)s->e2e[E2E_CRC_ERROR];
    out->e2e_timeout = (int64_t)s->e2e[E2E_TIMEOUT];
    out->decode_errors = (int64_t)s->decode_errors;
}

static void plant_runner_publish_stats(plant_runner_t *self)
{
    if (self->telemetry.bus_stats == NULL) {
        return;
    }
    plant_bus_counters_t counters;
    memset(&counters, 0, sizeof(counters));
    if (self->bus.counters != NULL) {
        self->bus.counters(self->bus.user, &counters);
    }
    for (unsigned i = 0; i < PLANT_RUNNER_STATS_STREAMS; ++i) {
        const bool rx = i < 2u;
        const canid_t id = plant_runner_stats_ids[i];
        plant_runner_fill_stream(&self->stream_msgs[i],
                                 rx ? rig_rx_stats(&self->rx, id) : rig_tx_stats(&self->tx, id), rx);
    }
    tankhil_bus_stats_t msg;
    memset(&msg, 0, sizeof(msg));
    msg.utime = (int64_t)self->t_us;
    msg.node = self->node_name;
    msg.iface = self->cfg.can.iface;
    msg.error_frames = (int64_t)counters.error_frames;
    msg.bus_off = (int64_t)counters.bus_off;
    msg.error_passive = (int64_t)counters.error_passive;
    msg.rx_overflow = (int64_t)counters.rx_overflow;
    msg.num_streams = (int32_t)PLANT_RUNNER_STATS_STREAMS;
    msg.streams = self->stream_msgs;
    self->telemetry.bus_stats(self->telemetry.user, &msg);
}

/* NODE_INFO of a node after its boot-up heartbeat: the protocol it was built from (nodes.foreign_info: one
 * built from another DBC, for the handshake's tests). */
static plant_runner_status_t plant_runner_node_info(plant_runner_t *self, unsigned node, tank_error_t *err)
{
    rig_msg_t msg = rig_node_info_ours(plant_runner_rig_node[node]);
    if (self->cfg.nodes.foreign_info == (int)node + 1) {
        msg.node_info.protocol_major = (uint8_t)(msg.node_info.protocol_major + 1u);
        msg.node_info.layout_hash = ~msg.node_info.layout_hash;
    }
    return plant_runner_send(self, &msg, LEVEL_SENSOR_COUNTER_NORMAL, false, err);
}

/* The controller's NODE_INFO (sent at its start, or by hil commission) asks every node for its own: a
 * controller started after the nodes booted would not see them otherwise. Silent nodes stay silent. */
static plant_runner_status_t plant_runner_node_info_all(plant_runner_t *self, tank_error_t *err)
{
    for (unsigned node = 0; node < PLANT_NODE_COUNT; ++node) {
        if (plant_runner_node_silent(self, node)) {
            continue;
        }
        const plant_runner_status_t st = plant_runner_node_info(self, node, err);
        if (st != PLANT_RUNNER_OK) {
            return st;
        }
    }
    return PLANT_RUNNER_OK;
}

/* EMCY for every node whose announced fault changed, then the heartbeats due (NODE_INFO after a boot-up
 * heartbeat). */
static plant_runner_status_t plant_runner_nodes(plant_runner_t *self, tank_error_t *err)
{
    for (unsigned node = 0; node < PLANT_NODE_COUNT; ++node) {
        if (self->vendor && node != PLANT_NODE_SWITCH) {
            continue; /* the vendor's nodes have no NMT and no EMCY */
        }
        const bool silent = plant_runner_node_silent(self, node);
        uint32_t info = 0;
        const uint16_t code = plant_runner_node_fault(self, node, &info);
        if (!silent && code != self->fault_code[node]) {
            const plant_runner_status_t st = plant_runner_send_emcy(
                self, node, code, code == 0 ? RIG_SEVERITY_INFO : RIG_SEVERITY_ERROR, info, err);
            if (st != PLANT_RUNNER_OK) {
                return st;
            }
            self->fault_code[node] = code;
            self->fault_announced[node] = code != 0;
        }
        plant_nmt_state_t state;
        if (plant_nmt_heartbeat_due(&self->nmt[node], self->t_us, silent, &state)) {
            rig_msg_t msg;
            memset(&msg, 0, sizeof(msg));
            msg.kind = RIG_MSG_HEARTBEAT;
            msg.node = plant_runner_rig_node[node];
            msg.heartbeat.state = (rig_nmt_state_t)state;
            msg.heartbeat.fault = self->fault_announced[node];
            plant_runner_status_t st = plant_runner_send(self, &msg, LEVEL_SENSOR_COUNTER_NORMAL, false, err);
            if (st == PLANT_RUNNER_OK && state == PLANT_NMT_BOOT) {
                st = plant_runner_node_info(self, node, err);
            }
            if (st != PLANT_RUNNER_OK) {
                return st;
            }
        }
    }
    return PLANT_RUNNER_OK;
}

/* Step 4's levels in the vendor profile: each sample in the vendor's message, the announced fault as its
 * status. */
static plant_runner_status_t plant_runner_vendor_sensors(plant_runner_t *self, tank_error_t *err)
{
    const double levels[2] = {self->state.h1_cm, self->state.h2_cm};
    bool sampled[2] = {false, false};
    double reading[2] = {0.0, 0.0};
    bool fault[2] = {false, false};
    for (unsigned i = 0; i < 2u; ++i) {
        level_sensor_sample_t sample;
        level_sensor_step(&self->sensors[i], self->t_us, levels[i], &sample);
        sampled[i] = sample.send && !plant_runner_sensor_silent(self, i);
        reading[i] = sample.level_cm;
        uint32_t info = 0;
        fault[i] = plant_runner_node_fault(self, PLANT_NODE_LEVEL1 + i, &info) != RIG_EMCY_NO_ERROR;
    }
    struct can_frame frames[VENDOR_NODE_LEVEL_FRAMES];
    const size_t n = vendor_node_levels(&self->vnode, sampled, reading, fault, frames);
    for (size_t k = 0; k < n; ++k) {
        const plant_runner_status_t st = plant_runner_send_raw(self, &frames[k], err);
        if (st != PLANT_RUNNER_OK) {
            return st;
        }
    }
    return PLANT_RUNNER_OK;
}

static plant_runner_status_t plant_runner_sensors(plant_runner_t *self, tank_error_t *err)
{
    if (self->vendor) {
        return plant_runner_vendor_sensors(self, err);
    }
    const double levels[2] = {self->state.h1_cm, self->state.h2_cm};
    for (unsigned i = 0; i < 2u; ++i) {
        level_sensor_sample_t sample;
        level_sensor_step(&self->sensors[i], self->t_us, levels[i], &sample);
        if (!sample.send) {
            continue;
        }
        rig_msg_t msg;
        memset(&msg, 0, sizeof(msg));
        msg.kind = RIG_MSG_LEVEL;
        msg.node = plant_runner_rig_node[PLANT_NODE_LEVEL1 + i];
        msg.level.level_cm = plant_runner_clamp(sample.level_cm, 0.0, RIG_LEVEL_MAX_CM);
        uint8_t status = 0;
        status |= sample.under_range ? RIG_LEVEL_UNDER_RANGE : 0u;
        status |= sample.over_range ? RIG_LEVEL_OVER_RANGE : 0u;
        status |= self->fault_code[PLANT_NODE_LEVEL1 + i] != 0 ? RIG_LEVEL_SENSOR_FAULT : 0u;
        if (plant_nmt_state(&self->nmt[PLANT_NODE_LEVEL1 + i], self->t_us) != PLANT_NMT_OPERATIONAL) {
            status |= RIG_LEVEL_NOT_READY;
        }
        msg.level.status = status;
        const plant_runner_status_t st =
            plant_runner_send(self, &msg, sample.counter, sample.corrupt_crc, err);
        if (st != PLANT_RUNNER_OK) {
            return st;
        }
    }
    return PLANT_RUNNER_OK;
}

/* LEVEL_SWITCH on its 20 ms grid, and at once when what it says changed (a trip must not wait). */
static plant_runner_status_t plant_runner_switch_frame(plant_runner_t *self, tank_error_t *err)
{
    if (level_switch_dead(&self->level_switch)) {
        return PLANT_RUNNER_OK;
    }
    rig_msg_t msg;
    memset(&msg, 0, sizeof(msg));
    msg.kind = RIG_MSG_LEVEL_SWITCH;
    msg.node = RIG_NODE_SWITCH;
    for (unsigned i = 0; i < 2u; ++i) {
        msg.level_switch.tank[i] = (rig_switch_state_t)level_switch_state(&self->level_switch, i);
    }
    msg.level_switch.not_ready =
        plant_nmt_state(&self->nmt[PLANT_NODE_SWITCH], self->t_us) != PLANT_NMT_OPERATIONAL;
    const bool due = self->t_us >= self->next_switch_us;
    const bool changed = !self->switch_sent || msg.level_switch.tank[0] != self->switch_last.tank[0] ||
                         msg.level_switch.tank[1] != self->switch_last.tank[1] ||
                         msg.level_switch.not_ready != self->switch_last.not_ready;
    /* Stay on the grid whatever the plant period: skip the slots a long period stepped over. */
    while (self->next_switch_us <= self->t_us) {
        self->next_switch_us += PLANT_RUNNER_SWITCH_PERIOD_US;
    }
    if (!due && !changed) {
        return PLANT_RUNNER_OK;
    }
    self->switch_sent = true;
    self->switch_last = msg.level_switch;
    return plant_runner_send(self, &msg, LEVEL_SENSOR_COUNTER_NORMAL, false, err);
}

/* Step 5 of an instant: the truth, and the bus statistics when due. */
static void plant_runner_publish(plant_runner_t *self)
{
    if (self->telemetry.truth != NULL) {
        tankhil_plant_truth_t truth;
        plant_runner_truth(self, &truth);
        self->telemetry.truth(self->telemetry.user, &truth);
    }
    if (self->t_us >= self->next_stats_us) {
        plant_runner_publish_stats(self);
        self->next_stats_us += (uint64_t)llround(self->cfg.lcm.stats_period_s * 1e6);
    }
}

/* Everything that happens at the current instant t_us (see the header). */
static plant_runner_status_t plant_runner_instant(plant_runner_t *self, tank_error_t *err)
{
    if (self->events != NULL) {
        bool any = false;
        const tank_config_event_t *ev;
        while ((ev = tank_config_events_due(self->events, self->t_us)) != NULL) {
            tank_config_event_apply(ev, &self->cfg);
            ++self->stats.events_applied;
            any = true;
        }
        if (self->cfg.run.die) {
            /* As SIGKILL: nothing more goes out, not even this instant's frames or truth. */
            tank_error_set(err, "run.die at t = %.6f s", (double)self->t_us * 1e-6);
            return plant_runner_stop(self, PLANT_RUNNER_DIED);
        }
        if (any) {
            const plant_runner_status_t st = plant_runner_sync_runtime(self, err);
            if (st != PLANT_RUNNER_OK) {
                return st;
            }
        }
    }
    /* The switches see the true levels; their trip output is wired to the drive's enable, not sent on CAN. */
    const double levels[2] = {self->state.h1_cm, self->state.h2_cm};
    level_switch_step(&self->level_switch, self->t_us, levels);
    pump_node_set_interlock(&self->pump, level_switch_trip_output(&self->level_switch));
    /* The trip and its clearing reach the bus through the announced fault state (EMCY, heartbeat, PUMP_FB).
     */
    (void)pump_node_update(&self->pump, self->t_us);
    /* Timeout supervision only feeds the E2E statistics; the drive has its own watchdog. */
    (void)rig_rx_poll_timeouts(&self->rx, self->t_us, NULL, 0);
    plant_runner_status_t st = PLANT_RUNNER_OK;
    if (self->cia401) {
        st = plant_runner_module_instant(self, err);
        if (st != PLANT_RUNNER_OK) {
            return st;
        }
        plant_runner_publish(self);
        return PLANT_RUNNER_OK;
    }
    st = plant_runner_nodes(self, err);
    if (st != PLANT_RUNNER_OK) {
        return st;
    }
    st = plant_runner_sensors(self, err);
    if (st != PLANT_RUNNER_OK) {
        return st;
    }
    st = plant_runner_switch_frame(self, err);
    if (st != PLANT_RUNNER_OK) {
        return st;
    }
    plant_runner_publish(self);
    return PLANT_RUNNER_OK;
}

/* a != b without == on doubles (-Wfloat-equal): an exact change test is what is meant, so only a value
 * that really differs (or a NaN) counts, exactly as != would. */
static bool plant_runner_changed(double a, double b)
{
    return islessgreater(a, b) || isunordered(a, b);
}

static plant_runner_status_t plant_runner_advance(plant_runner_t *self, tank_error_t *err)
{
    tank_error_t model_err;
    const double qc = pump_node_qc(&self->pump);
    double qd1 = self->cfg.disturbance.qd1_cm3s;
    const double qd2 = self->cfg.disturbance.qd2_cm3s;
    const double reverse = pump_node_reverse_cm3s(&self->pump);
    if (reverse > 0.0) {
        qd1 -= reverse;
    }
    if (self->fmu != NULL) {
        return plant_runner_advance_fmu(self, qc, qd1, qd2, err);
    }
    /* The hard-wired trip cuts the drive's enable: the pump coasts down instead of following its ramp. */
    const double tc_s = pump_node_interlocked(&self->pump)
                            ? fmin(self->cfg.pump.coast_down_s, self->cfg.model.tc_s)
                            : self->cfg.model.tc_s;
    if (plant_runner_changed(tc_s, self->model_tc_s)) {
        const tank_model_status_t st = tank_model_set_pump_tc(&self->model, tc_s, &model_err);
        if (st != TANK_MODEL_OK) {
            return plant_runner_model_failed(self, st, "pump coast-down", &model_err, err);
        }
        self->model_tc_s = tc_s;
    }
    if (plant_runner_changed(qc, self->model_qc) || plant_runner_changed(qd1, self->model_qd1) ||
        plant_runner_changed(qd2, self->model_qd2)) {
        const tank_model_status_t st = tank_model_set_inputs(&self->model, qc, qd1, qd2, &model_err);
        if (st != TANK_MODEL_OK) {
            return plant_runner_model_failed(self, st, "new inputs", &model_err, err);
        }
        self->model_qc = qc;
        self->model_qd1 = qd1;
        self->model_qd2 = qd2;
    }
    tank_model_status_t st =
        tank_model_advance(&self->model, (double)self->timebase.period_us * 1e-6, &model_err);
    if (st == TANK_MODEL_OK) {
        st = tank_model_state(&self->model, &self->state);
        if (st != TANK_MODEL_OK) {
            tank_error_set(&model_err, "state: %s", tank_model_strerror(st));
        }
    }
    if (st != TANK_MODEL_OK) {
        (void)tank_model_state(&self->model, &self->state);
        return plant_runner_model_failed(self, st, "advance", &model_err, err);
    }
    self->t_us = tank_timebase_advance(&self->timebase);
    return PLANT_RUNNER_OK;
}

/* A call on a runner that a model, bus or configuration failure stopped: the same status again. */
static plant_runner_status_t plant_runner_stopped(const plant_runner_t *self, const char *call,
                                                  tank_error_t *err)
{
    tank_error_set(err, "%s: the runner has stopped after an earlier failure", call);
    return self->stop_status;
}

plant_runner_status_t plant_runner_step(plant_runner_t *self, tank_error_t *err)
{
    if (self->stopped) {
        return plant_runner_stopped(self, "plant_runner_step", err);
    }
    if (!self->started) {
        tank_error_set(err, "plant_runner_step before plant_runner_start");
        return PLANT_RUNNER_ERR_STATE;
    }
    const plant_runner_status_t st = plant_runner_advance(self, err);
    if (st != PLANT_RUNNER_OK) {
        return st;
    }
    return plant_runner_instant(self, err);
}

static plant_runner_status_t plant_runner_config_error(tank_error_t *err, const char *what, const char *msg)
{
    tank_error_set(err, "%s: %s", what, msg);
    return PLANT_RUNNER_ERR_CONFIG;
}

plant_runner_status_t plant_runner_init(plant_runner_t *self, const plant_runner_config_t *cfg,
                                        tank_error_t *err)
{
    memset(self, 0, sizeof(*self));
    self->cfg = *cfg->config;
    self->bus = cfg->bus;
    self->telemetry = cfg->telemetry;
    self->clock = cfg->clock;
    self->events = cfg->events;
    snprintf(self->node_name, sizeof(self->node_name), "PLANT");
    self->loss_rng = (uint64_t)self->cfg.run.seed ^ 0xD1B54A32D192ED03ull;
    if (self->bus.send == NULL) {
        return plant_runner_config_error(err, "bus", "no send function");
    }
    if (self->cfg.time.mode != PLANT_TIME_LOCKSTEP && self->clock.now_us == NULL) {
        return plant_runner_config_error(err, "time.mode", "realtime and scaled need a clock");
    }
    tank_error_t cerr;
    if (plant_config_check(&self->cfg, &cerr) != TANK_CONFIG_OK) {
        return plant_runner_config_error(err, "configuration", cerr.message);
    }
    const tank_timebase_status_t tst =
        tank_timebase_init(&self->timebase, (tank_timebase_mode_t)self->cfg.time.mode,
                           plant_config_period_us(&self->cfg), self->cfg.time.scale, self->clock);
    if (tst != TANK_TIMEBASE_OK) {
        return plant_runner_config_error(err, "time", tank_timebase_strerror(tst));
    }
    tank_model_config_t model_cfg;
    plant_config_model(&self->cfg, &model_cfg);
    tank_error_t model_err;
    if (self->cfg.model.kind == PLANT_MODEL_FMU) {
        fmu_host_config_t fcfg;
        plant_config_fmu(&self->cfg, &fcfg);
        if (fmu_host_open(&self->fmu, &fcfg, &model_err) != FMU_HOST_OK) {
            return plant_runner_config_error(err, "model.fmu", model_err.message);
        }
        plant_runner_fmu_state(self, model_cfg.qp_init_cm3s);
    } else {
        if (tank_model_init(&self->model, &model_cfg, &model_err) != TANK_MODEL_OK) {
            return plant_runner_config_error(err, "model", model_err.message);
        }
        const tank_model_status_t mst = tank_model_state(&self->model, &self->state);
        if (mst != TANK_MODEL_OK) {
            return plant_runner_config_error(err, "model", tank_model_strerror(mst));
        }
    }
    self->model_qc = model_cfg.qp_init_cm3s;
    self->model_tc_s = model_cfg.tc_s;
    self->model_a[0] = model_cfg.a1;
    self->model_a[1] = model_cfg.a2;
    self->model_a[2] = model_cfg.a3;
    for (unsigned i = 0; i < 2u; ++i) {
        level_sensor_config_t scfg;
        plant_config_sensor(&self->cfg, i, &scfg);
        const level_sensor_status_t st = level_sensor_init(&self->sensors[i], &scfg);
        if (st != LEVEL_SENSOR_OK) {
            return plant_runner_config_error(err, i == 0 ? "level1" : "level2", level_sensor_strerror(st));
        }
    }
    level_switch_config_t swcfg;
    plant_config_level_switch(&self->cfg, &swcfg);
    const level_switch_status_t swst = level_switch_init(&self->level_switch, &swcfg);
    if (swst != LEVEL_SWITCH_OK) {
        return plant_runner_config_error(err, "switch", level_switch_strerror(swst));
    }
    pump_node_config_t pcfg;
    plant_config_pump(&self->cfg, &pcfg);
    const pump_node_status_t pst = pump_node_init(&self->pump, &pcfg);
    if (pst != PUMP_NODE_OK) {
        return plant_runner_config_error(err, "pump", pump_node_strerror(pst));
    }
    plant_nmt_config_t ncfg;
    plant_config_nmt(&self->cfg, &ncfg);
    for (unsigned i = 0; i < PLANT_NODE_COUNT; ++i) {
        const plant_nmt_status_t nst = plant_nmt_init(&self->nmt[i], &ncfg);
        if (nst != PLANT_NMT_OK) {
            return plant_runner_config_error(err, "nodes", plant_nmt_strerror(nst));
        }
    }
    if (self->cfg.rig.profile == PLANT_PROFILE_CIA401) {
        cia401_node_config_t mcfg;
        plant_config_cia401(&self->cfg, &mcfg);
        if (cia401_node_init(&self->module, &mcfg) != CIA401_NODE_OK) {
            return plant_runner_config_error(err, "cia401", "module configuration refused");
        }
        self->cia401 = true;
    }
    if (self->cfg.rig.profile == PLANT_PROFILE_VENDOR) {
        vendor_map_t map;
        tank_error_t why;
        if (plant_config_vendor(&self->cfg, &map, &why) != VENDOR_MAP_OK) {
            return plant_runner_config_error(err, "vendor", why.message);
        }
        vendor_node_init(&self->vnode, &map);
        self->vendor = true;
    }
    rig_tx_init(&self->tx);
    const rig_rx_stream_config_t streams[] = {
        {.id = TANK_RIG_SYNC_FRAME_ID, .timeout_us = 0, .max_delta = 1},
        {.id = TANK_RIG_PUMP_CMD_FRAME_ID,
         .timeout_us = self->pump.watchdog_us,
         .max_delta = PLANT_RUNNER_CMD_MAX_DELTA},
        /* a request for the nodes' NODE_INFO, whenever the controller (or hil commission) starts */
        {.id = TANK_RIG_NODE_INFO_CONTROLLER_FRAME_ID, .max_delta = E2E_COUNTER_MAX, .event_driven = true},
    };
    const rig_rx_config_t rx_cfg = {.streams = streams, .n_streams = sizeof streams / sizeof streams[0]};
    const rig_status_t rst = rig_rx_init(&self->rx, &rx_cfg);
    if (rst != RIG_OK) {
        return plant_runner_config_error(err, "receiver", rig_strerror(rst));
    }
    for (unsigned i = 0; i < PLANT_RUNNER_STATS_STREAMS; ++i) {
        const rig_frame_info_t *info = rig_frame_info(plant_runner_stats_ids[i]);
        snprintf(self->stream_names[i], sizeof(self->stream_names[i]), "%s", info != NULL ? info->name : "?");
        self->stream_msgs[i].name = self->stream_names[i];
        self->stream_msgs[i].can_id = (int32_t)plant_runner_stats_ids[i];
    }
    return PLANT_RUNNER_OK;
}

void plant_runner_destroy(plant_runner_t *self)
{
    tank_model_destroy(&self->model);
    fmu_host_close(self->fmu);
    self->fmu = NULL;
}

plant_runner_status_t plant_runner_start(plant_runner_t *self, tank_error_t *err)
{
    if (self->started) {
        tank_error_set(err, "plant_runner_start called twice");
        return PLANT_RUNNER_ERR_STATE;
    }
    self->started = true;
    plant_runner_status_t st = plant_runner_sync_runtime(self, err);
    if (st != PLANT_RUNNER_OK) {
        return st;
    }
    self->awaiting_sync =
        self->cfg.time.mode != PLANT_TIME_LOCKSTEP && self->cfg.time.start == PLANT_START_FIRST_SYNC;
    if (!self->awaiting_sync) {
        tank_timebase_start(&self->timebase);
    }
    if (self->cia401) {
        cia401_node_boot(&self->module, self->t_us);
    }
    st = plant_runner_instant(self, err);
    return st;
}

static plant_runner_status_t plant_runner_pump_fb(plant_runner_t *self, tank_error_t *err)
{
    pump_node_feedback_t fb;
    pump_node_feedback(&self->pump, self->state.qp_cm3s, &fb);
    if (self->vendor) {
        uint32_t info = 0;
        struct can_frame frame;
        vendor_node_drive(&self->vnode, fb.flow_cm3s,
                          plant_runner_node_fault(self, PLANT_NODE_PUMP, &info) != RIG_EMCY_NO_ERROR, &frame);
        return plant_runner_send_raw(self, &frame, err);
    }
    rig_msg_t msg;
    memset(&msg, 0, sizeof(msg));
    msg.kind = RIG_MSG_PUMP_FB;
    msg.node = RIG_NODE_PUMP;
    msg.pump_fb.flow_cm3s = plant_runner_clamp(fb.flow_cm3s, 0.0, RIG_PUMP_FLOW_MAX_CM3S);
    if (self->fault_code[PLANT_NODE_PUMP] != 0) {
        msg.pump_fb.status = RIG_PUMP_FAULT;
    } else if (fb.interlocked) {
        msg.pump_fb.status = RIG_PUMP_INTERLOCK;
    } else {
        msg.pump_fb.status = fb.running ? RIG_PUMP_RUNNING : RIG_PUMP_STOPPED;
    }
    msg.pump_fb.faults = fb.watchdog_tripped ? RIG_PUMP_FAULT_WATCHDOG : 0u;
    msg.pump_fb.sync_echo = self->last_sync;
    return plant_runner_send(self, &msg, LEVEL_SENSOR_COUNTER_NORMAL, false, err);
}

plant_runner_status_t plant_runner_on_frame(plant_runner_t *self, const struct can_frame *frame,
                                            tank_error_t *err)
{
    if (self->stopped) {
        return plant_runner_stopped(self, "plant_runner_on_frame", err);
    }
    if (!self->started) {
        tank_error_set(err, "frame received before plant_runner_start");
        return PLANT_RUNNER_ERR_STATE;
    }
    if (self->cia401 && (frame->can_id & CAN_EFF_MASK) != TANK_RIG_SYNC_FRAME_ID) {
        (void)cia401_node_on_frame(&self->module, frame, self->t_us);
        return plant_runner_module_flush(self, err);
    }
    if (self->vendor && (frame->can_id & CAN_EFF_MASK) != TANK_RIG_SYNC_FRAME_ID) {
        double flow = 0.0;
        bool enable = false;
        if (vendor_node_decode_cmd(&self->vnode, frame, &flow, &enable) &&
            pump_node_command(&self->pump, self->t_us, flow, enable, PUMP_NODE_MODE_AUTO) == PUMP_NODE_OK) {
            ++self->stats.commands_valid;
        } else {
            ++self->stats.commands_invalid;
        }
        return PLANT_RUNNER_OK;
    }
    rig_msg_t msg;
    e2e_verdict_t verdict = E2E_NONE;
    const rig_status_t st = rig_rx_process(&self->rx, frame, self->t_us, &msg, &verdict);
    const bool is_cmd = (frame->can_id & CAN_EFF_MASK) == TANK_RIG_PUMP_CMD_FRAME_ID;
    if (st != RIG_OK) {
        if (is_cmd) {
            ++self->stats.commands_invalid;
        } else {
            ++self->stats.rx_rejected;
        }
        return PLANT_RUNNER_OK;
    }
    if (msg.kind == RIG_MSG_SYNC) {
        ++self->stats.syncs;
        self->last_sync = msg.sync.counter;
        if (self->awaiting_sync) {
            /* Instant 0 was sent at start-up; the pacer counts from here, so plant time 0 is the controller's
             * first period, as in lockstep, instead of the state having drifted while the controller booted.
             */
            tank_timebase_start(&self->timebase);
            self->awaiting_sync = false;
        }
        if (self->cia401) {
            cia401_node_apply_sync_output(&self->module);
            plant_runner_module_drive(self);
        }
        if (self->cfg.time.mode == PLANT_TIME_LOCKSTEP) {
            const plant_runner_status_t rst = plant_runner_step(self, err);
            if (rst != PLANT_RUNNER_OK) {
                return rst;
            }
        }
        if (self->cia401) {
            cia401_node_sync(&self->module);
            return plant_runner_module_flush(self, err);
        }
        return plant_runner_pump_fb(self, err);
    }
    if (msg.kind == RIG_MSG_NODE_INFO) {
        return verdict == E2E_INITIAL || verdict == E2E_OK ? plant_runner_node_info_all(self, err)
                                                           : PLANT_RUNNER_OK;
    }
    if (msg.kind == RIG_MSG_PUMP_CMD) {
        const bool fresh = verdict == E2E_INITIAL || verdict == E2E_OK;
        const bool operational =
            plant_nmt_state(&self->nmt[PLANT_NODE_PUMP], self->t_us) == PLANT_NMT_OPERATIONAL;
        if (fresh && operational &&
            pump_node_command(&self->pump, self->t_us, msg.pump_cmd.flow_cm3s, msg.pump_cmd.enable,
                              (uint8_t)msg.pump_cmd.mode) == PUMP_NODE_OK) {
            ++self->stats.commands_valid;
        } else {
            ++self->stats.commands_invalid;
        }
    }
    return PLANT_RUNNER_OK;
}

plant_runner_status_t plant_runner_poll(plant_runner_t *self, tank_error_t *err)
{
    if (self->stopped) {
        return plant_runner_stopped(self, "plant_runner_poll", err);
    }
    if (!self->started || self->cfg.time.mode == PLANT_TIME_LOCKSTEP) {
        tank_error_set(err, "plant_runner_poll is for started realtime/scaled runs");
        return PLANT_RUNNER_ERR_STATE;
    }
    if (self->awaiting_sync) {
        return PLANT_RUNNER_OK;
    }
    /* Missed periods run back to back: plant time stays n * period, locked to the (scaled) wall clock. */
    tank_timebase_tick_t tick;
    while (!plant_runner_done(self) && tank_timebase_tick(&self->timebase, &tick)) {
        for (uint64_t k = 0; k <= tick.missed && !plant_runner_done(self); ++k) {
            const plant_runner_status_t st = plant_runner_step(self, err);
            if (st != PLANT_RUNNER_OK) {
                return st;
            }
        }
    }
    self->stats.overruns = tank_timebase_overruns(&self->timebase);
    return PLANT_RUNNER_OK;
}

uint64_t plant_runner_next_deadline_us(const plant_runner_t *self)
{
    if (self->awaiting_sync) {
        return self->clock.now_us(self->clock.user) + plant_config_period_us(&self->cfg);
    }
    return tank_timebase_next_deadline_us(&self->timebase);
}

bool plant_runner_done(const plant_runner_t *self)
{
    const double duration_us = self->cfg.time.duration_s * 1e6;
    return self->cfg.time.duration_s > 0.0 && (double)self->t_us >= duration_us - 0.5;
}

uint64_t plant_runner_time_us(const plant_runner_t *self)
{
    return self->t_us;
}

void plant_runner_truth(const plant_runner_t *self, tankhil_plant_truth_t *out)
{
    memset(out, 0, sizeof(*out));
    const tank_model_state_t *s = &self->state;
    out->utime = (int64_t)self->t_us;
    out->sample = (int64_t)tank_timebase_periods(&self->timebase);
    out->h1_cm = s->h1_cm;
    out->h2_cm = s->h2_cm;
    out->q_pump_cm3s = s->qp_cm3s;
    out->q_cmd_cm3s = pump_node_qc(&self->pump);
    out->q12_cm3s = s->q12_cm3s;
    out->qd1_cm3s = self->cfg.disturbance.qd1_cm3s;
    out->qd2_cm3s = self->cfg.disturbance.qd2_cm3s;
    out->a1 = self->cfg.model.a1;
    out->a2 = self->cfg.model.a2;
    out->a3 = self->cfg.model.a3;
    out->spilled1_cm3 = s->vol_spilled1_cm3;
    out->spilled2_cm3 = s->vol_spilled2_cm3;
    out->overflow1 = s->overflow1;
    out->overflow2 = s->overflow2;
    out->dry1 = s->dry1;
    out->dry2 = s->dry2;
    out->pump_watchdog_tripped = self->pump.tripped;
    out->model = (int8_t)self->cfg.model.type;
    out->sensor1_fault = (int8_t)level_sensor_fault(&self->sensors[0]);
    out->sensor2_fault = (int8_t)level_sensor_fault(&self->sensors[1]);
    out->model_status = (int8_t)self->model_status;
    tank_model_stats_t st;
    if (tank_model_stats(&self->model, &st) == TANK_MODEL_OK) {
        out->cvode_steps = (int64_t)st.steps;
        out->cvode_rhs_evals = (int64_t)st.rhs_evals;
        out->cvode_jac_evals = (int64_t)st.jac_evals;
        out->cvode_err_test_fails = (int64_t)st.err_test_fails;
        out->cvode_nonlin_conv_fails = (int64_t)st.nonlin_conv_fails;
        out->cvode_root_events = (int64_t)(st.overflow_events[0] + st.overflow_events[1] + st.dry_events[0] +
                                           st.dry_events[1] + st.mode_leave_events);
    }
    out->overruns = (int64_t)tank_timebase_overruns(&self->timebase);
}
