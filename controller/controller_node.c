#include "controller_node.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "tank_rig.h"

/* The configuration's time.mode values are the time base's modes. */
_Static_assert((int)CONTROLLER_TIME_REALTIME == (int)TANK_TIMEBASE_REALTIME &&
                   (int)CONTROLLER_TIME_SCALED == (int)TANK_TIMEBASE_SCALED &&
                   (int)CONTROLLER_TIME_LOCKSTEP == (int)TANK_TIMEBASE_LOCKSTEP,
               "time.mode values are tank_timebase_mode_t");
_Static_assert(CONTROLLER_HEARTBEAT_US == TANK_RIG_HEARTBEAT_CONTROLLER_CYCLE_TIME_MS * 1000u,
               "the controller's heartbeat follows the DBC's cycle time");

/* Cyclic streams: one lost frame is tolerated (counter step 2). */
#define CONTROLLER_NODE_CYCLIC_MAX_DELTA 2u
/* On-demand streams: any forward step is a newer command. */
#define CONTROLLER_NODE_EVENT_MAX_DELTA 14u

#define CYCLIC(frame_id)                                                                                     \
    {                                                                                                        \
        .id = (frame_id), .max_delta = CONTROLLER_NODE_CYCLIC_MAX_DELTA                                      \
    }
#define ON_DEMAND(frame_id)                                                                                  \
    {                                                                                                        \
        .id = (frame_id), .timeout_us = CONTROLLER_NODE_EVENT_GAP_US,                                        \
        .max_delta = CONTROLLER_NODE_EVENT_MAX_DELTA, .event_driven = true                                   \
    }

static const rig_rx_stream_config_t controller_node_streams[CONTROLLER_NODE_RX_STREAMS] = {
    CYCLIC(TANK_RIG_LEVEL1_FRAME_ID),
    CYCLIC(TANK_RIG_LEVEL2_FRAME_ID),
    CYCLIC(TANK_RIG_PUMP_FB_FRAME_ID),
    ON_DEMAND(TANK_RIG_SETPOINT_CMD_FRAME_ID),
    ON_DEMAND(TANK_RIG_CTRL_CMD_FRAME_ID),
    ON_DEMAND(TANK_RIG_EMCY_PUMP_FRAME_ID),
    ON_DEMAND(TANK_RIG_EMCY_LEVEL1_FRAME_ID),
    ON_DEMAND(TANK_RIG_EMCY_LEVEL2_FRAME_ID),
    ON_DEMAND(TANK_RIG_EMCY_HMI_FRAME_ID),
    {.id = TANK_RIG_HEARTBEAT_PUMP_FRAME_ID},
    {.id = TANK_RIG_HEARTBEAT_LEVEL1_FRAME_ID},
    {.id = TANK_RIG_HEARTBEAT_LEVEL2_FRAME_ID},
    /* The independent high-high switches: the loop does not run without them (HH_SWITCH). */
    CYCLIC(TANK_RIG_LEVEL_SWITCH_FRAME_ID),
    ON_DEMAND(TANK_RIG_EMCY_SWITCH_FRAME_ID),
    {.id = TANK_RIG_HEARTBEAT_SWITCH_FRAME_ID},
    /* The version handshake: each node's NODE_INFO after its boot and on our request. */
    ON_DEMAND(TANK_RIG_NODE_INFO_PUMP_FRAME_ID),
    ON_DEMAND(TANK_RIG_NODE_INFO_LEVEL1_FRAME_ID),
    ON_DEMAND(TANK_RIG_NODE_INFO_LEVEL2_FRAME_ID),
    ON_DEMAND(TANK_RIG_NODE_INFO_SWITCH_FRAME_ID),
    ON_DEMAND(TANK_RIG_NODE_INFO_HMI_FRAME_ID),
};

static void controller_node_log(controller_node_t *self, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));

static void controller_node_log(controller_node_t *self, const char *fmt, ...)
{
    if (self->telemetry.log == NULL) {
        return;
    }
    char line[CONTROLLER_NODE_LOG_MAX];
    va_list ap;
    va_start(ap, fmt);
    (void)vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    self->telemetry.log(self->telemetry.user, line);
}

const char *controller_node_strerror(controller_node_status_t status)
{
    switch (status) {
    case CONTROLLER_NODE_OK:
        return "ok";
    case CONTROLLER_NODE_ERR_BUS:
        return "the CAN bus failed";
    case CONTROLLER_NODE_ERR_CONFIG:
        return "configuration refused";
    }
    return "unknown controller_node status";
}

/* ---- the controller's bus: rig_encode + controller_node_bus_t ---- */

/* Encodes msg into *frame; false (logged) if the encoder refuses it. */
static bool controller_node_encode(controller_node_t *self, const rig_msg_t *msg, struct can_frame *frame)
{
    tank_error_t err;
    if (rig_encode(msg, &self->tx, frame, &err) != RIG_OK) {
        controller_node_log(self, "cannot encode %s frame: %s", rig_node_name(msg->node), err.message);
        return false;
    }
    return true;
}

/* Sends an encoded frame within the period's TX budget (the file comment of controller_node.h). */
static controller_status_t controller_node_transmit(controller_node_t *self, rig_msg_kind_t kind,
                                                    const struct can_frame *frame)
{
    unsigned max_waits = CAN_BUS_SEND_RETRIES;
    if (kind == RIG_MSG_PUMP_CMD) {
        if (self->shutting_down) {
            max_waits = CONTROLLER_NODE_SHUTDOWN_WAITS;
        }
    } else {
        if (self->tx_congested && (kind == RIG_MSG_CTRL_STATUS || kind == RIG_MSG_HEARTBEAT)) {
            /* Telemetry waits for the next period: what is left of the budget is for EMCY and SYNC. */
            self->stats.tx_deferred++;
            rig_tx_record_drop(&self->tx, frame->can_id);
            return CONTROLLER_ERR_SEND;
        }
        if (self->tx_waits_left < max_waits) {
            max_waits = self->tx_waits_left;
        }
    }
    unsigned waits = 0;
    const controller_node_bus_result_t r = self->bus.send(self->bus.user, frame, max_waits, &waits);
    self->tx_waits_left = waits >= self->tx_waits_left ? 0u : self->tx_waits_left - waits;
    if (waits > 0u || r != CONTROLLER_NODE_BUS_SENT) {
        self->tx_congested = true;
    }
    switch (r) {
    case CONTROLLER_NODE_BUS_SENT:
        return CONTROLLER_OK;
    case CONTROLLER_NODE_BUS_DROPPED:
        rig_tx_record_drop(&self->tx, frame->can_id);
        return CONTROLLER_ERR_SEND;
    case CONTROLLER_NODE_BUS_FAILED:
        break;
    }
    return CONTROLLER_ERR_BUS;
}

static controller_status_t controller_node_send(controller_node_t *self, const rig_msg_t *msg)
{
    struct can_frame frame;
    if (!controller_node_encode(self, msg, &frame)) {
        return CONTROLLER_ERR_SEND;
    }
    return controller_node_transmit(self, msg->kind, &frame);
}

/* ---- profiles: rig.profile = cia401 (canopen_master.h); native needs nothing here ---- */

/* Sends what the CANopen master queued (RPDO, SDO, NMT), with PUMP_CMD's priority: each is part of
 * driving the module. */
static controller_status_t controller_node_canopen_flush(controller_node_t *self)
{
    controller_status_t result = CONTROLLER_OK;
    struct can_frame frame;
    while (canopen_master_pop(&self->canopen, &frame)) {
        const controller_status_t st = controller_node_transmit(self, RIG_MSG_PUMP_CMD, &frame);
        if (st != CONTROLLER_OK && result != CONTROLLER_ERR_BUS) {
            result = st;
        }
    }
    return result;
}

/* The period's command as the module's analogue output; a command PUMP_CMD could not carry either goes
 * out as 0 flow and trips OUTPUT_INVALID as in the native profile. */
