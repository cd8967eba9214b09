#include "pump_node.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

pump_node_status_t pump_node_init(pump_node_t *self, const pump_node_config_t *cfg)
{
    memset(self, 0, sizeof(*self));
    if (!(cfg->watchdog_s >= 0.001 && cfg->watchdog_s <= 60.0)) {
        return PUMP_NODE_ERR_WATCHDOG;
    }
    if (!(cfg->qmax_cm3s > 0.0 && cfg->qmax_cm3s <= 1e6)) {
        return PUMP_NODE_ERR_QMAX;
    }
    if (!(cfg->gain >= 0.1 && cfg->gain <= 10.0)) {
        return PUMP_NODE_ERR_GAIN;
    }
    if (!(cfg->dead_band_cm3s >= 0.0 && cfg->dead_band_cm3s <= PUMP_NODE_CURVE_LIMIT_CM3S)) {
        return PUMP_NODE_ERR_DEAD_BAND;
    }
    if (cfg->curve_n == 1u || cfg->curve_n > PUMP_NODE_CURVE_MAX) {
        return PUMP_NODE_ERR_CURVE;
    }
    for (size_t i = 0; i < cfg->curve_n; ++i) {
        const double c = cfg->curve_cmd_cm3s[i];
        const double f = cfg->curve_flow_cm3s[i];
        if (!(c >= 0.0 && c <= PUMP_NODE_CURVE_LIMIT_CM3S && f >= 0.0 && f <= PUMP_NODE_CURVE_LIMIT_CM3S)) {
            return PUMP_NODE_ERR_CURVE;
        }
        if (i > 0 && !(c > cfg->curve_cmd_cm3s[i - 1] && f >= cfg->curve_flow_cm3s[i - 1])) {
            return PUMP_NODE_ERR_CURVE;
        }
    }
    self->cfg = *cfg;
    self->watchdog_us = (uint64_t)llround(cfg->watchdog_s * 1e6);
    return PUMP_NODE_OK;
}

pump_node_status_t pump_node_command(pump_node_t *self, uint64_t now_us, double flow_cm3s, bool enable,
                                     uint8_t mode)
{
    if (!isfinite(flow_cm3s) || mode > PUMP_NODE_MODE_SAFE) {
        return PUMP_NODE_ERR_COMMAND;
    }
    self->cmd_flow_cm3s = fmin(fmax(flow_cm3s, 0.0), self->cfg.qmax_cm3s);
    self->cmd_enable = enable;
    self->cmd_mode = mode;
    self->have_command = true;
    self->last_command_us = now_us;
    ++self->valid_commands;
    if (self->interlock_latched && !self->interlock_open &&
        (!enable || mode == PUMP_NODE_MODE_SAFE || !(self->cmd_flow_cm3s > 0.0))) {
        self->interlock_latched = false;
    }
    if (self->tripped) {
        self->tripped = false;
        self->clear_pending = true;
    }
    return PUMP_NODE_OK;
}

pump_node_event_t pump_node_update(pump_node_t *self, uint64_t now_us)
{
    if (self->clear_pending) {
        self->clear_pending = false;
        return PUMP_NODE_EVENT_WATCHDOG_CLEAR;
    }
    if (self->have_command && !self->tripped && now_us >= self->last_command_us &&
        now_us - self->last_command_us >= self->watchdog_us) {
        self->tripped = true;
        ++self->watchdog_trips;
        return PUMP_NODE_EVENT_WATCHDOG_TRIP;
    }
    return PUMP_NODE_EVENT_NONE;
}

pump_node_status_t pump_node_set_fault(pump_node_t *self, pump_node_fault_t fault, double actual_flow_cm3s)
{
    switch (fault) {
    case PUMP_NODE_FAULT_NONE:
    case PUMP_NODE_FAULT_STUCK:
    case PUMP_NODE_FAULT_DEAD:
    case PUMP_NODE_FAULT_RUNAWAY:
    case PUMP_NODE_FAULT_REVERSED:
        break;
    default:
        return PUMP_NODE_ERR_FAULT;
    }
    if (!isfinite(actual_flow_cm3s)) {
        return PUMP_NODE_ERR_FAULT;
    }
    if (fault == self->fault) {
        return PUMP_NODE_OK;
    }
    self->fault = fault;
    self->stuck_flow_cm3s = fmin(fmax(actual_flow_cm3s, 0.0), self->cfg.qmax_cm3s);
    return PUMP_NODE_OK;
}

void pump_node_set_interlock(pump_node_t *self, bool open)
{
    if (open && !self->interlock_open) {
        ++self->interlock_trips;
    }
    self->interlock_open = open;
    if (open) {
        self->interlock_latched = true;
    }
}

bool pump_node_interlocked(const pump_node_t *self)
{
    return self->interlock_open || self->interlock_latched;
}

static bool pump_node_following(const pump_node_t *self)
{
    return self->cmd_enable && self->cmd_mode == PUMP_NODE_MODE_AUTO && !self->tripped &&
           !pump_node_interlocked(self);
}

pump_node_status_t pump_node_set_fault_magnitude(pump_node_t *self, double magnitude_cm3s)
{
    if (!(isfinite(magnitude_cm3s) && magnitude_cm3s >= 0.0)) {
        return PUMP_NODE_ERR_FAULT;
    }
    self->fault_magnitude_cm3s = magnitude_cm3s;
    return PUMP_NODE_OK;
}

