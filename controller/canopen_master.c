#include "canopen_master.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "cia401_scaling.h"
#include "rig.h"

/* SDO command specifiers (CiA 301 7.2.4.3): expedited, size indicated, 4 - n unused bytes in bits 2..3. */
#define CANOPEN_SDO_DOWNLOAD_EXPEDITED(size) ((uint8_t)(0x23u | ((4u - (unsigned)(size)) << 2)))
#define CANOPEN_SDO_DOWNLOAD_CONFIRM 0x60u
#define CANOPEN_SDO_ABORT 0x80u
#define CANOPEN_SDO_DLC 8u

/* PDO communication parameters: bit 31 of the COB-ID = PDO not valid. */
#define CANOPEN_COB_INVALID 0x80000000u
/* Transmission type: synchronous, every SYNC. */
#define CANOPEN_PDO_SYNC_EVERY 1u

static void canopen_master_log(canopen_master_t *self, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));

static void canopen_master_log(canopen_master_t *self, const char *fmt, ...)
{
    if (self->cfg.log == NULL) {
        return;
    }
    char line[CANOPEN_MASTER_LOG_MAX];
    va_list ap;
    va_start(ap, fmt);
    (void)vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    self->cfg.log(self->cfg.log_user, line);
}

const char *canopen_master_strerror(canopen_master_status_t status)
{
    switch (status) {
    case CANOPEN_MASTER_OK:
        return "ok";
    case CANOPEN_MASTER_ERR_CONFIG:
        return "CANopen master configuration refused";
    }
    return "unknown canopen_master status";
}

const char *canopen_sdo_abort_text(uint32_t code)
{
    switch (code) {
    case 0x05030000u:
        return "toggle bit not alternated";
    case 0x05040000u:
        return "SDO protocol timed out";
    case 0x05040001u:
        return "client/server command specifier not valid or unknown";
    case 0x05040005u:
        return "out of memory";
    case 0x06010000u:
        return "unsupported access to an object";
    case 0x06010001u:
        return "attempt to read a write-only object";
    case 0x06010002u:
        return "attempt to write a read-only object";
    case 0x06020000u:
        return "object does not exist in the object dictionary";
    case 0x06040041u:
        return "object cannot be mapped to the PDO";
    case 0x06040042u:
        return "the number and length of the objects to be mapped would exceed the PDO length";
    case 0x06040043u:
        return "general parameter incompatibility";
    case 0x06040047u:
        return "general internal incompatibility in the device";
    case 0x06060000u:
        return "access failed due to a hardware error";
    case 0x06070010u:
        return "data type does not match, length of service parameter does not match";
    case 0x06070012u:
        return "data type does not match, length of service parameter too high";
    case 0x06070013u:
        return "data type does not match, length of service parameter too low";
    case 0x06090011u:
        return "sub-index does not exist";
    case 0x06090030u:
        return "invalid value for parameter";
    case 0x06090031u:
        return "value of parameter written too high";
    case 0x06090032u:
        return "value of parameter written too low";
    case 0x08000000u:
        return "general error";
    case 0x08000020u:
        return "data cannot be transferred or stored to the application";
    case 0x08000021u:
        return "data cannot be transferred or stored because of local control";
    case 0x08000022u:
        return "data cannot be transferred or stored because of the present device state";
    default:
        return "unknown abort code";
    }
}

const char *canopen_master_state_name(canopen_master_state_t state)
{
    switch (state) {
    case CANOPEN_MASTER_RESETTING:
        return "RESETTING";
    case CANOPEN_MASTER_CONFIGURING:
        return "CONFIGURING";
    case CANOPEN_MASTER_OPERATIONAL:
        return "OPERATIONAL";
    case CANOPEN_MASTER_LOST:
        return "LOST";
    case CANOPEN_MASTER_FAILED:
        return "FAILED";
    }
    return "?";
}

static const char *canopen_nmt_state_name(uint8_t state)
{
    switch (state) {
    case CANOPEN_NMT_BOOTUP:
        return "boot-up";
    case CANOPEN_NMT_STOPPED:
        return "STOPPED";
    case CANOPEN_NMT_OPERATIONAL:
        return "OPERATIONAL";
    case CANOPEN_NMT_PRE_OPERATIONAL:
        return "PRE-OPERATIONAL";
    default:
        return "an invalid NMT state";
    }
}

