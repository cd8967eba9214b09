#include "bus_inject.h"

#include <math.h>
#include <string.h>

#include "e2e.h"
#include "tank_rig.h"

static const char *const bus_inject_names[] = {"flood", "garbage",      "duplicate",
                                               "forge", "error_frames", "bus_off"};
#define BUS_INJECT_KINDS (sizeof bus_inject_names / sizeof bus_inject_names[0])

/* The protected frames whose receivers garbage is aimed at. */
static const canid_t bus_inject_targets[] = {TANK_RIG_LEVEL1_FRAME_ID, TANK_RIG_LEVEL2_FRAME_ID,
                                             TANK_RIG_PUMP_FB_FRAME_ID, TANK_RIG_PUMP_CMD_FRAME_ID};

static uint64_t bus_inject_next(uint64_t *x)
{
    uint64_t z = (*x += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

/* Uniform integer in [0, n), n > 0. */
static unsigned bus_inject_below(uint64_t *x, unsigned n)
{
    return (unsigned)(bus_inject_next(x) % n);
}

void bus_inject_default_config(bus_inject_kind_t kind, bus_inject_config_t *cfg)
{
    memset(cfg, 0, sizeof(*cfg));
    cfg->kind = kind;
    cfg->period_s = 0.01;
    cfg->at_s = 10.0;
    cfg->duration_s = 10.0;
    cfg->rate_hz = kind == BUS_INJECT_FLOOD     ? BUS_INJECT_FLOOD_RATE_HZ
                   : kind == BUS_INJECT_GARBAGE ? 200.0
                                                : 100.0;
    cfg->flood_id = BUS_INJECT_FLOOD_ID;
    cfg->value_cm = kind == BUS_INJECT_DUPLICATE ? (double)NAN : 0.0;
    cfg->seed = 1;
}

bus_inject_status_t bus_inject_init(bus_inject_t *self, const bus_inject_config_t *cfg)
{
    memset(self, 0, sizeof(*self));
    if ((unsigned)cfg->kind >= BUS_INJECT_KINDS) {
        return BUS_INJECT_ERR_KIND;
    }
    if (!(cfg->period_s >= 0.0005 && cfg->period_s <= 1.0)) {
        return BUS_INJECT_ERR_PERIOD;
    }
    if (!(isfinite(cfg->at_s) && cfg->at_s >= 0.0 && isfinite(cfg->duration_s) && cfg->duration_s >= 0.0)) {
        return BUS_INJECT_ERR_TIME;
    }
    if (!(cfg->rate_hz > 0.0 && cfg->rate_hz <= 1e6) ||
        cfg->rate_hz * cfg->period_s > (double)BUS_INJECT_MAX_OUT) {
        return BUS_INJECT_ERR_RATE;
    }
    if (cfg->flood_id > CAN_SFF_MASK) {
        return BUS_INJECT_ERR_ID;
    }
    const bool copy = cfg->kind == BUS_INJECT_DUPLICATE && isnan(cfg->value_cm);
    if (!copy && !(cfg->value_cm >= 0.0 && cfg->value_cm <= RIG_LEVEL_MAX_CM)) {
        return BUS_INJECT_ERR_VALUE;
    }
    self->cfg = *cfg;
    self->rng = cfg->seed;
    rig_tx_init(&self->tx);
    return BUS_INJECT_OK;
}

double bus_inject_time_s(const bus_inject_t *self)
{
    return (double)self->periods * self->cfg.period_s;
}

/* Half a period of slack: t = n * period is compared without rounding trouble. */
static bool bus_inject_active(const bus_inject_t *self)
{
    const double t = bus_inject_time_s(self);
    const double eps = 0.5 * self->cfg.period_s;
    return self->have_sync && t > self->cfg.at_s - eps && t < self->cfg.at_s + self->cfg.duration_s - eps;
}

bool bus_inject_finished(const bus_inject_t *self)
{
    if (self->cfg.kind == BUS_INJECT_BUS_OFF) {
        return self->link_done;
    }
    return self->have_sync &&
           bus_inject_time_s(self) >= self->cfg.at_s + self->cfg.duration_s - 0.5 * self->cfg.period_s;
}

static void bus_inject_error_frame(struct can_frame *f, canid_t cls)
{
    memset(f, 0, sizeof(*f));
    f->can_id = CAN_ERR_FLAG | cls;
    f->can_dlc = CAN_ERR_DLC;
    if ((cls & CAN_ERR_PROT) != 0u) {
        f->data[2] = CAN_ERR_PROT_BIT;
        f->data[3] = CAN_ERR_PROT_LOC_DATA;
    }
}

void bus_inject_restarted_frame(struct can_frame *out)
{
    bus_inject_error_frame(out, CAN_ERR_RESTARTED);
}

/* A frame the E2E check cannot accept: right ID, and a wrong DLC or a wrong CRC. */
static void bus_inject_garbage_frame(bus_inject_t *self, struct can_frame *f)
{
    memset(f, 0, sizeof(*f));
    const bool aimed = bus_inject_below(&self->rng, 2u) == 0u;
    const canid_t id =
        aimed ? bus_inject_targets[bus_inject_below(
                    &self->rng, (unsigned)(sizeof bus_inject_targets / sizeof bus_inject_targets[0]))]
              : (canid_t)bus_inject_below(&self->rng, CAN_SFF_MASK + 1u);
    f->can_id = id == TANK_RIG_SYNC_FRAME_ID ? id + 1u : id;
    const rig_frame_info_t *info = rig_frame_info(f->can_id);
    const uint64_t bits = bus_inject_next(&self->rng);
    memcpy(f->data, &bits, sizeof f->data);
    f->can_dlc = (uint8_t)bus_inject_below(&self->rng, CAN_MAX_DLEN + 1u);
    if (aimed && info != NULL && f->can_dlc == info->dlc && bus_inject_below(&self->rng, 2u) == 0u) {
        f->can_dlc = (uint8_t)(info->dlc - 1u); /* half of the aimed frames: wrong DLC for sure */
    }
    if (info != NULL && info->e2e && f->can_dlc >= 1u) {
        const uint8_t good = e2e_payload_crc((uint16_t)f->can_id, f->data, f->can_dlc);
        if (f->data[0] == good) {
            f->data[0] = (uint8_t)(good ^ 0x5Au);
        }
    }
}

/* FORGE and DUPLICATE: the frame that follows a genuine LEVEL2. */
static size_t bus_inject_level2(bus_inject_t *self, const struct can_frame *in, struct can_frame *out,
                                size_t cap)
{
    rig_msg_t genuine;
    if (cap == 0u || rig_decode(in, &genuine) != RIG_OK) {
        return 0;
    }
    rig_msg_t m;
    memset(&m, 0, sizeof(m));
    m.kind = RIG_MSG_LEVEL;
    m.node = RIG_NODE_LEVEL2;
    if (self->cfg.kind == BUS_INJECT_FORGE) {
        m.level.level_cm = self->cfg.value_cm;
        m.level.status = 0;
        (void)rig_tx_set_counter(&self->tx, in->can_id,
                                 (uint8_t)((genuine.e2e_counter + 1u) % (E2E_COUNTER_MAX + 1u)));
    } else {
        m.level.level_cm = isnan(self->cfg.value_cm) ? genuine.level.level_cm : self->cfg.value_cm;
        m.level.status = genuine.level.status;
    }
    return rig_encode(&m, &self->tx, &out[0], NULL) == RIG_OK ? 1u : 0u;
}

/* The periodic kinds (FLOOD, GARBAGE, ERROR_FRAMES): the frames owed for one period. */
static size_t bus_inject_periodic(bus_inject_t *self, struct can_frame *out, size_t cap)
{
    _Static_assert(sizeof(((struct can_frame *)0)->data) == sizeof(uint64_t), "8 data bytes");
    self->owed += self->cfg.rate_hz * self->cfg.period_s;
    size_t n = 0;
    while (self->owed >= 1.0 && n < cap) {
        struct can_frame *f = &out[n++];
        self->owed -= 1.0;
        if (self->cfg.kind == BUS_INJECT_GARBAGE) {
            bus_inject_garbage_frame(self, f);
        } else if (self->cfg.kind == BUS_INJECT_ERROR_FRAMES) {
            bus_inject_error_frame(f, CAN_ERR_PROT | CAN_ERR_BUSERROR);
        } else {
            /* A babbling node repeats one frame; a running number tells the copies apart in bus.log. */
            memset(f, 0, sizeof(*f));
            f->can_id = self->cfg.flood_id;
            f->can_dlc = CAN_MAX_DLEN;
            memcpy(f->data, &self->sent, sizeof f->data);
        }
        ++self->sent;
    }
    /* Frames the caller had no room for are not carried into the next period. */
    if (self->owed >= 1.0) {
        self->owed = fmod(self->owed, 1.0);
    }
    return n;
}

size_t bus_inject_on_frame(bus_inject_t *self, const struct can_frame *in, struct can_frame *out, size_t cap,
                           bus_inject_link_t *link)
{
    *link = BUS_INJECT_LINK_KEEP;
    if ((in->can_id & (CAN_ERR_FLAG | CAN_RTR_FLAG)) != 0u) {
        return 0;
    }
    const canid_t id = in->can_id & CAN_SFF_MASK;
    if (id == TANK_RIG_SYNC_FRAME_ID && in->can_dlc >= 1u) {
        if (self->have_sync) {
            self->periods += (uint8_t)(in->data[0] - self->last_sync);
        } else {
            self->periods = in->data[0];
            self->have_sync = true;
        }
        self->last_sync = in->data[0];
        if (!bus_inject_active(self)) {
            return 0;
        }
        switch (self->cfg.kind) {
        case BUS_INJECT_FLOOD:
        case BUS_INJECT_GARBAGE:
        case BUS_INJECT_ERROR_FRAMES:
            return bus_inject_periodic(self, out, cap);
        case BUS_INJECT_BUS_OFF:
            if (self->link_done || cap == 0u) {
                return 0;
            }
            self->link_done = true;
            bus_inject_error_frame(&out[0], CAN_ERR_BUSOFF);
            *link = BUS_INJECT_LINK_DOWN;
            ++self->sent;
            return 1;
        case BUS_INJECT_DUPLICATE:
        case BUS_INJECT_FORGE:
            return 0;
        }
        return 0;
    }
    if (id == TANK_RIG_LEVEL2_FRAME_ID && bus_inject_active(self) &&
        (self->cfg.kind == BUS_INJECT_FORGE || self->cfg.kind == BUS_INJECT_DUPLICATE)) {
        const size_t n = bus_inject_level2(self, in, out, cap);
        self->sent += n;
        return n;
    }
    return 0;
}

const char *bus_inject_kind_name(bus_inject_kind_t kind)
{
    return (unsigned)kind < BUS_INJECT_KINDS ? bus_inject_names[kind] : NULL;
}

bool bus_inject_kind_from_name(const char *name, bus_inject_kind_t *kind)
{
    for (size_t i = 0; i < BUS_INJECT_KINDS; ++i) {
        if (strcmp(name, bus_inject_names[i]) == 0) {
            *kind = (bus_inject_kind_t)i;
            return true;
        }
    }
    return false;
}

const char *bus_inject_strerror(bus_inject_status_t status)
{
    switch (status) {
    case BUS_INJECT_OK:
        return "ok";
    case BUS_INJECT_ERR_KIND:
        return "unknown fault; allowed: flood, garbage, duplicate, forge, error_frames, bus_off";
    case BUS_INJECT_ERR_PERIOD:
        return "controller period must be in [0.0005, 1] s";
    case BUS_INJECT_ERR_TIME:
        return "start and duration must be finite and >= 0 s";
    case BUS_INJECT_ERR_RATE:
        return "rate must be in (0, 1e6] frames/s and at most 256 frames per period";
    case BUS_INJECT_ERR_ID:
        return "flood ID must be a standard 11-bit ID (0..0x7FF)";
    case BUS_INJECT_ERR_VALUE:
        return "level must be in 0..50 cm";
    }
    return "unknown bus_inject status";
}
