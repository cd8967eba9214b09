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

double pump_node_qc(const pump_node_t *self)
{
    if (pump_node_interlocked(self)) {
        return 0.0;
    }
    switch (self->fault) {
    case PUMP_NODE_FAULT_STUCK:
        return self->stuck_flow_cm3s;
    case PUMP_NODE_FAULT_DEAD:
        return 0.0;
    case PUMP_NODE_FAULT_NONE:
        break;
    }
    return pump_node_following(self) ? self->cmd_flow_cm3s : 0.0;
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
    }
    return "unknown pump_node status";
}