canopen_master_status_t canopen_master_check_node_id(unsigned node_id, tank_error_t *err)
{
    if (node_id < 1u || node_id > 127u) {
        tank_error_set(err, "cia401.node_id = %u: not a CANopen node id; allowed: 1..127", node_id);
        return CANOPEN_MASTER_ERR_CONFIG;
    }
    static const struct {
        canid_t base;
        const char *what;
    } objects[] = {
        {CANOPEN_EMCY_BASE, "EMCY"},       {CANOPEN_TPDO1_BASE, "TPDO1"},
        {CANOPEN_RPDO1_BASE, "RPDO1"},     {CANOPEN_SDO_TX_BASE, "SDO (tx)"},
        {CANOPEN_SDO_RX_BASE, "SDO (rx)"}, {CANOPEN_HEARTBEAT_BASE, "heartbeat"},
    };
    for (size_t i = 0; i < sizeof objects / sizeof objects[0]; i++) {
        const canid_t id = objects[i].base + node_id;
        const rig_frame_info_t *frame = rig_frame_info(id);
        if (frame != NULL) {
            tank_error_set(err,
                           "cia401.node_id = %u: the module's %s COB-ID 0x%03X is the DBC's %s "
                           "(protocol/tank_rig.dbc); allowed: 1..127 with every COB-ID (0x080, 0x180, 0x200, "
                           "0x580, 0x600, 0x700 + node) free, e.g. 32",
                           node_id, objects[i].what, (unsigned)id, frame->name);
            return CANOPEN_MASTER_ERR_CONFIG;
        }
    }
    return CANOPEN_MASTER_OK;
}

static size_t canopen_push_sdo(canopen_sdo_write_t *out, size_t n, size_t cap, uint16_t index, uint8_t sub,
                               uint8_t size, uint32_t value)
{
    if (n < cap) {
        out[n] = (canopen_sdo_write_t){.index = index, .sub = sub, .size = size, .value = value};
    }
    return n + 1u;
}

size_t canopen_master_sdo_sequence(const canopen_master_config_t *cfg, canopen_sdo_write_t *out, size_t cap)
{
    const uint32_t node = cfg->node_id;
    const uint32_t tpdo = CANOPEN_TPDO1_BASE + node;
    const uint32_t rpdo = CANOPEN_RPDO1_BASE + node;
    size_t n = 0;
    /* The heartbeat first: the module is watched from the first confirmed write on. */
    n = canopen_push_sdo(out, n, cap, 0x1017, 0, 2, cfg->heartbeat_ms);
    /* CiA 301 mapping procedure: PDO invalid, mapping count 0, entries, count, PDO valid. */
    n = canopen_push_sdo(out, n, cap, 0x1800, 1, 4, tpdo | CANOPEN_COB_INVALID);
    n = canopen_push_sdo(out, n, cap, 0x1A00, 0, 1, 0);
    n = canopen_push_sdo(out, n, cap, 0x1A00, 1, 4, CANOPEN_MAP(CANOPEN_OBJ_AI_16, 1, 16));
    n = canopen_push_sdo(out, n, cap, 0x1A00, 2, 4, CANOPEN_MAP(CANOPEN_OBJ_AI_16, 2, 16));
    n = canopen_push_sdo(out, n, cap, 0x1A00, 3, 4, CANOPEN_MAP(CANOPEN_OBJ_DI_8, 1, 8));
    n = canopen_push_sdo(out, n, cap, 0x1A00, 0, 1, 3);
    n = canopen_push_sdo(out, n, cap, 0x1800, 2, 1, CANOPEN_PDO_SYNC_EVERY);
    n = canopen_push_sdo(out, n, cap, 0x1800, 1, 4, tpdo);
    n = canopen_push_sdo(out, n, cap, 0x1400, 1, 4, rpdo | CANOPEN_COB_INVALID);
    n = canopen_push_sdo(out, n, cap, 0x1600, 0, 1, 0);
    n = canopen_push_sdo(out, n, cap, 0x1600, 1, 4, CANOPEN_MAP(CANOPEN_OBJ_AO_16, 1, 16));
    n = canopen_push_sdo(out, n, cap, 0x1600, 0, 1, 1);
    n = canopen_push_sdo(out, n, cap, 0x1400, 2, 1, CANOPEN_PDO_SYNC_EVERY);
    n = canopen_push_sdo(out, n, cap, 0x1400, 1, 4, rpdo);
    /* On a communication fault (our heartbeat lost) the output goes to the value of 0 flow. */
    n = canopen_push_sdo(out, n, cap, CANOPEN_OBJ_AO_ERROR_MODE, 1, 1, 1);
    n = canopen_push_sdo(out, n, cap, CANOPEN_OBJ_AO_ERROR_VALUE, 1, 4,
                         (uint32_t)(int32_t)canopen_master_flow_to_raw(cfg, 0.0));
    if (cfg->consumer_ms > 0u) {
        n = canopen_push_sdo(out, n, cap, 0x1016, 1, 4,
                             ((uint32_t)cfg->master_node_id << 16) | (uint32_t)cfg->consumer_ms);
    }
    return n;
}

