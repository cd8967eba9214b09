#include "cia401_node.h"

#include <math.h>
#include <string.h>

#include "cia401_scaling.h"

/* CiA 301 values (the emulator does not include the controller's master). */
#define NMT_ID 0x000u
#define SYNC_ID 0x080u
#define EMCY_BASE 0x080u
#define TPDO1_BASE 0x180u
#define RPDO1_BASE 0x200u
#define SDO_TX_BASE 0x580u
#define SDO_RX_BASE 0x600u
#define HEARTBEAT_BASE 0x700u
#define NMT_BOOTUP 0x00u
#define NMT_STOPPED 0x04u
#define NMT_OPERATIONAL 0x05u
#define NMT_PRE_OPERATIONAL 0x7Fu
#define COB_INVALID 0x80000000u
#define DEVICE_TYPE 0x000D0191u /* profile 401; additional information: DI, AI, AO */
#define ERR_REG_GENERIC 0x01u
#define ERR_REG_COMMUNICATION 0x10u
#define EMCY_NO_ERROR 0x0000u
#define EMCY_HARDWARE 0x5000u
#define EMCY_HEARTBEAT 0x8130u
/* SDO abort codes (CiA 301 table 22). */
#define ABORT_COMMAND 0x05040001u
#define ABORT_READ_ONLY 0x06010002u
#define ABORT_NO_OBJECT 0x06020000u
#define ABORT_NOT_MAPPABLE 0x06040041u
#define ABORT_PDO_LENGTH 0x06040042u
#define ABORT_LENGTH 0x06070010u
#define ABORT_NO_SUB 0x06090011u
#define ABORT_VALUE 0x06090030u
#define ABORT_STATE 0x08000022u
/* NAMUR NE 43 failure limits, mA. */
#define NE43_FAIL_LOW_MA 3.6
#define NE43_FAIL_HIGH_MA 21.0

#define MAP(index, sub, bits) (((uint32_t)(index) << 16) | ((uint32_t)(sub) << 8) | (uint32_t)(bits))

static double cia401_line(double x1, double y1, double x2, double y2, double x)
{
    return y1 + (x - x1) * (y2 - y1) / (x2 - x1);
}

static int16_t cia401_int16(double x)
{
    return (int16_t)fmin(fmax(round(x), -32768.0), 32767.0);
}

cia401_node_status_t cia401_node_init(cia401_node_t *self, const cia401_node_config_t *cfg)
{
    memset(self, 0, sizeof *self);
    if (cfg->node_id < 1u || cfg->node_id > 127u ||
        cia401_scaling_check(cfg->ai_raw_4ma, cfg->ai_raw_20ma, cfg->ao_raw_zero, cfg->ao_raw_full, NULL) !=
            CIA401_SCALING_OK ||
        !(cfg->ao_flow_full_cm3s > 0.0)) {
        return CIA401_NODE_ERR_CONFIG;
    }
    self->cfg = *cfg;
    return CIA401_NODE_OK;
}

static void cia401_queue(cia401_node_t *self, canid_t id, const uint8_t *data, uint8_t dlc)
{
    if (self->tx_len == CIA401_NODE_TXQ) {
        self->stats.tx_dropped++;
        return;
    }
    struct can_frame *f = &self->txq[(self->tx_head + self->tx_len) % CIA401_NODE_TXQ];
    memset(f, 0, sizeof *f);
    f->can_id = id;
    f->can_dlc = dlc;
    memcpy(f->data, data, dlc);
    self->tx_len++;
}

bool cia401_node_pop(cia401_node_t *self, struct can_frame *out)
{
    if (self->tx_len == 0u) {
        return false;
    }
    *out = self->txq[self->tx_head];
    self->tx_head = (self->tx_head + 1u) % CIA401_NODE_TXQ;
    self->tx_len--;
    return true;
}

size_t cia401_node_rx_ids(uint8_t node_id, uint8_t master_node, canid_t *ids, size_t cap)
{
    const canid_t all[5] = {NMT_ID, SYNC_ID, RPDO1_BASE + node_id, SDO_RX_BASE + node_id,
                            HEARTBEAT_BASE + master_node};
    for (size_t i = 0; i < 5u && i < cap; i++) {
        ids[i] = all[i];
    }
    return 5u;
}

int16_t cia401_node_raw_of_ma(const cia401_node_config_t *cfg, double current_ma)
{
    return cia401_int16(cia401_line(4.0, cfg->ai_raw_4ma, 20.0, cfg->ai_raw_20ma, current_ma));
}