static controller_status_t controller_node_canopen_output(controller_node_t *self, double flow_cm3s,
                                                          bool enable, bool safe_mode)
{
    const bool valid = isfinite(flow_cm3s) && flow_cm3s >= 0.0 && flow_cm3s <= RIG_PUMP_FLOW_MAX_CM3S;
    canopen_master_output(&self->canopen, valid ? flow_cm3s : 0.0, valid && enable && !safe_mode);
    const controller_status_t st = controller_node_canopen_flush(self);
    return st == CONTROLLER_OK && !valid ? CONTROLLER_ERR_OUTPUT : st;
}

static void controller_node_canopen_log(void *user, const char *line)
{
    controller_node_t *self = user;
    controller_node_log(self, "t=%.3f s: %s", (double)self->now_us * 1e-6, line);
}

/* A frame in the cia401 profile: the module's go to the master and its inputs to the controller (no E2E:
 * E2E_UNPROTECTED); frames of the native supervised streams are not ours in this profile and are dropped.
 * False for the rest (HMI commands), which take the native path. */
static bool controller_node_canopen_frame(controller_node_t *self, const struct can_frame *frame,
                                          uint64_t rx_us)
{
    const canid_t id = frame->can_id & CAN_EFF_MASK;
    if (!canopen_master_owns(&self->canopen, id)) {
        const rig_frame_info_t *info = rig_frame_info(id);
        return info != NULL && id != TANK_RIG_SETPOINT_CMD_FRAME_ID && id != TANK_RIG_CTRL_CMD_FRAME_ID &&
               id != TANK_RIG_EMCY_HMI_FRAME_ID;
    }
    canopen_input_t in;
    canopen_master_on_frame(&self->canopen, frame, rx_us, &in);
    static const supervisor_node_t nodes[] = {SUPERVISOR_NODE_PUMP, SUPERVISOR_NODE_LEVEL1,
                                              SUPERVISOR_NODE_LEVEL2, SUPERVISOR_NODE_SWITCH};
    static const supervisor_stream_t streams[] = {SUPERVISOR_STREAM_LEVEL1, SUPERVISOR_STREAM_LEVEL2,
                                                  SUPERVISOR_STREAM_PUMP_FB, SUPERVISOR_STREAM_SWITCH};
    switch (in.kind) {
    case CANOPEN_INPUT_PDO:
        for (int i = 0; i < 2; i++) {
            controller_on_level(&self->ctrl, i + 1, in.level_cm[i], in.level_flags[i], E2E_UNPROTECTED,
                                rx_us);
        }
        (void)supervisor_on_level_switch(&self->ctrl.sup, in.switch_state[0], in.switch_state[1], false,
                                         E2E_UNPROTECTED, rx_us);
        controller_on_pump_fb(&self->ctrl, in.flow_cm3s, in.pump_state, 0u, in.sync_echo, E2E_UNPROTECTED,
                              rx_us);
        break;
    case CANOPEN_INPUT_BAD_PDO:
        for (size_t i = 0; i < sizeof streams / sizeof streams[0]; i++) {
            controller_on_bad_frame(&self->ctrl, streams[i]);
        }
        break;
    case CANOPEN_INPUT_HEARTBEAT:
        /* The one module is every supervised node: its loss is HB_PUMP, HB_LEVEL1, HB_LEVEL2 and HH_SWITCH.
         */
        for (size_t i = 0; i < sizeof nodes / sizeof nodes[0]; i++) {
            controller_on_heartbeat(&self->ctrl, nodes[i], in.nmt_state, in.fault, rx_us);
        }
        break;
    case CANOPEN_INPUT_EMCY:
    case CANOPEN_INPUT_NONE:
        break;
    }
    if (controller_node_canopen_flush(self) == CONTROLLER_ERR_BUS) {
        controller_node_log(self, "t=%.3f s: the CAN bus failed while answering the CiA 401 module",
                            (double)rx_us * 1e-6);
    }
    return true;
}

/* ---- rig.profile = vendor (vendor_io.h) ---- */

/* A frame in the vendor profile: the vendor's go through the map to the controller (E2E_UNPROTECTED; each
 * decoded frame of a node stands for its heartbeat), the native frames of the nodes the vendor's replace are
 * dropped. False for the rest (HMI commands, our LEVEL_SWITCH node), which take the native path. */
static bool controller_node_vendor_frame(controller_node_t *self, const struct can_frame *frame,
                                         uint64_t rx_us)
{
    const canid_t id = frame->can_id & CAN_EFF_MASK;
    if (!vendor_io_owns(&self->vendor_io, id)) {
        return id == TANK_RIG_LEVEL1_FRAME_ID || id == TANK_RIG_LEVEL2_FRAME_ID ||
               id == TANK_RIG_PUMP_FB_FRAME_ID || id == TANK_RIG_HEARTBEAT_PUMP_FRAME_ID ||
               id == TANK_RIG_HEARTBEAT_LEVEL1_FRAME_ID || id == TANK_RIG_HEARTBEAT_LEVEL2_FRAME_ID ||
               id == TANK_RIG_EMCY_PUMP_FRAME_ID || id == TANK_RIG_EMCY_LEVEL1_FRAME_ID ||
               id == TANK_RIG_EMCY_LEVEL2_FRAME_ID;
    }
    vendor_io_input_t in;
    vendor_io_on_frame(&self->vendor_io, frame, &in);
    static const supervisor_stream_t level_streams[2] = {SUPERVISOR_STREAM_LEVEL1, SUPERVISOR_STREAM_LEVEL2};
    static const supervisor_node_t level_nodes[2] = {SUPERVISOR_NODE_LEVEL1, SUPERVISOR_NODE_LEVEL2};
    for (int i = 0; i < 2; i++) {
        if (in.bad_level[i]) {
            controller_on_bad_frame(&self->ctrl, level_streams[i]);
        } else if (in.level[i]) {
            controller_on_heartbeat(&self->ctrl, level_nodes[i], RIG_NMT_OPERATIONAL, false, rx_us);
            controller_on_level(&self->ctrl, i + 1,
                                controller_config_level_cm(&self->ctrl.cfg, i + 1, in.level_cm[i]),
                                in.level_flags[i], E2E_UNPROTECTED, rx_us);
        }
    }
    if (in.bad_pump_fb) {
        controller_on_bad_frame(&self->ctrl, SUPERVISOR_STREAM_PUMP_FB);
    } else if (in.pump_fb) {
        controller_on_heartbeat(&self->ctrl, SUPERVISOR_NODE_PUMP, RIG_NMT_OPERATIONAL, false, rx_us);
        controller_on_pump_fb(&self->ctrl, in.flow_cm3s, in.pump_state, 0u, in.sync_echo, E2E_UNPROTECTED,
                              rx_us);
    }
    return true;
}

/* The period's command as the vendor's command message; a command it cannot carry goes out as 0 flow,
 * enable off, and trips OUTPUT_INVALID as in the native profile. */
static controller_status_t controller_node_vendor_output(controller_node_t *self, double flow_cm3s,
                                                         bool enable, bool safe_mode)
{
    const bool valid = isfinite(flow_cm3s) && flow_cm3s >= 0.0 && flow_cm3s <= RIG_PUMP_FLOW_MAX_CM3S;
    struct can_frame frame;
    const vendor_io_status_t vst = vendor_io_encode_cmd(
        &self->vendor_io, valid && !safe_mode ? flow_cm3s : 0.0, valid && enable && !safe_mode, &frame);
    const controller_status_t st = controller_node_transmit(self, RIG_MSG_PUMP_CMD, &frame);
    return st == CONTROLLER_OK && (!valid || vst != VENDOR_IO_OK) ? CONTROLLER_ERR_OUTPUT : st;
}