static bool canopen_finite(double x)
{
    return isfinite(x) != 0;
}

static bool canopen_two_point_ok(const canopen_two_point_t *p)
{
    return canopen_finite(p->x1) && canopen_finite(p->y1) && canopen_finite(p->x2) && canopen_finite(p->y2) &&
           fabs(p->x2 - p->x1) > 1e-9;
}

static double canopen_two_point(const canopen_two_point_t *p, double x)
{
    return p->y1 + (x - p->x1) * (p->y2 - p->y1) / (p->x2 - p->x1);
}

canopen_master_status_t canopen_master_check_config(const canopen_master_config_t *cfg, tank_error_t *err)
{
    if (canopen_master_check_node_id(cfg->node_id, err) != CANOPEN_MASTER_OK) {
        return CANOPEN_MASTER_ERR_CONFIG;
    }
    if (cfg->heartbeat_ms == 0u || cfg->heartbeat_timeout_us == 0u || cfg->sdo_timeout_us == 0u ||
        cfg->boot_wait_us == 0u || cfg->retry_us == 0u || cfg->master_heartbeat_us == 0u) {
        tank_error_set(err, "cia401: heartbeat, heartbeat timeout, SDO timeout, boot wait, retry and our own "
                            "heartbeat period must be > 0");
        return CANOPEN_MASTER_ERR_CONFIG;
    }
    const uint64_t consumer_min_us = CANOPEN_CONSUMER_PERIODS * cfg->master_heartbeat_us;
    if (cfg->consumer_ms > 0u && (uint64_t)cfg->consumer_ms * 1000u < consumer_min_us) {
        tank_error_set(
            err,
            "cia401.consumer = %u ms: shorter than %u periods of our heartbeat (%.0f ms); the module "
            "would time out between heartbeats sent on time (EMCY 0x8130, output to 0 flow); "
            "allowed: 0 (not written) or %.0f .. 65535 ms",
            (unsigned)cfg->consumer_ms, CANOPEN_CONSUMER_PERIODS, (double)cfg->master_heartbeat_us * 1e-3,
            (double)consumer_min_us * 1e-3);
        return CANOPEN_MASTER_ERR_CONFIG;
    }
    if ((uint64_t)cfg->heartbeat_ms * 1000u >= cfg->heartbeat_timeout_us) {
        tank_error_set(err,
                       "cia401.heartbeat = %u ms: not below the heartbeat timeout of %.3f s "
                       "(supervisor.heartbeat_timeout); allowed: a heartbeat period shorter than the timeout",
                       (unsigned)cfg->heartbeat_ms, (double)cfg->heartbeat_timeout_us * 1e-6);
        return CANOPEN_MASTER_ERR_CONFIG;
    }
    if (cia401_scaling_check(cfg->ai_raw_4ma, cfg->ai_raw_20ma, cfg->ao_raw_zero, cfg->ao_raw_full, err) !=
        CIA401_SCALING_OK) {
        return CANOPEN_MASTER_ERR_CONFIG;
    }
    for (int i = 0; i < 2; i++) {
        if (!canopen_two_point_ok(&cfg->level[i])) {
            tank_error_set(err,
                           "cia401.level%d_ma1 and level%d_ma2: the two calibration currents must differ",
                           i + 1, i + 1);
            return CANOPEN_MASTER_ERR_CONFIG;
        }
    }
    if (!(cfg->ao_flow_full_cm3s > 0.0)) {
        tank_error_set(err, "cia401.ao_flow_full = %g cm^3/s is not > 0; allowed: > 0 cm^3/s",
                       cfg->ao_flow_full_cm3s);
        return CANOPEN_MASTER_ERR_CONFIG;
    }
    if (!(cfg->period_s > 0.0) || !(cfg->pump_lag_s >= 0.0)) {
        tank_error_set(err, "cia401: period must be > 0 and the pump lag >= 0");
        return CANOPEN_MASTER_ERR_CONFIG;
    }
    return CANOPEN_MASTER_OK;
}