double pump_node_reverse_cm3s(const pump_node_t *self)
{
    return self->fault == PUMP_NODE_FAULT_REVERSED && pump_node_following(self) ? self->cmd_flow_cm3s : 0.0;
}

static double pump_node_curve(const pump_node_config_t *cfg, double c)
{
    if (cfg->curve_n == 0u) {
        return c;
    }
    if (!(c > cfg->curve_cmd_cm3s[0])) {
        return cfg->curve_flow_cm3s[0];
    }
    for (size_t i = 1; i < cfg->curve_n; ++i) {
        if (!(c > cfg->curve_cmd_cm3s[i])) {
            const double c0 = cfg->curve_cmd_cm3s[i - 1];
            const double f0 = cfg->curve_flow_cm3s[i - 1];
            /* The slope first: the ideal segment (0, 0)-(300, 300) has slope 1.0 exactly, so c comes out bit
             * for bit (c * 300 / 300 would round). */
            const double slope = (cfg->curve_flow_cm3s[i] - f0) / (cfg->curve_cmd_cm3s[i] - c0);
            return f0 + (c - c0) * slope;
        }
    }
    return cfg->curve_flow_cm3s[cfg->curve_n - 1u];
}

double pump_node_delivered_cm3s(const pump_node_config_t *cfg, double flow_cm3s)
{
    const double c = fmin(fmax(flow_cm3s, 0.0), cfg->qmax_cm3s);
    if (c < cfg->dead_band_cm3s) {
        return 0.0;
    }
    /* gain * x is x bit for bit when gain is 1, and so is the ideal curve: the nominal drive is unchanged. */
    return fmin(cfg->gain * pump_node_curve(cfg, c), cfg->qmax_cm3s);
}

double pump_node_qc(const pump_node_t *self)
{
    if (pump_node_interlocked(self)) {
        return 0.0;
    }
    switch (self->fault) {
    case PUMP_NODE_FAULT_STUCK:
        return self->stuck_flow_cm3s;
    case PUMP_NODE_FAULT_DEAD:
    case PUMP_NODE_FAULT_REVERSED:
        return 0.0;
    case PUMP_NODE_FAULT_RUNAWAY:
        return pump_node_following(self)
                   ? fmin(self->cmd_flow_cm3s + self->fault_magnitude_cm3s, self->cfg.qmax_cm3s)
                   : 0.0;
    case PUMP_NODE_FAULT_NONE:
        break;
    }
    return pump_node_following(self) ? pump_node_delivered_cm3s(&self->cfg, self->cmd_flow_cm3s) : 0.0;
}

void pump_node_feedback(const pump_node_t *self, double actual_flow_cm3s, pump_node_feedback_t *out)
{
    memset(out, 0, sizeof(*out));
    out->flow_cm3s = actual_flow_cm3s;
    out->enabled = pump_node_following(self);
    out->watchdog_tripped = self->tripped;
    out->interlocked = pump_node_interlocked(self);
    out->fault = self->fault;
    switch (self->fault) {
    case PUMP_NODE_FAULT_STUCK:
        out->running = self->stuck_flow_cm3s > 0.0 && !out->interlocked;
        break;
    case PUMP_NODE_FAULT_DEAD:
    case PUMP_NODE_FAULT_RUNAWAY:
    case PUMP_NODE_FAULT_REVERSED:
    case PUMP_NODE_FAULT_NONE:
        out->running = out->enabled && self->cmd_flow_cm3s > 0.0;
        break;
    }
}

const char *pump_node_fault_name(pump_node_fault_t fault)
{
    switch (fault) {
    case PUMP_NODE_FAULT_NONE:
        return "none";
    case PUMP_NODE_FAULT_STUCK:
        return "stuck";
    case PUMP_NODE_FAULT_DEAD:
        return "dead";
    case PUMP_NODE_FAULT_RUNAWAY:
        return "runaway";
    case PUMP_NODE_FAULT_REVERSED:
        return "reversed";
    }
    return NULL;
}

const char *pump_node_strerror(pump_node_status_t status)
{
    switch (status) {
    case PUMP_NODE_OK:
        return "ok";
    case PUMP_NODE_ERR_WATCHDOG:
        return "watchdog time must be in [0.001, 60] s";
    case PUMP_NODE_ERR_QMAX:
        return "pump flow limit must be in (0, 1e6] cm^3/s";
    case PUMP_NODE_ERR_COMMAND:
        return "commanded flow is not a finite number or the mode is not AUTO (0) or SAFE (1)";
    case PUMP_NODE_ERR_FAULT:
        return "unknown pump fault or non-finite flow";
    case PUMP_NODE_ERR_GAIN:
        return "pump gain must be in [0.1, 10]";
    case PUMP_NODE_ERR_CURVE:
        return "pump curve must have 0 or 2 .. 8 points in [0, 300] cm^3/s, commands strictly increasing and "
               "flows non-decreasing";
    case PUMP_NODE_ERR_DEAD_BAND:
        return "pump dead band must be in [0, 300] cm^3/s";
    }
    return "unknown pump_node status";
}