static int16_t cia401_raw_of_flow(const cia401_node_config_t *cfg, double flow_cm3s)
{
    return cia401_int16(
        cia401_line(0.0, cfg->ao_raw_zero, cfg->ao_flow_full_cm3s, cfg->ao_raw_full, flow_cm3s));
}

double cia401_node_flow_cm3s(const cia401_node_t *self)
{
    const cia401_node_config_t *c = &self->cfg;
    const double q = cia401_line(c->ao_raw_zero, 0.0, c->ao_raw_full, c->ao_flow_full_cm3s, (double)self->ao);
    return q > 0.0 ? q : 0.0;
}

static void cia401_emcy(cia401_node_t *self, uint16_t code, uint8_t info)
{
    const uint8_t data[8] = {
        (uint8_t)(code & 0xFFu), (uint8_t)(code >> 8), self->error_register, info, 0, 0, 0, 0};
    cia401_queue(self, EMCY_BASE + self->cfg.node_id, data, 8u);
}

/* Communication objects (0x1000..0x1FFF) to their power-on values. */
static void cia401_reset_communication(cia401_node_t *self)
{
    const canid_t node = self->cfg.node_id;
    self->heartbeat_ms = 0;
    self->consumer = 0;
    self->consumer_seen = false;
    self->consumer_timed_out = false;
    self->tpdo = (cia401_node_pdo_t){.cob = TPDO1_BASE + node, .type = 255u};
    self->rpdo = (cia401_node_pdo_t){.cob = RPDO1_BASE + node, .type = 255u};
    self->ao_pending = false;
    self->sync_seen = 0;
    self->error_register = 0;
    const uint8_t bootup = NMT_BOOTUP;
    cia401_queue(self, HEARTBEAT_BASE + node, &bootup, 1u);
    self->nmt_state = NMT_PRE_OPERATIONAL;
}

static void cia401_reset_application(cia401_node_t *self)
{
    self->ao = cia401_raw_of_flow(&self->cfg, 0.0);
    self->ao_error_mode = 1u;
    self->ao_error_value = self->ao;
}

void cia401_node_boot(cia401_node_t *self, uint64_t now_us)
{
    self->now_us = now_us;
    cia401_reset_application(self);
    cia401_reset_communication(self);
}

static uint32_t cia401_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static void cia401_sdo_answer(cia401_node_t *self, uint8_t cmd, uint16_t index, uint8_t sub, uint32_t value)
{
    const uint8_t data[8] = {cmd,
                             (uint8_t)(index & 0xFFu),
                             (uint8_t)(index >> 8),
                             sub,
                             (uint8_t)value,
                             (uint8_t)(value >> 8),
                             (uint8_t)(value >> 16),
                             (uint8_t)(value >> 24)};
    cia401_queue(self, SDO_TX_BASE + self->cfg.node_id, data, 8u);
}

static void cia401_abort(cia401_node_t *self, uint16_t index, uint8_t sub, uint32_t code)
{
    self->stats.sdo_aborts++;
    self->stats.last_abort_code = code;
    cia401_sdo_answer(self, 0x80u, index, sub, code);
}

static bool cia401_mappable(bool tpdo, uint32_t entry)
{
    if (tpdo) {
        return entry == MAP(0x6401, 1, 16) || entry == MAP(0x6401, 2, 16) || entry == MAP(0x6000, 1, 8);
    }
    return entry == MAP(0x6411, 1, 16);
}