/* now - since, 0 when since is later: a frame's receive time can be after the start of the period that
 * ticks (realtime: kernel timestamps), and an unsigned difference must not wrap into a timeout. */
static uint64_t canopen_elapsed(uint64_t now_us, uint64_t since_us)
{
    return now_us > since_us ? now_us - since_us : 0u;
}

static void canopen_master_queue(canopen_master_t *self, canid_t id, const uint8_t *data, uint8_t dlc)
{
    if (self->tx_len == CANOPEN_MASTER_TXQ) {
        self->stats.tx_dropped++;
        return;
    }
    struct can_frame *f = &self->txq[(self->tx_head + self->tx_len) % CANOPEN_MASTER_TXQ];
    memset(f, 0, sizeof *f);
    f->can_id = id;
    f->can_dlc = dlc;
    memcpy(f->data, data, dlc);
    self->tx_len++;
}

bool canopen_master_pop(canopen_master_t *self, struct can_frame *out)
{
    if (self->tx_len == 0u) {
        return false;
    }
    *out = self->txq[self->tx_head];
    self->tx_head = (self->tx_head + 1u) % CANOPEN_MASTER_TXQ;
    self->tx_len--;
    return true;
}

static void canopen_master_enter(canopen_master_t *self, canopen_master_state_t state)
{
    self->state = state;
    self->state_since_us = self->now_us;
}

static void canopen_master_nmt(canopen_master_t *self, uint8_t command)
{
    const uint8_t data[2] = {command, self->cfg.node_id};
    canopen_master_queue(self, CANOPEN_NMT_ID, data, 2u);
}

static void canopen_master_reset(canopen_master_t *self)
{
    canopen_master_nmt(self, CANOPEN_NMT_CMD_RESET_COMMUNICATION);
    self->stats.resets++;
    self->sdo_pending = false;
    canopen_master_enter(self, CANOPEN_MASTER_RESETTING);
}

static void canopen_master_send_sdo(canopen_master_t *self)
{
    const canopen_sdo_write_t *w = &self->sdo[self->sdo_next];
    uint8_t data[CANOPEN_SDO_DLC] = {CANOPEN_SDO_DOWNLOAD_EXPEDITED(w->size), (uint8_t)(w->index & 0xFFu),
                                     (uint8_t)(w->index >> 8), w->sub};
    for (unsigned b = 0; b < w->size; b++) {
        data[4u + b] = (uint8_t)(w->value >> (8u * b));
    }
    canopen_master_queue(self, CANOPEN_SDO_RX_BASE + self->cfg.node_id, data, CANOPEN_SDO_DLC);
    self->sdo_pending = true;
    self->sdo_sent_us = self->now_us;
}

static void canopen_master_configure(canopen_master_t *self)
{
    canopen_master_enter(self, CANOPEN_MASTER_CONFIGURING);
    self->sdo_next = 0;
    canopen_master_send_sdo(self);
}