static controller_status_t controller_node_pump_cmd(void *user, double flow_cm3s, bool enable, bool safe_mode)
{
    controller_node_t *self = user;
    if (self->cia401) {
        return controller_node_canopen_output(self, flow_cm3s, enable, safe_mode);
    }
    if (self->vendor) {
        return controller_node_vendor_output(self, flow_cm3s, enable, safe_mode);
    }
    rig_msg_t m = {.kind = RIG_MSG_PUMP_CMD, .node = RIG_NODE_CONTROLLER};
    m.pump_cmd.flow_cm3s = flow_cm3s;
    m.pump_cmd.enable = enable;
    m.pump_cmd.mode = safe_mode ? RIG_PUMP_MODE_SAFE : RIG_PUMP_MODE_AUTO;
    struct can_frame frame;
    if (controller_node_encode(self, &m, &frame)) {
        return controller_node_transmit(self, RIG_MSG_PUMP_CMD, &frame);
    }
    /* A command the drive cannot be told is no command: pump-off goes out instead, and the controller trips.
     */
    m.pump_cmd.flow_cm3s = 0.0;
    m.pump_cmd.enable = false;
    m.pump_cmd.mode = RIG_PUMP_MODE_SAFE;
    if (!controller_node_encode(self, &m, &frame)) {
        return CONTROLLER_ERR_BUS;
    }
    const controller_status_t st = controller_node_transmit(self, RIG_MSG_PUMP_CMD, &frame);
    return st == CONTROLLER_ERR_BUS ? st : CONTROLLER_ERR_OUTPUT;
}

static controller_status_t controller_node_sync(void *user, uint8_t counter)
{
    controller_node_t *self = user;
    if (self->cia401) {
        canopen_master_on_sync(&self->canopen, counter);
    }
    if (self->vendor) {
        vendor_io_on_sync(&self->vendor_io, counter);
    }
    rig_msg_t m = {.kind = RIG_MSG_SYNC, .node = RIG_NODE_CONTROLLER};
    m.sync.counter = counter;
    return controller_node_send(user, &m);
}

static controller_status_t controller_node_ctrl_status(void *user, uint8_t state, uint8_t algorithm,
                                                       double setpoint_cm, uint32_t faults)
{
    controller_node_t *self = user;
    rig_msg_t m = {.kind = RIG_MSG_CTRL_STATUS, .node = RIG_NODE_CONTROLLER};
    m.ctrl_status.state = (rig_ctrl_state_t)state;
    m.ctrl_status.algorithm = (rig_algorithm_t)algorithm;
    m.ctrl_status.h2_setpoint_cm = setpoint_cm;
    m.ctrl_status.faults = faults;
    /* The setpoint compares in the frame's resolution, 0.01 cm. */
    const rig_ctrl_status_t *last = &self->status_last;
    const bool changed = !self->status_sent || last->state != m.ctrl_status.state ||
                         last->algorithm != m.ctrl_status.algorithm || last->faults != faults ||
                         llround(last->h2_setpoint_cm * 100.0) != llround(setpoint_cm * 100.0);
    if (!changed && self->t_us < self->status_next_us) {
        return CONTROLLER_OK;
    }
    const controller_status_t st = controller_node_send(self, &m);
    if (st == CONTROLLER_OK) {
        /* A dropped one is tried again next period: status_last is what an HMI has seen. */
        self->status_sent = true;
        self->status_last = m.ctrl_status;
        self->status_next_us = self->t_us + (uint64_t)TANK_RIG_CTRL_STATUS_CYCLE_TIME_MS * 1000u;
    }
    return st;
}

/* EMCY_CONTROLLER Info is 24 bits wide and the fault bits go up to bit 30, so the frame carries the cause's
 * bit number + 1 (1 = LEVEL1_TIMEOUT, 29 = HH_SWITCH; 0 = none, the error reset) rather than the bit. */
static uint32_t controller_node_emcy_info(uint32_t cause_bit)
{
    uint32_t number = 0;
    while (cause_bit != 0u && (cause_bit & 1u) == 0u) {
        cause_bit >>= 1;
        number++;
    }
    return cause_bit != 0u ? number + 1u : 0u;
}

static controller_status_t controller_node_emcy(void *user, uint16_t code, uint8_t severity, uint32_t info)
{
    rig_msg_t m = {.kind = RIG_MSG_EMCY, .node = RIG_NODE_CONTROLLER};
    m.emcy.code = code;
    m.emcy.severity = (rig_severity_t)severity;
    m.emcy.info = controller_node_emcy_info(info);
    return controller_node_send(user, &m);
}

static controller_status_t controller_node_heartbeat(void *user, uint8_t nmt_state, bool fault)
{
    rig_msg_t m = {.kind = RIG_MSG_HEARTBEAT, .node = RIG_NODE_CONTROLLER};
    m.heartbeat.state = (rig_nmt_state_t)nmt_state;
    m.heartbeat.fault = fault;
    return controller_node_send(user, &m);
}

/* ---- set-up ---- */

size_t controller_node_rx_ids(canid_t *ids, size_t cap)
{
    for (size_t i = 0; i < CONTROLLER_NODE_RX_STREAMS && i < cap; i++) {
        ids[i] = controller_node_streams[i].id;
    }
    return CONTROLLER_NODE_RX_STREAMS;
}

/* rig.profile = vendor: the HMI's frames, our switch node's and the vendor's. */
static size_t controller_node_vendor_rx_ids(const controller_config_t *cfg, canid_t *ids, size_t cap)
{
    const canid_t ours[] = {TANK_RIG_SETPOINT_CMD_FRAME_ID,     TANK_RIG_CTRL_CMD_FRAME_ID,
                            TANK_RIG_EMCY_HMI_FRAME_ID,         TANK_RIG_LEVEL_SWITCH_FRAME_ID,
                            TANK_RIG_EMCY_SWITCH_FRAME_ID,      TANK_RIG_HEARTBEAT_SWITCH_FRAME_ID,
                            TANK_RIG_NODE_INFO_SWITCH_FRAME_ID, TANK_RIG_NODE_INFO_HMI_FRAME_ID};
    const size_t n = sizeof ours / sizeof ours[0];
    for (size_t i = 0; i < n && i < cap; i++) {
        ids[i] = ours[i];
    }
    vendor_map_t map;
    if (controller_config_vendor(cfg, &map, NULL) != VENDOR_MAP_OK) {
        return n;
    }
    vendor_io_t io;
    vendor_io_init(&io, &map);
    return n + vendor_io_rx_ids(&io, cap > n ? ids + n : ids, cap > n ? cap - n : 0u);
}

size_t controller_node_rx_ids_for(const controller_config_t *cfg, canid_t *ids, size_t cap)
{
    if (cfg->rig.profile == CONTROLLER_PROFILE_VENDOR) {
        return controller_node_vendor_rx_ids(cfg, ids, cap);
    }
    if (cfg->rig.profile != CONTROLLER_PROFILE_CIA401) {
        return controller_node_rx_ids(ids, cap);
    }
    const canid_t node = (canid_t)cfg->cia401.node_id;
    const canid_t all[] = {TANK_RIG_SETPOINT_CMD_FRAME_ID, TANK_RIG_CTRL_CMD_FRAME_ID,
                           TANK_RIG_EMCY_HMI_FRAME_ID,     CANOPEN_EMCY_BASE + node,
                           CANOPEN_TPDO1_BASE + node,      CANOPEN_SDO_TX_BASE + node,
                           CANOPEN_HEARTBEAT_BASE + node};
    const size_t n = sizeof all / sizeof all[0];
    for (size_t i = 0; i < n && i < cap; i++) {
        ids[i] = all[i];
    }
    return n;
}