/* A write to a PDO's communication (0x1400/0x1800) or mapping (0x1600/0x1A00) object: 0 or an abort code. */
static uint32_t cia401_write_pdo(cia401_node_t *self, cia401_node_pdo_t *pdo, bool tpdo, bool mapping,
                                 uint8_t sub, unsigned size, uint32_t value)
{
    const bool valid = (pdo->cob & COB_INVALID) == 0u;
    if (!mapping) {
        if (sub == 1u) {
            const canid_t def = (tpdo ? TPDO1_BASE : RPDO1_BASE) + self->cfg.node_id;
            if (size != 4u) {
                return ABORT_LENGTH;
            }
            /* Only the predefined COB-ID; a valid PDO's COB-ID cannot change (CiA 301 7.5.2.35). */
            if ((value & ~COB_INVALID) != def ||
                (valid && (value & COB_INVALID) == 0u && value != pdo->cob)) {
                return ABORT_VALUE;
            }
            pdo->cob = value;
            return 0;
        }
        if (sub == 2u) {
            if (size != 1u) {
                return ABORT_LENGTH;
            }
            if (value > 240u && value < 254u) {
                return ABORT_VALUE;
            }
            pdo->type = (uint8_t)value;
            return 0;
        }
        return ABORT_NO_SUB;
    }
    if (valid) {
        return ABORT_STATE; /* the mapping changes only while the PDO is not valid */
    }
    if (sub == 0u) {
        if (size != 1u) {
            return ABORT_LENGTH;
        }
        if (value > CIA401_NODE_MAP_MAX) {
            return ABORT_VALUE;
        }
        unsigned bits = 0;
        for (unsigned i = 0; i < value; i++) {
            if (!cia401_mappable(tpdo, pdo->map[i])) {
                return ABORT_NOT_MAPPABLE;
            }
            bits += pdo->map[i] & 0xFFu;
        }
        if (bits > 64u) {
            return ABORT_PDO_LENGTH;
        }
        pdo->count = (uint8_t)value;
        return 0;
    }
    if (sub > CIA401_NODE_MAP_MAX) {
        return ABORT_NO_SUB;
    }
    if (size != 4u) {
        return ABORT_LENGTH;
    }
    if (pdo->count != 0u) {
        return ABORT_STATE; /* entries change only while sub 0 is 0 */
    }
    if (!cia401_mappable(tpdo, value)) {
        return ABORT_NOT_MAPPABLE;
    }
    pdo->map[sub - 1u] = value;
    return 0;
}

/* An expedited download: 0 when taken, else the abort code. */
static uint32_t cia401_write(cia401_node_t *self, uint16_t index, uint8_t sub, unsigned size, uint32_t value)
{
    switch (index) {
    case 0x1000:
    case 0x1001:
    case 0x1018:
    case 0x6000:
    case 0x6401:
        return ABORT_READ_ONLY;
    case 0x1016:
        if (sub != 1u) {
            return ABORT_NO_SUB;
        }
        if (size != 4u) {
            return ABORT_LENGTH;
        }
        self->consumer = value;
        self->consumer_seen = false;
        self->consumer_timed_out = false;
        return 0;
    case 0x1017:
        if (sub != 0u) {
            return ABORT_NO_SUB;
        }
        if (size != 2u) {
            return ABORT_LENGTH;
        }
        self->heartbeat_ms = (uint16_t)value;
        self->next_heartbeat_us = self->now_us + 1000u * (uint64_t)self->heartbeat_ms;
        return 0;
    case 0x1400:
        return cia401_write_pdo(self, &self->rpdo, false, false, sub, size, value);
    case 0x1600:
        return cia401_write_pdo(self, &self->rpdo, false, true, sub, size, value);
    case 0x1800:
        return cia401_write_pdo(self, &self->tpdo, true, false, sub, size, value);
    case 0x1A00:
        return cia401_write_pdo(self, &self->tpdo, true, true, sub, size, value);
    case 0x6411:
        if (sub != 1u) {
            return ABORT_NO_SUB;
        }
        if (size != 2u) {
            return ABORT_LENGTH;
        }
        self->ao = (int16_t)(uint16_t)value;
        return 0;
    case 0x6443:
        if (sub != 1u) {
            return ABORT_NO_SUB;
        }
        if (size != 1u) {
            return ABORT_LENGTH;
        }
        self->ao_error_mode = (uint8_t)value;
        return 0;
    case 0x6444:
        if (sub != 1u) {
            return ABORT_NO_SUB;
        }
        if (size != 4u) {
            return ABORT_LENGTH;
        }
        self->ao_error_value = (int32_t)value;
        return 0;
    default:
        return ABORT_NO_OBJECT;
    }
}