static void canopen_master_fail(canopen_master_t *self)
{
    self->sdo_pending = false;
    canopen_master_enter(self, CANOPEN_MASTER_FAILED);
    canopen_master_log(self, "CiA 401 node %u: configuration failed; reset and retry in %.3f s",
                       (unsigned)self->cfg.node_id, (double)self->cfg.retry_us * 1e-6);
}

canopen_master_status_t canopen_master_init(canopen_master_t *self, const canopen_master_config_t *cfg,
                                            uint64_t now_us, tank_error_t *err)
{
    if (canopen_master_check_config(cfg, err) != CANOPEN_MASTER_OK) {
        return CANOPEN_MASTER_ERR_CONFIG;
    }
    memset(self, 0, sizeof *self);
    self->cfg = *cfg;
    self->now_us = now_us;
    self->n_sdo = canopen_master_sdo_sequence(cfg, self->sdo, CANOPEN_MASTER_SDO_MAX);
    if (self->n_sdo > CANOPEN_MASTER_SDO_MAX) {
        tank_error_set(err, "internal error: the start-up SDO sequence is longer than %u writes",
                       CANOPEN_MASTER_SDO_MAX);
        return CANOPEN_MASTER_ERR_CONFIG;
    }
    canopen_master_reset(self);
    tank_error_clear(err);
    return CANOPEN_MASTER_OK;
}

bool canopen_master_owns(const canopen_master_t *self, canid_t id)
{
    const canid_t node = self->cfg.node_id;
    return id == CANOPEN_EMCY_BASE + node || id == CANOPEN_TPDO1_BASE + node ||
           id == CANOPEN_SDO_TX_BASE + node || id == CANOPEN_HEARTBEAT_BASE + node;
}

size_t canopen_master_rx_ids(const canopen_master_t *self, canid_t *ids, size_t cap)
{
    const canid_t node = self->cfg.node_id;
    const canid_t all[4] = {CANOPEN_EMCY_BASE + node, CANOPEN_TPDO1_BASE + node, CANOPEN_SDO_TX_BASE + node,
                            CANOPEN_HEARTBEAT_BASE + node};
    for (size_t i = 0; i < 4u && i < cap; i++) {
        ids[i] = all[i];
    }
    return 4u;
}

int16_t canopen_master_flow_to_raw(const canopen_master_config_t *cfg, double flow_cm3s)
{
    const canopen_two_point_t p = {0.0, cfg->ao_raw_zero, cfg->ao_flow_full_cm3s, cfg->ao_raw_full};
    const double raw = round(canopen_two_point(&p, canopen_finite(flow_cm3s) ? flow_cm3s : 0.0));
    return (int16_t)fmin(fmax(raw, -32768.0), 32767.0);
}

double canopen_master_raw_to_ma(const canopen_master_config_t *cfg, int16_t raw)
{
    const canopen_two_point_t p = {cfg->ai_raw_4ma, CANOPEN_NE43_RANGE_LOW_MA, cfg->ai_raw_20ma,
                                   CANOPEN_NE43_RANGE_HIGH_MA};
    return canopen_two_point(&p, (double)raw);
}

double canopen_master_ma_to_level(const canopen_master_config_t *cfg, int sensor, double current_ma,
                                  uint8_t *flags)
{
    const canopen_two_point_t *cal = &cfg->level[sensor == 0 ? 0 : 1];
    uint8_t f = 0;
    double ma = current_ma;
    if (!(current_ma >= CANOPEN_NE43_FAIL_LOW_MA && current_ma <= CANOPEN_NE43_FAIL_HIGH_MA)) {
        /* NE 43: a failed transmitter (or a broken loop, 0 mA): nothing of the reading is used. */
        f |= RIG_LEVEL_SENSOR_FAULT;
        ma = current_ma > CANOPEN_NE43_FAIL_HIGH_MA ? CANOPEN_NE43_RANGE_HIGH_MA : CANOPEN_NE43_RANGE_LOW_MA;
    } else if (current_ma < CANOPEN_NE43_RANGE_LOW_MA) {
        f |= RIG_LEVEL_UNDER_RANGE;
        ma = CANOPEN_NE43_RANGE_LOW_MA;
    } else if (current_ma > CANOPEN_NE43_RANGE_HIGH_MA) {
        f |= RIG_LEVEL_OVER_RANGE;
        ma = CANOPEN_NE43_RANGE_HIGH_MA;
    }
    double level = canopen_two_point(cal, ma);
    if (level < 0.0) {
        level = 0.0;
        f |= RIG_LEVEL_UNDER_RANGE;
    } else if (level > RIG_LEVEL_MAX_CM) {
        level = RIG_LEVEL_MAX_CM;
        f |= RIG_LEVEL_OVER_RANGE;
    }
    *flags = f;
    return level;
}