controller_node_status_t controller_node_init(controller_node_t *self, const controller_node_config_t *cfg,
                                              tank_error_t *err)
{
    memset(self, 0, sizeof *self);
    if (cfg->bus.send == NULL || cfg->clock.now_us == NULL) {
        tank_error_set(err, "controller_node: the bus needs a send function and the node a clock");
        return CONTROLLER_NODE_ERR_CONFIG;
    }
    self->bus = cfg->bus;
    self->telemetry = cfg->telemetry;
    self->clock = cfg->clock;
    self->events = cfg->events;
    (void)snprintf(self->iface, sizeof self->iface, "%s", cfg->iface != NULL ? cfg->iface : "");
    const controller_bus_t bus = {
        .send_pump_cmd = controller_node_pump_cmd,
        .send_sync = controller_node_sync,
        .send_status = controller_node_ctrl_status,
        .send_emcy = controller_node_emcy,
        .send_heartbeat = controller_node_heartbeat,
        .user = self,
    };
    if (controller_config_check_bus(cfg->config, cfg->virtual_bus, err) != CONTROLLER_CONFIG_OK) {
        return CONTROLLER_NODE_ERR_CONFIG;
    }
    if (controller_init(&self->ctrl, cfg->config, cfg->fis, &bus, err) != CONTROLLER_OK) {
        return CONTROLLER_NODE_ERR_CONFIG;
    }
    self->virtual_bus = cfg->virtual_bus;
    self->lcm_commands = controller_config_remote_allowed(cfg->config->remote.lcm_commands, cfg->virtual_bus);
    self->events_commands =
        controller_config_remote_allowed(cfg->config->remote.events_commands, cfg->virtual_bus);
    const controller_time_config_t *time = &cfg->config->time;
    const tank_timebase_status_t tst =
        tank_timebase_init(&self->timebase, (tank_timebase_mode_t)time->mode,
                           (uint64_t)llround(time->period_s * 1e6), time->scale, cfg->clock);
    if (tst != TANK_TIMEBASE_OK) {
        tank_error_set(err, "%s", tank_timebase_strerror(tst));
        return CONTROLLER_NODE_ERR_CONFIG;
    }
    self->duration_us = (uint64_t)llround(time->duration_s * 1e6);
    self->stall_timeout_us = (uint64_t)llround(controller_config_stall_timeout_s(cfg->config) * 1e6);
    self->rx_left = CONTROLLER_NODE_RX_PER_PERIOD;
    self->tx_waits_left = CONTROLLER_NODE_TX_WAITS_PER_PERIOD;
    self->lockstep_timeout_us = (uint64_t)llround(time->lockstep_timeout_s * 1e6);
    const rig_rx_config_t rx_cfg = {.streams = controller_node_streams,
                                    .n_streams = CONTROLLER_NODE_RX_STREAMS};
    if (rig_rx_init(&self->rx, &rx_cfg) != RIG_OK) {
        tank_error_set(err, "internal error: receiver configuration rejected");
        return CONTROLLER_NODE_ERR_CONFIG;
    }
    rig_tx_init(&self->tx);
    if (cfg->config->rig.profile == CONTROLLER_PROFILE_CIA401) {
        canopen_master_config_t master;
        controller_config_cia401(cfg->config, &master);
        master.log = controller_node_canopen_log;
        master.log_user = self;
        if (canopen_master_init(&self->canopen, &master, 0u, err) != CANOPEN_MASTER_OK) {
            return CONTROLLER_NODE_ERR_CONFIG;
        }
        self->cia401 = true;
    }
    if (cfg->config->rig.profile == CONTROLLER_PROFILE_VENDOR) {
        vendor_map_t map;
        if (controller_config_vendor(cfg->config, &map, err) != VENDOR_MAP_OK) {
            return CONTROLLER_NODE_ERR_CONFIG;
        }
        vendor_io_init(&self->vendor_io, &map);
        self->vendor = true;
    }
    self->last_state = SUPERVISOR_INIT;
    tank_error_clear(err);
    return CONTROLLER_NODE_OK;
}

void controller_node_start(controller_node_t *self)
{
    tank_timebase_start(&self->timebase);
}

bool controller_node_done(const controller_node_t *self)
{
    return self->duration_us > 0 && self->t_us >= self->duration_us;
}

/* ---- receive path ---- */

static supervisor_stream_t controller_node_stream_of(canid_t id, bool *supervised)
{
    *supervised = true;
    switch (id) {
    case TANK_RIG_LEVEL1_FRAME_ID:
        return SUPERVISOR_STREAM_LEVEL1;
    case TANK_RIG_LEVEL2_FRAME_ID:
        return SUPERVISOR_STREAM_LEVEL2;
    case TANK_RIG_PUMP_FB_FRAME_ID:
        return SUPERVISOR_STREAM_PUMP_FB;
    case TANK_RIG_LEVEL_SWITCH_FRAME_ID:
        return SUPERVISOR_STREAM_SWITCH;
    default:
        *supervised = false;
        return SUPERVISOR_STREAM_COUNT;
    }
}

static double controller_node_seconds(uint64_t t_us)
{
    return (double)t_us * 1e-6;
}

static supervisor_node_t controller_node_supervised(rig_node_t node)
{
    switch (node) {
    case RIG_NODE_PUMP:
        return SUPERVISOR_NODE_PUMP;
    case RIG_NODE_LEVEL1:
        return SUPERVISOR_NODE_LEVEL1;
    case RIG_NODE_LEVEL2:
        return SUPERVISOR_NODE_LEVEL2;
    case RIG_NODE_SWITCH:
        return SUPERVISOR_NODE_SWITCH;
    case RIG_NODE_NONE:
    case RIG_NODE_CONTROLLER:
    case RIG_NODE_HMI:
        break;
    }
    return SUPERVISOR_NODE_COUNT;
}

/* The version handshake: a node built from another DBC (another major or layout hash; a minor differs for
 * compatible additions only) must not be trusted with the loop. */
static void controller_node_on_node_info(controller_node_t *self, const rig_msg_t *msg, double t_s)
{
    const rig_node_info_t *info = &msg->node_info;
    const bool compatible =
        info->protocol_major == RIG_PROTOCOL_MAJOR && info->layout_hash == RIG_LAYOUT_HASH;
    const bool was_seen = self->node_info_seen[msg->node];
    self->node_info_seen[msg->node] = true;
    const supervisor_node_t node = controller_node_supervised(msg->node);
    if (node != SUPERVISOR_NODE_COUNT) {
        supervisor_on_node_info(&self->ctrl.sup, node, compatible);
    } else if (msg->node == RIG_NODE_HMI) {
        self->hmi_foreign = !compatible;
    }
    if (!compatible) {
        controller_node_log(
            self,
            "t=%.3f s: NODE_INFO from %s: protocol %u.%u layout %08X, this controller %u.%u "
            "layout %08X: a node built from another tank_rig.dbc; %s",
            t_s, rig_node_name(msg->node), (unsigned)info->protocol_major, (unsigned)info->protocol_minor,
            (unsigned)info->layout_hash, (unsigned)RIG_PROTOCOL_MAJOR, (unsigned)RIG_PROTOCOL_MINOR,
            (unsigned)RIG_LAYOUT_HASH,
            node != SUPERVISOR_NODE_COUNT ? "kept out of RUN as not OPERATIONAL (docs/controller.md)"
                                          : "its commands are refused");
    } else if (!was_seen) {
        controller_node_log(self, "t=%.3f s: NODE_INFO from %s: protocol %u.%u layout %08X, compatible", t_s,
                            rig_node_name(msg->node), (unsigned)info->protocol_major,
                            (unsigned)info->protocol_minor, (unsigned)info->layout_hash);
    }
}

/* Once per node that sends heartbeats but no NODE_INFO (a third-party node, or one that does not answer the
 * request): its protocol is not checked, and that is no fault. */
static void controller_node_log_absent_info(controller_node_t *self)
{
    if (self->t_us < CONTROLLER_NODE_INFO_WAIT_US) {
        return;
    }
    static const rig_node_t nodes[] = {RIG_NODE_PUMP, RIG_NODE_LEVEL1, RIG_NODE_LEVEL2, RIG_NODE_SWITCH};
    for (size_t i = 0; i < sizeof nodes / sizeof nodes[0]; i++) {
        const rig_node_t n = nodes[i];
        const supervisor_node_t s = controller_node_supervised(n);
        if (self->ctrl.sup.nodes[s].seen && !self->node_info_seen[n] && !self->node_info_absent_logged[n]) {
            self->node_info_absent_logged[n] = true;
            controller_node_log(self,
                                "t=%.3f s: no NODE_INFO from %s (a third-party node?): its protocol version "
                                "is not checked",
                                controller_node_seconds(self->t_us), rig_node_name(n));
        }
    }
}

