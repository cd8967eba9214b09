#include "plant_nmt.h"

#include <math.h>
#include <string.h>

plant_nmt_status_t plant_nmt_init(plant_nmt_t *self, const plant_nmt_config_t *cfg)
{
    memset(self, 0, sizeof(*self));
    if (!(cfg->heartbeat_s >= 0.001 && cfg->heartbeat_s <= 60.0)) {
        return PLANT_NMT_ERR_HEARTBEAT;
    }
    if (!(cfg->preop_s >= 0.0 && cfg->preop_s <= 60.0)) {
        return PLANT_NMT_ERR_PREOP;
    }
    self->cfg = *cfg;
    self->heartbeat_us = (uint64_t)llround(cfg->heartbeat_s * 1e6);
    self->preop_us = (uint64_t)llround(cfg->preop_s * 1e6);
    return PLANT_NMT_OK;
}

plant_nmt_state_t plant_nmt_state(const plant_nmt_t *self, uint64_t now_us)
{
    if (!self->booted) {
        return PLANT_NMT_BOOT;
    }
    return now_us >= self->preop_us ? PLANT_NMT_OPERATIONAL : PLANT_NMT_PRE_OPERATIONAL;
}

bool plant_nmt_heartbeat_due(plant_nmt_t *self, uint64_t now_us, bool silent, plant_nmt_state_t *state)
{
    const plant_nmt_state_t now_state = plant_nmt_state(self, now_us);
    const bool changed = self->booted && now_state != self->last_sent;
    if (now_us < self->next_heartbeat_us && !changed) {
        return false;
    }
    while (self->next_heartbeat_us <= now_us) {
        self->next_heartbeat_us += self->heartbeat_us;
    }
    self->last_sent = now_state;
    if (silent) {
        return false;
    }
    *state = now_state;
    self->booted = true;
    return true;
}

const char *plant_nmt_strerror(plant_nmt_status_t status)
{
    switch (status) {
    case PLANT_NMT_OK:
        return "ok";
    case PLANT_NMT_ERR_HEARTBEAT:
        return "heartbeat period must be in [0.001, 60] s";
    case PLANT_NMT_ERR_PREOP:
        return "pre-operational time must be in [0, 60] s";
    }
    return "unknown plant_nmt status";
}