static uint16_t canopen_u16(const uint8_t *p)
{
    return (uint16_t)(p[0] | (p[1] << 8));
}

static uint32_t canopen_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static void canopen_master_on_sdo(canopen_master_t *self, const struct can_frame *frame)
{
    if (frame->can_dlc != CANOPEN_SDO_DLC) {
        self->stats.bad_frames++;
        return;
    }
    if (self->state != CANOPEN_MASTER_CONFIGURING || !self->sdo_pending) {
        return; /* a late answer to an attempt that already ended */
    }
    const canopen_sdo_write_t *w = &self->sdo[self->sdo_next];
    const uint16_t index = canopen_u16(&frame->data[1]);
    const uint8_t sub = frame->data[3];
    if (index != w->index || sub != w->sub) {
        canopen_master_log(self,
                           "CiA 401 node %u: SDO answer for 0x%04X sub %u while 0x%04X sub %u was asked",
                           (unsigned)self->cfg.node_id, (unsigned)index, (unsigned)sub, (unsigned)w->index,
                           (unsigned)w->sub);
        self->stats.bad_frames++;
        canopen_master_fail(self);
        return;
    }
    if (frame->data[0] == CANOPEN_SDO_ABORT) {
        const uint32_t code = canopen_u32(&frame->data[4]);
        self->stats.sdo_aborts++;
        self->stats.last_abort_code = code;
        canopen_master_log(self, "CiA 401 node %u: SDO write 0x%04X sub %u = 0x%X refused: abort 0x%08X (%s)",
                           (unsigned)self->cfg.node_id, (unsigned)w->index, (unsigned)w->sub,
                           (unsigned)w->value, (unsigned)code, canopen_sdo_abort_text(code));
        canopen_master_fail(self);
        return;
    }
    if (frame->data[0] != CANOPEN_SDO_DOWNLOAD_CONFIRM) {
        canopen_master_log(self, "CiA 401 node %u: SDO write 0x%04X sub %u: unexpected answer 0x%02X",
                           (unsigned)self->cfg.node_id, (unsigned)w->index, (unsigned)w->sub,
                           (unsigned)frame->data[0]);
        self->stats.bad_frames++;
        canopen_master_fail(self);
        return;
    }
    self->stats.sdo_writes++;
    self->sdo_pending = false;
    self->sdo_next++;
    if (self->sdo_next < self->n_sdo) {
        canopen_master_send_sdo(self);
        return;
    }
    canopen_master_nmt(self, CANOPEN_NMT_CMD_START);
    self->stats.configurations++;
    /* The heartbeat consumer starts counting now. */
    self->have_heartbeat = true;
    self->heartbeat_us = self->now_us;
    canopen_master_enter(self, CANOPEN_MASTER_OPERATIONAL);
    canopen_master_log(self, "CiA 401 node %u: configured (%zu SDO writes), NMT start sent",
                       (unsigned)self->cfg.node_id, self->n_sdo);
}