/* One frame at controller time rx_us (its reception). */
static void controller_node_on_frame_at(controller_node_t *self, const struct can_frame *frame,
                                        uint64_t rx_us)
{
    if (self->cia401 && controller_node_canopen_frame(self, frame, rx_us)) {
        return;
    }
    if (self->vendor && controller_node_vendor_frame(self, frame, rx_us)) {
        return;
    }
    rig_msg_t msg;
    e2e_verdict_t verdict = E2E_NONE;
    const rig_status_t st = rig_rx_process(&self->rx, frame, rx_us, &msg, &verdict);
    bool supervised = false;
    const supervisor_stream_t stream = controller_node_stream_of(frame->can_id, &supervised);
    const double t_s = controller_node_seconds(rx_us);
    if (st != RIG_OK) {
        if (supervised) {
            controller_on_bad_frame(&self->ctrl, stream);
        } else if (msg.kind == RIG_MSG_SETPOINT || msg.kind == RIG_MSG_CTRL_CMD) {
            /* An operator's command that is not carried out must say why. */
            controller_node_log(
                self, "t=%.3f s: CAN %s rejected: %s%s%s%s", t_s, rig_frame_info(frame->can_id)->name,
                rig_strerror(st), msg.bad_signal != NULL ? " (" : "",
                msg.bad_signal != NULL ? msg.bad_signal : "", msg.bad_signal != NULL ? ")" : "");
        }
        return;
    }
    switch (msg.kind) {
    case RIG_MSG_LEVEL: {
        /* Calibrated here, before the supervisor: every check and the algorithm see levels, not readings. */
        const int tank = msg.node == RIG_NODE_LEVEL1 ? 1 : 2;
        controller_on_level(&self->ctrl, tank,
                            controller_config_level_cm(&self->ctrl.cfg, tank, msg.level.level_cm),
                            msg.level.status, verdict, rx_us);
        break;
    }
    case RIG_MSG_PUMP_FB:
        controller_on_pump_fb(&self->ctrl, msg.pump_fb.flow_cm3s, (uint8_t)msg.pump_fb.status,
                              msg.pump_fb.faults, msg.pump_fb.sync_echo, verdict, rx_us);
        break;
    case RIG_MSG_HEARTBEAT: {
        supervisor_node_t node = SUPERVISOR_NODE_COUNT;
        if (msg.node == RIG_NODE_PUMP) {
            node = SUPERVISOR_NODE_PUMP;
        } else if (msg.node == RIG_NODE_LEVEL1) {
            node = SUPERVISOR_NODE_LEVEL1;
        } else if (msg.node == RIG_NODE_LEVEL2) {
            node = SUPERVISOR_NODE_LEVEL2;
        } else if (msg.node == RIG_NODE_SWITCH) {
            node = SUPERVISOR_NODE_SWITCH;
        }
        if (node != SUPERVISOR_NODE_COUNT) {
            controller_on_heartbeat(&self->ctrl, node, (uint8_t)msg.heartbeat.state, msg.heartbeat.fault,
                                    rx_us);
        }
        break;
    }
    case RIG_MSG_NODE_INFO:
        if (verdict == E2E_INITIAL || verdict == E2E_OK) {
            controller_node_on_node_info(self, &msg, t_s);
        }
        break;
    case RIG_MSG_SETPOINT:
    case RIG_MSG_CTRL_CMD: {
        if (self->hmi_foreign) {
            controller_node_log(self,
                                "t=%.3f s: CAN %s refused: the HMI announced another protocol (NODE_INFO)",
                                t_s, rig_frame_info(frame->can_id)->name);
            break;
        }
        controller_command_t cmd = {.kind = CONTROLLER_CMD_SETPOINT, .setpoint_cm = msg.setpoint.h2_cm};
        if (msg.kind == RIG_MSG_CTRL_CMD) {
            cmd = (controller_command_t){.kind = msg.ctrl_cmd.command == RIG_CTRL_CMD_RESET
                                                     ? CONTROLLER_CMD_RESET
                                                     : CONTROLLER_CMD_ALGORITHM,
                                         .algorithm = (int)msg.ctrl_cmd.algorithm};
        }
        /* Refused or not, the outcome is the log line. */
        controller_report_t done;
        tank_error_t err;
        const controller_status_t cst =
            controller_on_command_frame(&self->ctrl, &cmd, verdict, rx_us, &done, &err);
        controller_node_log(self, "t=%.3f s: CAN %s: %s", t_s, rig_frame_info(frame->can_id)->name,
                            controller_outcome(cst, &done, &err));
        break;
    }
    case RIG_MSG_EMCY:
        if (verdict == E2E_INITIAL || verdict == E2E_OK) {
            controller_node_log(self, "t=%.3f s: EMCY from %s: code 0x%04X severity %d info 0x%06X", t_s,
                                rig_node_name(msg.node), (unsigned)msg.emcy.code, (int)msg.emcy.severity,
                                (unsigned)msg.emcy.info);
        }
        break;
    case RIG_MSG_LEVEL_SWITCH:
        (void)supervisor_on_level_switch(&self->ctrl.sup, (uint8_t)msg.level_switch.tank[0],
                                         (uint8_t)msg.level_switch.tank[1], msg.level_switch.not_ready,
                                         verdict, self->now_us);
        break;
    case RIG_MSG_NONE:
    case RIG_MSG_SYNC:
    case RIG_MSG_PUMP_CMD:
    case RIG_MSG_CTRL_STATUS:
        break;
    }
}

void controller_node_on_frame(controller_node_t *self, const struct can_frame *frame)
{
    controller_node_on_frame_at(self, frame, self->now_us);
}

/* Controller time of a frame the kernel received age_us of wall clock ago (realtime/scaled); the node's
 * time when the age is unknown or in lockstep (simulated time: the kernel's wall clock means nothing). */
static uint64_t controller_node_rx_time_us(controller_node_t *self, uint64_t age_us)
{
    if (self->timebase.mode == TANK_TIMEBASE_LOCKSTEP || age_us == 0u) {
        return self->now_us;
    }
    const uint64_t wall_us = tank_clock_now_us(&self->clock);
    uint64_t rx_wall_us = wall_us > age_us ? wall_us - age_us : 0u;
    if (rx_wall_us < self->timebase.start_wall_us) {
        rx_wall_us = self->timebase.start_wall_us; /* queued before the run started */
    }
    return tank_timebase_at_wall_us(&self->timebase, rx_wall_us);
}

controller_node_status_t controller_node_drain(controller_node_t *self)
{
    if (self->bus.recv == NULL) {
        return CONTROLLER_NODE_OK;
    }
    while (self->rx_left > 0u) {
        struct can_frame frame;
        uint64_t age_us = 0;
        switch (self->bus.recv(self->bus.user, &frame, &age_us)) {
        case CONTROLLER_NODE_RX_FRAME:
            self->rx_left--;
            controller_node_on_frame_at(self, &frame, controller_node_rx_time_us(self, age_us));
            break;
        case CONTROLLER_NODE_RX_OTHER:
            self->rx_left--;
            break;
        case CONTROLLER_NODE_RX_EMPTY:
            return CONTROLLER_NODE_OK;
        case CONTROLLER_NODE_RX_FAILED:
            return CONTROLLER_NODE_ERR_BUS;
        }
    }
    /* Budget spent: what is still queued waits for the next period (or is dropped by the kernel). */
    self->stats.rx_capped_periods++;
    if (self->now_us >= self->next_cap_log_us) {
        controller_node_log(self,
                            "t=%.3f s: warning: %u frames read this period, the rest waits for the next one "
                            "(receive budget; %llu such periods so far: a flood on a subscribed ID?)",
                            controller_node_seconds(self->now_us), CONTROLLER_NODE_RX_PER_PERIOD,
                            (unsigned long long)self->stats.rx_capped_periods);
        self->next_cap_log_us = self->now_us + CONTROLLER_NODE_BUS_STATS_PERIOD_US;
    }
    return CONTROLLER_NODE_OK;
}

/* Why a remote.* setting refuses: "remote.lcm_commands = off" or "... = auto and can.iface is not ...". */
static const char *controller_node_refusal(const controller_node_t *self, int setting, const char *key,
                                           char *buf, size_t size)
{
    (void)snprintf(buf, size, "remote.%s = %s%s", key, controller_config_remote_name(setting),
                   setting == CONTROLLER_REMOTE_AUTO && !self->virtual_bus
                       ? " and can.iface is not a virtual CAN interface (vcan/vxcan)"
                       : "");
    return buf;
}

static void controller_node_count_refusal(controller_node_t *self)
{
    self->remote_refused++;
    self->remote_refused_us = self->now_us;
}

