#include "level_switch.h"

#include <math.h>
#include <string.h>

level_switch_status_t level_switch_init(level_switch_t *self, const level_switch_config_t *cfg)
{
    memset(self, 0, sizeof(*self));
    for (unsigned i = 0; i < 2u; ++i) {
        if (!(cfg->trip_cm[i] > 0.0 && cfg->trip_cm[i] <= 50.0)) {
            return LEVEL_SWITCH_ERR_TRIP;
        }
    }
    if (!(cfg->hysteresis_cm >= 0.0 && cfg->hysteresis_cm <= 10.0 && cfg->hysteresis_cm < cfg->trip_cm[0] &&
          cfg->hysteresis_cm < cfg->trip_cm[1])) {
        return LEVEL_SWITCH_ERR_HYSTERESIS;
    }
    if (!(cfg->debounce_s >= 0.0 && cfg->debounce_s <= 10.0)) {
        return LEVEL_SWITCH_ERR_DEBOUNCE;
    }
    self->cfg = *cfg;
    self->debounce_us = (uint64_t)llround(cfg->debounce_s * 1e6);
    return LEVEL_SWITCH_OK;
}

void level_switch_step(level_switch_t *self, uint64_t now_us, const double true_level_cm[2])
{
    for (unsigned i = 0; i < 2u; ++i) {
        const double h = true_level_cm[i];
        /* A NaN level asks for neither state: the switch keeps what it has. */
        const bool wants_change =
            self->tripped[i] ? h < self->cfg.trip_cm[i] - self->cfg.hysteresis_cm : h >= self->cfg.trip_cm[i];
        if (!wants_change) {
            self->changing[i] = false;
            continue;
        }
        if (!self->changing[i]) {
            self->changing[i] = true;
            self->change_since_us[i] = now_us;
        }
        if (now_us >= self->change_since_us[i] && now_us - self->change_since_us[i] >= self->debounce_us) {
            self->tripped[i] = !self->tripped[i];
            self->changing[i] = false;
            if (self->tripped[i]) {
                ++self->trips[i];
            }
        }
    }
}

level_switch_status_t level_switch_set_fault(level_switch_t *self, unsigned tank, level_switch_fault_t fault)
{
    if (tank > 1u) {
        return LEVEL_SWITCH_ERR_FAULT;
    }
    switch (fault) {
    case LEVEL_SWITCH_FAULT_NONE:
    case LEVEL_SWITCH_FAULT_STUCK_HEALTHY:
    case LEVEL_SWITCH_FAULT_SPURIOUS_TRIP:
    case LEVEL_SWITCH_FAULT_WIRE_BREAK:
        self->fault[tank] = fault;
        return LEVEL_SWITCH_OK;
    }
    return LEVEL_SWITCH_ERR_FAULT;
}

void level_switch_set_dead(level_switch_t *self, bool dead)
{
    self->dead = dead;
}

bool level_switch_dead(const level_switch_t *self)
{
    return self->dead;
}

level_switch_state_t level_switch_state(const level_switch_t *self, unsigned tank)
{
    if (tank > 1u) {
        return LEVEL_SWITCH_HEALTHY;
    }
    switch (self->fault[tank]) {
    case LEVEL_SWITCH_FAULT_STUCK_HEALTHY:
        return LEVEL_SWITCH_HEALTHY;
    case LEVEL_SWITCH_FAULT_SPURIOUS_TRIP:
        return LEVEL_SWITCH_TRIPPED;
    case LEVEL_SWITCH_FAULT_WIRE_BREAK:
        return LEVEL_SWITCH_FAULT;
    case LEVEL_SWITCH_FAULT_NONE:
        break;
    }
    return self->tripped[tank] ? LEVEL_SWITCH_TRIPPED : LEVEL_SWITCH_HEALTHY;
}

bool level_switch_trip_output(const level_switch_t *self)
{
    /* The contacts are in series in the drive's enable loop: any switch not HEALTHY opens it. */
    return level_switch_state(self, 0) != LEVEL_SWITCH_HEALTHY ||
           level_switch_state(self, 1) != LEVEL_SWITCH_HEALTHY;
}

const char *level_switch_fault_name(level_switch_fault_t fault)
{
    switch (fault) {
    case LEVEL_SWITCH_FAULT_NONE:
        return "none";
    case LEVEL_SWITCH_FAULT_STUCK_HEALTHY:
        return "stuck_healthy";
    case LEVEL_SWITCH_FAULT_SPURIOUS_TRIP:
        return "spurious_trip";
    case LEVEL_SWITCH_FAULT_WIRE_BREAK:
        return "wire_break";
    }
    return NULL;
}

const char *level_switch_strerror(level_switch_status_t status)
{
    switch (status) {
    case LEVEL_SWITCH_OK:
        return "ok";
    case LEVEL_SWITCH_ERR_TRIP:
        return "switch point must be in (0, 50] cm";
    case LEVEL_SWITCH_ERR_HYSTERESIS:
        return "switch hysteresis must be in [0, 10] cm and below both switch points";
    case LEVEL_SWITCH_ERR_DEBOUNCE:
        return "switch debounce must be in [0, 10] s";
    case LEVEL_SWITCH_ERR_FAULT:
        return "unknown switch fault or tank index (0 or 1)";
    }
    return "unknown level_switch status";
}