static void canopen_master_on_heartbeat(canopen_master_t *self, const struct can_frame *frame,
                                        canopen_input_t *out)
{
    if (frame->can_dlc != 1u) {
        self->stats.bad_frames++;
        return;
    }
    const uint8_t state = frame->data[0] & 0x7Fu; /* bit 7: the node-guarding toggle */
    self->have_heartbeat = true;
    self->heartbeat_us = self->now_us;
    if (state == CANOPEN_NMT_BOOTUP) {
        if (self->state != CANOPEN_MASTER_RESETTING) {
            canopen_master_log(self, "CiA 401 node %u: boot-up while %s: configuring it again",
                               (unsigned)self->cfg.node_id, canopen_master_state_name(self->state));
        }
        canopen_master_configure(self);
    } else if (self->state == CANOPEN_MASTER_OPERATIONAL || self->state == CANOPEN_MASTER_LOST) {
        if (state == CANOPEN_NMT_OPERATIONAL) {
            if (self->state == CANOPEN_MASTER_LOST) {
                canopen_master_log(self, "CiA 401 node %u: heartbeat back (OPERATIONAL)",
                                   (unsigned)self->cfg.node_id);
                canopen_master_enter(self, CANOPEN_MASTER_OPERATIONAL);
            }
        } else if (canopen_elapsed(self->now_us, self->state_since_us) >
                   2u * 1000u * (uint64_t)self->cfg.heartbeat_ms) {
            /* (A heartbeat sent before the module took our NMT start may still say PRE-OPERATIONAL.) */
            canopen_master_log(self, "CiA 401 node %u: heartbeat says %s, expected OPERATIONAL: reset",
                               (unsigned)self->cfg.node_id, canopen_nmt_state_name(state));
            canopen_master_reset(self);
        }
    }
    out->kind = CANOPEN_INPUT_HEARTBEAT;
    out->nmt_state = state;
    out->fault = self->error_register != 0u;
}

static void canopen_master_on_emcy(canopen_master_t *self, const struct can_frame *frame,
                                   canopen_input_t *out)
{
    if (frame->can_dlc < 3u) {
        self->stats.bad_frames++;
        return;
    }
    self->stats.emcys++;
    out->kind = CANOPEN_INPUT_EMCY;
    out->emcy_code = canopen_u16(frame->data);
    out->error_register = frame->data[2];
    self->error_register = frame->data[2];
    canopen_master_log(
        self, "EMCY from CiA 401 node %u: code 0x%04X error register 0x%02X data %02X %02X %02X %02X %02X",
        (unsigned)self->cfg.node_id, (unsigned)out->emcy_code, (unsigned)out->error_register,
        (unsigned)frame->data[3], (unsigned)frame->data[4], (unsigned)frame->data[5],
        (unsigned)frame->data[6], (unsigned)frame->data[7]);
}

static void canopen_master_on_tpdo(canopen_master_t *self, const struct can_frame *frame,
                                   canopen_input_t *out)
{
    if (self->state != CANOPEN_MASTER_OPERATIONAL) {
        self->stats.tpdos_ignored++;
        return;
    }
    if (frame->can_dlc != CANOPEN_TPDO1_DLC) {
        self->stats.bad_frames++;
        out->kind = CANOPEN_INPUT_BAD_PDO;
        return;
    }
    self->stats.tpdos++;
    out->kind = CANOPEN_INPUT_PDO;
    for (int i = 0; i < 2; i++) {
        out->raw[i] = (int16_t)canopen_u16(&frame->data[2 * i]);
        out->current_ma[i] = canopen_master_raw_to_ma(&self->cfg, out->raw[i]);
        out->level_cm[i] =
            canopen_master_ma_to_level(&self->cfg, i, out->current_ma[i], &out->level_flags[i]);
    }
    const uint8_t di = frame->data[4];
    out->switch_state[0] = (di & CANOPEN_DI_SWITCH1) != 0u ? RIG_SWITCH_HEALTHY : RIG_SWITCH_TRIPPED;
    out->switch_state[1] = (di & CANOPEN_DI_SWITCH2) != 0u ? RIG_SWITCH_HEALTHY : RIG_SWITCH_TRIPPED;
    out->flow_cm3s = self->q_est_cm3s;
    out->pump_state = self->q_est_cm3s > 0.0 ? RIG_PUMP_RUNNING : RIG_PUMP_STOPPED;
    out->sync_echo = self->sync_counter;
}