static const char *controller_node_lcm_command_name(int32_t command)
{
    switch (command) {
    case TANKHIL_CONTROLLER_COMMAND_T_SET_SETPOINT:
        return "SET_SETPOINT";
    case TANKHIL_CONTROLLER_COMMAND_T_RESET:
        return "RESET";
    case TANKHIL_CONTROLLER_COMMAND_T_SET_ALGORITHM:
        return "SET_ALGORITHM";
    case TANKHIL_CONTROLLER_COMMAND_T_SET_MODE:
        return "SET_MODE";
    case TANKHIL_CONTROLLER_COMMAND_T_SET_MANUAL_FLOW:
        return "SET_MANUAL_FLOW";
    default:
        return "(unknown)";
    }
}

/* An LCM command that remote.lcm_commands refuses: counted; logged at most once per
 * CONTROLLER_NODE_REMOTE_LOG_US, so a flood of them does not flood stderr. */
static void controller_node_refuse_lcm(controller_node_t *self, const tankhil_controller_command_t *msg)
{
    const bool first = self->remote_refused == 0;
    controller_node_count_refusal(self);
    if (!first && self->now_us - self->lcm_refused_log_us < CONTROLLER_NODE_REMOTE_LOG_US) {
        self->lcm_refused_quiet++;
        return;
    }
    char why[128];
    char more[64] = "";
    if (self->lcm_refused_quiet > 0) {
        (void)snprintf(more, sizeof more, " (%llu more refused since the last message)",
                       (unsigned long long)self->lcm_refused_quiet);
    }
    controller_node_log(
        self, "t=%.3f s: LCM command %s refused: %s%s", controller_node_seconds(self->now_us),
        controller_node_lcm_command_name(msg->command),
        controller_node_refusal(self, self->ctrl.cfg.remote.lcm_commands, "lcm_commands", why, sizeof why),
        more);
    self->lcm_refused_log_us = self->now_us;
    self->lcm_refused_quiet = 0;
}

void controller_node_lcm_command(controller_node_t *self, const tankhil_controller_command_t *msg)
{
    if (!self->lcm_commands) {
        controller_node_refuse_lcm(self, msg);
        return;
    }
    controller_command_t cmd = {.kind = CONTROLLER_CMD_SETPOINT, .setpoint_cm = msg->setpoint_cm};
    switch (msg->command) {
    case TANKHIL_CONTROLLER_COMMAND_T_SET_SETPOINT:
        break;
    case TANKHIL_CONTROLLER_COMMAND_T_RESET:
        cmd.kind = CONTROLLER_CMD_RESET;
        break;
    case TANKHIL_CONTROLLER_COMMAND_T_SET_ALGORITHM:
        cmd = (controller_command_t){.kind = CONTROLLER_CMD_ALGORITHM, .algorithm = msg->algorithm};
        break;
    case TANKHIL_CONTROLLER_COMMAND_T_SET_MODE:
        cmd = (controller_command_t){.kind = CONTROLLER_CMD_MODE, .mode = msg->algorithm};
        break;
    case TANKHIL_CONTROLLER_COMMAND_T_SET_MANUAL_FLOW:
        cmd = (controller_command_t){.kind = CONTROLLER_CMD_MANUAL_Q, .flow_cm3s = msg->setpoint_cm};
        break;
    default:
        controller_node_log(
            self,
            "t=%.3f s: LCM command: unknown command %d ignored; allowed: 1 SET_SETPOINT, 2 RESET, "
            "3 SET_ALGORITHM, 4 SET_MODE, 5 SET_MANUAL_FLOW",
            controller_node_seconds(self->now_us), (int)msg->command);
        return;
    }
    /* Refused or not, the outcome is the log line. */
    controller_report_t done;
    tank_error_t err;
    const controller_status_t st = controller_command(&self->ctrl, &cmd, self->now_us, &done, &err);
    controller_node_log(self, "t=%.3f s: LCM command: %s", controller_node_seconds(self->now_us),
                        controller_outcome(st, &done, &err));
}

void controller_node_on_bus_error(controller_node_t *self, const can_bus_event_t *event)
{
    supervisor_warn(&self->ctrl.sup, CTRL_FAULT_BUS_ERROR);
    char text[128];
    can_bus_event_describe(event, text, sizeof text);
    controller_node_log(self, "t=%.3f s: CAN error frame: %s", controller_node_seconds(self->now_us), text);
}

double controller_node_take_stall(controller_node_t *self)
{
    const double s = self->stall_s;
    self->stall_s = 0.0;
    return s;
}

static void controller_node_lcm_log_restore(controller_node_t *self);

/* ---- the period ---- */

/* hmi.* and inject.* events are actions of the process, not controller settings: an HMI command goes the
 * way of one received over LCM, a stall is left for main.c. True when ev was one of them. */
static bool controller_node_action_event(controller_node_t *self, const tank_config_event_t *ev)
{
    if (tank_config_key_is(ev->key, "hmi", "setpoint") || tank_config_key_is(ev->key, "hmi", "reset")) {
        const bool reset = tank_config_key_is(ev->key, "hmi", "reset");
        if (reset && !ev->value.b) {
            return true;
        }
        const tankhil_controller_command_t msg = {
            .command = reset ? TANKHIL_CONTROLLER_COMMAND_T_RESET : TANKHIL_CONTROLLER_COMMAND_T_SET_SETPOINT,
            .setpoint_cm = reset ? 0.0 : ev->value.d,
        };
        controller_node_lcm_command(self, &msg);
        return true;
    }
    if (tank_config_key_is(ev->key, "inject", "stall")) {
        self->stall_s = ev->value.d;
        controller_node_log(self, "t=%.3f s: event line %u: stalling %.3f s of wall clock",
                            controller_node_seconds(self->now_us), ev->line, ev->value.d);
        return true;
    }
    return false;
}

static void controller_node_apply_events(controller_node_t *self, uint64_t t_us)
{
    if (self->events == NULL) {
        return;
    }
    const tank_config_event_t *ev;
    while ((ev = tank_config_events_due(self->events, t_us)) != NULL) {
        if (!self->events_commands) {
            char why[128];
            controller_node_count_refusal(self);
            controller_node_log(self, "t=%.3f s: event line %u (%s.%s %s) refused: %s",
                                controller_node_seconds(t_us), ev->line, ev->key->section, ev->key->key,
                                ev->text,
                                controller_node_refusal(self, self->ctrl.cfg.remote.events_commands,
                                                        "events_commands", why, sizeof why));
            continue;
        }
        if (controller_node_action_event(self, ev)) {
            continue;
        }
        /* Refused or not, the outcome is the log line. */
        controller_report_t done;
        tank_error_t err;
        const controller_status_t st = controller_apply_event(&self->ctrl, ev, t_us, &done, &err);
        controller_node_log(self, "t=%.3f s: event line %u (%s.%s %s): %s", controller_node_seconds(t_us),
                            ev->line, ev->key->section, ev->key->key, ev->text,
                            controller_outcome(st, &done, &err));
    }
}

static void controller_node_publish_status(controller_node_t *self, int64_t wall_us, double compute_us)
{
    if (self->telemetry.status == NULL) {
        return;
    }
    const controller_telemetry_t *t = controller_telemetry(&self->ctrl);
    const tankhil_controller_status_t s = {
        .utime = (int64_t)t->t_us,
        .cycle = (int64_t)t->cycle,
        .wall_utime = wall_us,
        .setpoint_cm = t->setpoint_cm,
        .h1_cm = t->h1_cm,
        .h2_cm = t->h2_cm,
        .error_cm = t->error_cm,
        .q_cmd_cm3s = t->q_cmd_cm3s,
        .q_pump_fb_cm3s = t->q_pump_fb_cm3s,
        .kp = t->gains.kp,
        .ki = t->gains.ki,
        .kd = t->gains.kd,
        .p_term = t->terms.p,
        .i_term = t->terms.i,
        .d_term = t->terms.d,
        .state = (int8_t)t->state,
        .algorithm = (int8_t)t->algorithm,
        .pump_enable = t->pump_enable,
        .fault_bits = (int32_t)t->fault_bits,
        .safe_cause = (int32_t)t->safe_cause,
        .fuzzy_no_rule_count = (int32_t)t->fuzzy_no_rule,
        .period_jitter_us = self->jitter_us,
        .compute_time_us = compute_us,
        .overruns = (int64_t)tank_timebase_overruns(&self->timebase),
    };
    self->telemetry.status(self->telemetry.user, &s);
}