/* An expedited upload: 0 with *value and *size, else the abort code. */
static uint32_t cia401_read(const cia401_node_t *self, uint16_t index, uint8_t sub, uint32_t *value,
                            unsigned *size)
{
    *size = 4u;
    switch (index) {
    case 0x1000:
        *value = DEVICE_TYPE;
        return sub == 0u ? 0u : ABORT_NO_SUB;
    case 0x1001:
        *value = self->error_register;
        *size = 1u;
        return sub == 0u ? 0u : ABORT_NO_SUB;
    case 0x1017:
        *value = self->heartbeat_ms;
        *size = 2u;
        return sub == 0u ? 0u : ABORT_NO_SUB;
    case 0x1018: {
        const uint32_t identity[5] = {4u, CIA401_NODE_VENDOR_ID, CIA401_NODE_PRODUCT_CODE,
                                      CIA401_NODE_REVISION, CIA401_NODE_SERIAL_BASE + self->cfg.node_id};
        if (sub > 4u) {
            return ABORT_NO_SUB;
        }
        *value = identity[sub];
        *size = sub == 0u ? 1u : 4u;
        return 0;
    }
    case 0x6401:
        if (sub < 1u || sub > 2u) {
            return ABORT_NO_SUB;
        }
        *value = (uint16_t)self->ai[sub - 1u];
        *size = 2u;
        return 0;
    case 0x6000:
        *value = self->di;
        *size = 1u;
        return sub == 1u ? 0u : ABORT_NO_SUB;
    case 0x6411:
        *value = (uint16_t)self->ao;
        *size = 2u;
        return sub == 1u ? 0u : ABORT_NO_SUB;
    default:
        return ABORT_NO_OBJECT;
    }
}

static void cia401_on_sdo(cia401_node_t *self, const struct can_frame *frame)
{
    if (frame->can_dlc != 8u || self->nmt_state == NMT_STOPPED) {
        return;
    }
    const uint8_t cmd = frame->data[0];
    const uint16_t index = (uint16_t)(frame->data[1] | (frame->data[2] << 8));
    const uint8_t sub = frame->data[3];
    if ((cmd & 0xE0u) == 0x20u) {
        if ((cmd & 0x03u) != 0x03u) {
            cia401_abort(self, index, sub, ABORT_COMMAND); /* only expedited transfers with a size */
            return;
        }
        const unsigned size = 4u - ((cmd >> 2) & 0x03u);
        uint32_t value = cia401_u32(&frame->data[4]);
        if (size < 4u) {
            value &= (1u << (8u * size)) - 1u;
        }
        const uint32_t code = cia401_write(self, index, sub, size, value);
        if (code != 0u) {
            cia401_abort(self, index, sub, code);
            return;
        }
        self->stats.sdo_writes++;
        cia401_sdo_answer(self, 0x60u, index, sub, 0u);
        return;
    }
    if ((cmd & 0xE0u) == 0x40u) {
        uint32_t value = 0;
        unsigned size = 0;
        const uint32_t code = cia401_read(self, index, sub, &value, &size);
        if (code != 0u) {
            cia401_abort(self, index, sub, code);
            return;
        }
        self->stats.sdo_reads++;
        cia401_sdo_answer(self, (uint8_t)(0x43u | ((4u - size) << 2)), index, sub, value);
        return;
    }
    cia401_abort(self, index, sub, ABORT_COMMAND);
}

static void cia401_on_nmt(cia401_node_t *self, const struct can_frame *frame)
{
    if (frame->can_dlc != 2u || (frame->data[1] != 0u && frame->data[1] != self->cfg.node_id)) {
        return;
    }
    self->stats.nmt_commands++;
    switch (frame->data[0]) {
    case 0x01u:
        self->nmt_state = NMT_OPERATIONAL;
        self->sync_seen = 0;
        break;
    case 0x02u:
        self->nmt_state = NMT_STOPPED;
        break;
    case 0x80u:
        self->nmt_state = NMT_PRE_OPERATIONAL;
        break;
    case 0x81u:
        cia401_reset_application(self);
        cia401_reset_communication(self);
        break;
    case 0x82u:
        cia401_reset_communication(self);
        break;
    default:
        break;
    }
}

static void cia401_on_rpdo(cia401_node_t *self, const struct can_frame *frame)
{
    const cia401_node_pdo_t *p = &self->rpdo;
    if (self->nmt_state != NMT_OPERATIONAL || (p->cob & COB_INVALID) != 0u || p->count == 0u ||
        frame->can_dlc < 2u) {
        return;
    }
    self->stats.rpdos++;
    const int16_t raw = (int16_t)(uint16_t)(frame->data[0] | (frame->data[1] << 8));
    if (p->type <= 240u) {
        self->ao_next = raw;
        self->ao_pending = true;
    } else {
        self->ao = raw;
    }
}