void canopen_master_on_frame(canopen_master_t *self, const struct can_frame *frame, uint64_t now_us,
                             canopen_input_t *out)
{
    memset(out, 0, sizeof *out);
    self->now_us = now_us;
    if ((frame->can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG)) != 0u) {
        return;
    }
    const canid_t id = frame->can_id & CAN_SFF_MASK;
    const canid_t node = self->cfg.node_id;
    if (id == CANOPEN_TPDO1_BASE + node) {
        canopen_master_on_tpdo(self, frame, out);
    } else if (id == CANOPEN_SDO_TX_BASE + node) {
        canopen_master_on_sdo(self, frame);
    } else if (id == CANOPEN_HEARTBEAT_BASE + node) {
        canopen_master_on_heartbeat(self, frame, out);
    } else if (id == CANOPEN_EMCY_BASE + node) {
        canopen_master_on_emcy(self, frame, out);
    }
}

void canopen_master_tick(canopen_master_t *self, uint64_t now_us)
{
    self->now_us = now_us;
    const uint64_t in_state = canopen_elapsed(now_us, self->state_since_us);
    switch (self->state) {
    case CANOPEN_MASTER_RESETTING:
        if (in_state >= self->cfg.boot_wait_us) {
            canopen_master_log(self, "CiA 401 node %u: no boot-up within %.3f s: configuring anyway",
                               (unsigned)self->cfg.node_id, (double)self->cfg.boot_wait_us * 1e-6);
            canopen_master_configure(self);
        }
        break;
    case CANOPEN_MASTER_CONFIGURING:
        if (self->sdo_pending && canopen_elapsed(now_us, self->sdo_sent_us) >= self->cfg.sdo_timeout_us) {
            const canopen_sdo_write_t *w = &self->sdo[self->sdo_next];
            self->stats.sdo_timeouts++;
            canopen_master_log(self,
                               "CiA 401 node %u: no answer to the SDO write 0x%04X sub %u within %.3f s "
                               "(module absent, wrong node id or bit rate?)",
                               (unsigned)self->cfg.node_id, (unsigned)w->index, (unsigned)w->sub,
                               (double)self->cfg.sdo_timeout_us * 1e-6);
            canopen_master_fail(self);
        }
        break;
    case CANOPEN_MASTER_OPERATIONAL:
        if (canopen_elapsed(now_us, self->heartbeat_us) > self->cfg.heartbeat_timeout_us) {
            self->stats.heartbeat_losses++;
            canopen_master_enter(self, CANOPEN_MASTER_LOST);
            canopen_master_log(
                self,
                "CiA 401 node %u: heartbeat lost (none for more than %.3f s): its inputs are not "
                "used; the supervisor sees HB_PUMP, HB_LEVEL1, HB_LEVEL2 and HH_SWITCH",
                (unsigned)self->cfg.node_id, (double)self->cfg.heartbeat_timeout_us * 1e-6);
        }
        break;
    case CANOPEN_MASTER_LOST:
    case CANOPEN_MASTER_FAILED:
        /* A module that rebooted with its heartbeat off never speaks again by itself: reset it. */
        if (in_state >= self->cfg.retry_us) {
            canopen_master_reset(self);
        }
        break;
    }
}

void canopen_master_output(canopen_master_t *self, double flow_cm3s, bool enable)
{
    const bool running = self->state == CANOPEN_MASTER_OPERATIONAL;
    const double q = running && enable && canopen_finite(flow_cm3s) ? flow_cm3s : 0.0;
    self->q_cmd_cm3s = q;
    const double h = self->cfg.period_s;
    self->q_est_cm3s += h / (self->cfg.pump_lag_s + h) * (q - self->q_est_cm3s);
    /* A lost module may still hear us: it gets 0 flow, not the last command, until it is reset. */
    if (!running && self->state != CANOPEN_MASTER_LOST) {
        return;
    }
    const int16_t raw = canopen_master_flow_to_raw(&self->cfg, q);
    const uint8_t data[CANOPEN_RPDO1_DLC] = {(uint8_t)((uint16_t)raw & 0xFFu), (uint8_t)((uint16_t)raw >> 8)};
    canopen_master_queue(self, CANOPEN_RPDO1_BASE + self->cfg.node_id, data, CANOPEN_RPDO1_DLC);
}

void canopen_master_on_sync(canopen_master_t *self, uint8_t counter)
{
    self->sync_counter = counter;
}