static void controller_node_publish_bus_stats(controller_node_t *self)
{
    if (self->telemetry.bus_stats == NULL) {
        return;
    }
    const can_bus_stats_t *counters = NULL;
    if (self->bus.counters != NULL) {
        self->bus.counters(self->bus.user, &self->bus_counters);
        counters = &self->bus_counters;
    }
    rig_telemetry_fill(&self->bus_telemetry, (int64_t)self->now_us, "CONTROLLER", self->iface, counters,
                       &self->rx, &self->tx);
    self->telemetry.bus_stats(self->telemetry.user, &self->bus_telemetry.msg);
}

/* Logs state changes and changes of the trip conditions, once each. */
static void controller_node_log_changes(controller_node_t *self)
{
    const controller_telemetry_t *t = controller_telemetry(&self->ctrl);
    /* The conditions present now (in SAFE, fault_bits also keeps the cause after it went away). */
    const uint32_t trips = supervisor_conditions(&self->ctrl.sup, t->t_us) & CTRL_FAULT_TRIP_MASK;
    const double t_s = controller_node_seconds(t->t_us);
    char names[256];
    if (t->state != self->last_state) {
        if (t->state == SUPERVISOR_SAFE) {
            controller_node_log(self, "t=%.3f s: %s -> %s (cause %s; pump off, EMCY sent)", t_s,
                                supervisor_state_name(self->last_state), supervisor_state_name(t->state),
                                supervisor_fault_names(t->safe_cause, names, sizeof names));
        } else {
            controller_node_log(self, "t=%.3f s: %s -> %s", t_s, supervisor_state_name(self->last_state),
                                supervisor_state_name(t->state));
        }
        self->last_state = t->state;
    }
    if (trips != self->last_trips) {
        controller_node_log(self, "t=%.3f s: faults now: %s", t_s,
                            trips != 0 ? supervisor_fault_names(trips, names, sizeof names) : "none");
        self->last_trips = trips;
    }
}

/* The end of a relay test, once: its result as key=value pairs (scripts/hiltools/autotune.py reads them)
 * with the gains of every rule, or why there is none. */
static void controller_node_log_autotune(controller_node_t *self)
{
    const controller_telemetry_t *t = controller_telemetry(&self->ctrl);
    if (t->tune_ends == self->last_tune_ends) {
        return;
    }
    self->last_tune_ends = t->tune_ends;
    const double t_s = controller_node_seconds(t->t_us);
    const relay_tune_t *tune = controller_autotune(&self->ctrl);
    if (relay_tune_phase(tune) != RELAY_TUNE_DONE) {
        controller_node_log(self, "t=%.3f s: autotune ended without a result: %s", t_s,
                            controller_autotune_why(&self->ctrl));
        return;
    }
    const relay_tune_result_t *r = relay_tune_result(tune);
    char rules[256] = "";
    size_t used = 0;
    for (int rule = RELAY_TUNE_RULE_ZN; rule <= RELAY_TUNE_RULE_SIMC; rule++) {
        relay_tune_gains_t g;
        if (relay_tune_gains(tune, (relay_tune_rule_t)rule, &g) != RELAY_TUNE_OK) {
            continue;
        }
        const int n = snprintf(rules + used, sizeof rules - used, " %s=%.6g,%.6g,%.6g",
                               relay_tune_rule_name((relay_tune_rule_t)rule), g.kp, g.ki, g.kd);
        if (n < 0 || (size_t)n >= sizeof rules - used) {
            break;
        }
        used += (size_t)n;
    }
    controller_node_log(self,
                        "t=%.3f s: autotune done: ku=%.6g tu_s=%.6g a_cm=%.6g peak_cm=%.6g d_cm3s=%.6g "
                        "eps_cm=%.6g phi_deg=%.5g bias_cm3s=%.6g y0_cm=%.6g cycles=%d duration_s=%.6g "
                        "fopdt=%d k=%.6g tau_s=%.6g theta_s=%.6g ku180=%.6g tu180_s=%.6g%s",
                        t_s, r->ku, r->tu_s, r->amplitude_cm, r->peak_cm, r->d_cm3s, r->hysteresis_cm,
                        r->phi_rad * 180.0 / 3.14159265358979323846, r->bias_cm3s, r->y0_cm, r->cycles_seen,
                        r->duration_s, r->fopdt_valid ? 1 : 0, r->gain_k, r->tau_s, r->theta_s, r->ku_180,
                        r->tu_180_s, rules);
}

/* Realtime/scaled: a gap of more than time.stall_timeout (controller time) since the last period start is
 * the STALL trip, taken by this period's step. */
static void controller_node_check_gap(controller_node_t *self, uint64_t wall_us)
{
    if (self->timebase.mode == TANK_TIMEBASE_LOCKSTEP) {
        return;
    }
    if (self->have_period && wall_us > self->last_period_wall_us) {
        const uint64_t gap_us = tank_timebase_at_wall_us(&self->timebase, wall_us) -
                                tank_timebase_at_wall_us(&self->timebase, self->last_period_wall_us);
        if (gap_us > self->stats.max_gap_us) {
            self->stats.max_gap_us = gap_us;
        }
        if (gap_us > self->stall_timeout_us) {
            self->stats.stalls++;
            controller_note_stall(&self->ctrl);
            controller_node_log(
                self,
                "t=%.3f s: the controller stalled: %.3f s since the last period (time.stall_timeout "
                "%.3f s): STALL, the data of before the gap is not used",
                controller_node_seconds(self->t_us), controller_node_seconds(gap_us),
                controller_node_seconds(self->stall_timeout_us));
        }
    }
    self->last_period_wall_us = wall_us;
    self->have_period = true;
}

controller_node_status_t controller_node_period(controller_node_t *self)
{
    const uint64_t t_us = self->t_us;
    self->now_us = t_us;
    self->tx_waits_left = CONTROLLER_NODE_TX_WAITS_PER_PERIOD;
    self->tx_congested = false;
    controller_node_apply_events(self, t_us);
    if (self->remote_refused > 0 && t_us >= self->remote_refused_us &&
        t_us - self->remote_refused_us < CONTROLLER_NODE_REMOTE_REFUSED_HOLD_US) {
        supervisor_warn(&self->ctrl.sup, CTRL_FAULT_REMOTE_REFUSED);
    }
    if (self->cia401) {
        canopen_master_tick(&self->canopen, t_us); /* its frames go out with this period's output */
    }
    if (!self->node_info_sent) {
        /* Our protocol, and the request for every node's (a node that booted before us answers it). */
        const rig_msg_t info = rig_node_info_ours(RIG_NODE_CONTROLLER);
        self->node_info_sent = controller_node_send(self, &info) == CONTROLLER_OK;
    }
    controller_node_log_absent_info(self);
    const uint64_t w0 = tank_clock_now_us(&self->clock);
    controller_node_check_gap(self, w0);
    const controller_status_t step = controller_step(&self->ctrl, t_us);
    const uint64_t w1 = tank_clock_now_us(&self->clock);
    controller_node_publish_status(self, (int64_t)w0, (double)(w1 - w0));
    if (t_us >= self->next_stats_us) {
        controller_node_publish_bus_stats(self);
        self->next_stats_us += CONTROLLER_NODE_BUS_STATS_PERIOD_US;
    }
    controller_node_log_changes(self);
    controller_node_log_autotune(self);
    controller_node_lcm_log_restore(self);
    if (step == CONTROLLER_ERR_BUS) {
        return CONTROLLER_NODE_ERR_BUS;
    }
    const uint64_t lockstep_next_us = tank_timebase_advance(&self->timebase);
    self->woke = false;
    self->rx_left = CONTROLLER_NODE_RX_PER_PERIOD;
    if (self->timebase.mode == TANK_TIMEBASE_LOCKSTEP) {
        /* Frames answering this SYNC describe the plant at the end of the period. */
        self->now_us = lockstep_next_us;
        self->t_us = lockstep_next_us;
        self->lockstep_deadline_us = w1 + self->lockstep_timeout_us;
    }
    return CONTROLLER_NODE_OK;
}