cia401_node_frame_t cia401_node_on_frame(cia401_node_t *self, const struct can_frame *frame, uint64_t now_us)
{
    self->now_us = now_us;
    if ((frame->can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG)) != 0u) {
        return CIA401_NODE_FRAME_OTHER;
    }
    const canid_t id = frame->can_id & CAN_SFF_MASK;
    const canid_t node = self->cfg.node_id;
    if (id == SYNC_ID) {
        return CIA401_NODE_FRAME_SYNC;
    }
    if (id == NMT_ID) {
        cia401_on_nmt(self, frame);
    } else if (id == SDO_RX_BASE + node) {
        cia401_on_sdo(self, frame);
    } else if (id == RPDO1_BASE + node) {
        cia401_on_rpdo(self, frame);
    } else if (self->consumer != 0u && id == HEARTBEAT_BASE + ((self->consumer >> 16) & 0x7Fu)) {
        self->consumer_seen = true;
        self->consumer_last_us = now_us;
        if (self->consumer_timed_out) {
            self->consumer_timed_out = false;
            self->error_register &= (uint8_t)~ERR_REG_COMMUNICATION;
            cia401_emcy(self, EMCY_NO_ERROR, 0u);
        }
    }
    return CIA401_NODE_FRAME_OTHER;
}

void cia401_node_set_inputs(cia401_node_t *self, const double current_ma[2], uint8_t di)
{
    uint8_t failed = 0;
    for (unsigned i = 0; i < 2u; i++) {
        self->ai[i] = cia401_node_raw_of_ma(&self->cfg, current_ma[i]);
        if (!(current_ma[i] >= NE43_FAIL_LOW_MA && current_ma[i] <= NE43_FAIL_HIGH_MA)) {
            failed |= (uint8_t)(1u << i);
        }
    }
    self->di = di;
    if (failed != self->failed_inputs) {
        self->failed_inputs = failed;
        if (failed != 0u) {
            self->error_register |= ERR_REG_GENERIC;
        } else {
            self->error_register &= (uint8_t)~ERR_REG_GENERIC;
        }
        cia401_emcy(self, failed != 0u ? EMCY_HARDWARE : EMCY_NO_ERROR, failed);
    }
}

void cia401_node_tick(cia401_node_t *self, uint64_t now_us)
{
    self->now_us = now_us;
    if (self->heartbeat_ms > 0u && self->nmt_state != NMT_BOOTUP && now_us >= self->next_heartbeat_us) {
        const uint8_t state = self->nmt_state;
        cia401_queue(self, HEARTBEAT_BASE + self->cfg.node_id, &state, 1u);
        while (self->next_heartbeat_us <= now_us) {
            self->next_heartbeat_us += 1000u * (uint64_t)self->heartbeat_ms;
        }
    }
    const uint64_t consumer_us = 1000u * (uint64_t)(self->consumer & 0xFFFFu);
    if (consumer_us > 0u && self->consumer_seen && !self->consumer_timed_out &&
        now_us - self->consumer_last_us > consumer_us) {
        /* The master is gone: the drive's reference goes to the error value (0x6443 / 0x6444). */
        self->consumer_timed_out = true;
        self->stats.consumer_timeouts++;
        if (self->ao_error_mode == 1u) {
            self->ao = cia401_int16((double)self->ao_error_value);
            self->ao_pending = false;
        }
        self->error_register |= ERR_REG_COMMUNICATION;
        cia401_emcy(self, EMCY_HEARTBEAT, (uint8_t)((self->consumer >> 16) & 0x7Fu));
    }
}

void cia401_node_apply_sync_output(cia401_node_t *self)
{
    if (self->ao_pending) {
        self->ao = self->ao_next;
        self->ao_pending = false;
    }
}

void cia401_node_sync(cia401_node_t *self)
{
    cia401_node_pdo_t *p = &self->tpdo;
    if (self->nmt_state != NMT_OPERATIONAL || (p->cob & COB_INVALID) != 0u || p->count == 0u ||
        p->type > 240u) {
        return;
    }
    self->sync_seen++;
    if (self->sync_seen < (p->type == 0u ? 1u : p->type)) {
        return;
    }
    self->sync_seen = 0;
    uint8_t data[8] = {0};
    unsigned len = 0;
    for (unsigned i = 0; i < p->count; i++) {
        const uint32_t e = p->map[i];
        if (e == MAP(0x6000, 1, 8)) {
            data[len++] = self->di;
        } else {
            const uint16_t v = (uint16_t)self->ai[((e >> 8) & 0xFFu) - 1u];
            data[len++] = (uint8_t)(v & 0xFFu);
            data[len++] = (uint8_t)(v >> 8);
        }
    }
    self->stats.tpdos++;
    cia401_queue(self, p->cob & CAN_SFF_MASK, data, (uint8_t)len);
}