void controller_node_wait(controller_node_t *self, controller_node_wait_t *out)
{
    memset(out, 0, sizeof *out);
    out->skip_bus = self->rx_left == 0u;
    if (self->timebase.mode == TANK_TIMEBASE_LOCKSTEP) {
        if (controller_lockstep_done(&self->ctrl)) {
            out->ready = true;
            return;
        }
        const uint64_t now = tank_clock_now_us(&self->clock);
        if (now >= self->lockstep_deadline_us) {
            controller_note_lockstep_timeout(&self->ctrl);
            out->ready = true;
            return;
        }
        out->timeout_ms = (int)((self->lockstep_deadline_us - now + 999u) / 1000u);
        return;
    }
    /* A tick is taken only after the process woke, so frames that arrived during an overrunning period are
     * read before the next one starts. */
    tank_timebase_tick_t tick;
    if (self->woke && tank_timebase_tick(&self->timebase, &tick)) {
        self->jitter_us = (double)tick.late_us;
        self->t_us = tick.time_us;
        out->ready = true;
        return;
    }
    out->timer = true;
    out->deadline_us = tank_timebase_next_deadline_us(&self->timebase);
}

void controller_node_woke(controller_node_t *self)
{
    if (self->timebase.mode == TANK_TIMEBASE_LOCKSTEP) {
        return;
    }
    self->woke = true;
    self->now_us = tank_timebase_now_us(&self->timebase);
}

void controller_node_shutdown(controller_node_t *self, const char *reason)
{
    self->shutting_down = true;
    self->tx_waits_left = CONTROLLER_NODE_SHUTDOWN_WAITS;
    if (controller_shutdown(&self->ctrl) != CONTROLLER_OK) {
        controller_node_log(self, "warning: the final PUMP_CMD (flow 0, enable off) could not be sent");
    }
    const controller_stats_t *s = &self->ctrl.stats;
    controller_node_log(
        self,
        "stopped at t=%.3f s after %llu periods (%s); overruns %llu, worst lateness %llu us, "
        "setpoints accepted %llu rejected %llu, tx errors %llu, lockstep timeouts %llu, "
        "stalls %llu (longest gap %llu us), receive-budget periods %llu, telemetry deferred %llu",
        controller_node_seconds(self->t_us), (unsigned long long)tank_timebase_periods(&self->timebase),
        reason, (unsigned long long)tank_timebase_overruns(&self->timebase),
        (unsigned long long)tank_timebase_max_late_us(&self->timebase),
        (unsigned long long)s->setpoints_accepted, (unsigned long long)s->setpoints_rejected,
        (unsigned long long)s->tx_errors, (unsigned long long)s->lockstep_timeouts,
        (unsigned long long)self->stats.stalls, (unsigned long long)self->stats.max_gap_us,
        (unsigned long long)self->stats.rx_capped_periods, (unsigned long long)self->stats.tx_deferred);
    if (self->remote_refused > 0 || self->lcm_failures_total > 0) {
        controller_node_log(
            self,
            "remote commands refused %llu (remote.lcm_commands %s, remote.events_commands %s), "
            "LCM failures %llu",
            (unsigned long long)self->remote_refused, self->lcm_commands ? "on" : "off",
            self->events_commands ? "on" : "off", (unsigned long long)self->lcm_failures_total);
    }
    if (self->vendor) {
        const vendor_io_stats_t *v = vendor_io_stats(&self->vendor_io);
        controller_node_log(
            self,
            "vendor frames used %llu (no E2E: UNPROTECTED), shorter than their DLC %llu, value "
            "outside the DBC's range %llu, commands the command signal refused %llu",
            (unsigned long long)v->frames, (unsigned long long)v->bad_dlc,
            (unsigned long long)v->out_of_range, (unsigned long long)v->cmd_refused);
    }
    static const canid_t supervised[] = {TANK_RIG_LEVEL1_FRAME_ID, TANK_RIG_LEVEL2_FRAME_ID,
                                         TANK_RIG_PUMP_FB_FRAME_ID, TANK_RIG_LEVEL_SWITCH_FRAME_ID};
    for (size_t i = 0; i < sizeof supervised / sizeof supervised[0]; i++) {
        const rig_stream_stats_t *st = rig_rx_stats(&self->rx, supervised[i]);
        if (st != NULL) {
            controller_node_log(self,
                                "%s received %llu: E2E initial %llu ok %llu repeated %llu wrong-sequence "
                                "%llu crc %llu, lost %llu, "
                                "decode errors %llu",
                                rig_frame_info(supervised[i])->name, (unsigned long long)st->frames,
                                (unsigned long long)st->e2e[E2E_INITIAL], (unsigned long long)st->e2e[E2E_OK],
                                (unsigned long long)st->e2e[E2E_REPEATED],
                                (unsigned long long)st->e2e[E2E_WRONG_SEQUENCE],
                                (unsigned long long)st->e2e[E2E_CRC_ERROR],
                                (unsigned long long)st->lost_frames, (unsigned long long)st->decode_errors);
        }
    }
}

/* ---- LCM health: telemetry never takes control down ---- */

/* Every LCM message shares one rate limit: the first at once, then at most one per
 * CONTROLLER_NODE_LCM_WARN_US, so a connection that fails again after each reconnect does not flood. */
static bool controller_node_lcm_may_log(controller_node_t *self, uint64_t now)
{
    if (self->lcm_logged && now - self->lcm_warn_us < CONTROLLER_NODE_LCM_WARN_US) {
        return false;
    }
    self->lcm_logged = true;
    self->lcm_warn_us = now;
    return true;
}

void controller_node_lcm_failed(controller_node_t *self, const char *what)
{
    const uint64_t now = tank_clock_now_us(&self->clock);
    self->lcm_failures_total++;
    self->lcm_failures++;
    self->lcm_failures_quiet++;
    self->lcm_restore_unlogged = false;
    if (!self->lcm_down) {
        self->lcm_down = true;
        /* The reconnect slot survives a reconnect that failed again: at most one per RETRY_US. */
        if (self->lcm_retry_us < now) {
            self->lcm_retry_us = now;
        }
    }
    if (!controller_node_lcm_may_log(self, now)) {
        return;
    }
    if (self->lcm_failures_quiet > 1) {
        controller_node_log(self,
                            "t=%.3f s: warning: LCM %s (%llu LCM failures since the last message); control "
                            "goes on without LCM",
                            controller_node_seconds(self->now_us), what,
                            (unsigned long long)self->lcm_failures_quiet);
    } else {
        controller_node_log(self, "t=%.3f s: warning: LCM %s; control goes on without LCM",
                            controller_node_seconds(self->now_us), what);
    }
    self->lcm_failures_quiet = 0;
}

bool controller_node_lcm_retry_due(controller_node_t *self)
{
    if (!self->lcm_down) {
        return false;
    }
    const uint64_t now = tank_clock_now_us(&self->clock);
    if (now < self->lcm_retry_us) {
        return false;
    }
    self->lcm_retry_us = now + CONTROLLER_NODE_LCM_RETRY_US;
    return true;
}

/* "LCM reconnected", once the rate limit allows it and no failure came since. */
static void controller_node_lcm_log_restore(controller_node_t *self)
{
    if (!self->lcm_restore_unlogged || !controller_node_lcm_may_log(self, tank_clock_now_us(&self->clock))) {
        return;
    }
    controller_node_log(self, "t=%.3f s: LCM reconnected after %llu failures",
                        controller_node_seconds(self->now_us), (unsigned long long)self->lcm_failures);
    self->lcm_restore_unlogged = false;
    self->lcm_failures = 0;
    self->lcm_failures_quiet = 0;
}

void controller_node_lcm_restored(controller_node_t *self)
{
    if (!self->lcm_down) {
        return;
    }
    self->lcm_down = false;
    self->lcm_restore_unlogged = true;
    controller_node_lcm_log_restore(self);
}
