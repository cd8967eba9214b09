#include "sil_bus.h"

#include <string.h>

const char *sil_bus_strerror(sil_bus_status_t status)
{
    switch (status) {
    case SIL_BUS_OK:
        return "ok";
    case SIL_BUS_OVERFLOW:
        return "a receive queue was full: frame dropped";
    case SIL_BUS_ERR_ARG:
        return "invalid argument";
    case SIL_BUS_ERR_NO_PORT:
        return "no such port";
    }
    return "unknown sil_bus status";
}

void sil_bus_init(sil_bus_t *self, sil_bus_tap_fn tap, void *tap_user)
{
    memset(self, 0, sizeof *self);
    self->tap = tap;
    self->tap_user = tap_user;
}

sil_bus_status_t sil_bus_attach(sil_bus_t *self, const char *name, struct can_frame *storage, size_t capacity,
                                const canid_t *rx_ids, size_t n_rx_ids, size_t *port, tank_error_t *err)
{
    if (storage == NULL || port == NULL || capacity == 0u) {
        tank_error_set(err, "sil_bus: port '%s': storage, capacity (>= 1) and port are required",
                       name != NULL ? name : "?");
        return SIL_BUS_ERR_ARG;
    }
    if (n_rx_ids > SIL_BUS_MAX_FILTERS || (n_rx_ids > 0u && rx_ids == NULL)) {
        tank_error_set(err, "sil_bus: port '%s': %zu receive IDs; allowed 0..%u", name != NULL ? name : "?",
                       n_rx_ids, SIL_BUS_MAX_FILTERS);
        return SIL_BUS_ERR_ARG;
    }
    if (self->n_ports >= SIL_BUS_MAX_PORTS) {
        tank_error_set(err, "sil_bus: port '%s': the bus has %u ports already", name != NULL ? name : "?",
                       SIL_BUS_MAX_PORTS);
        return SIL_BUS_ERR_ARG;
    }
    sil_bus_port_t *p = &self->ports[self->n_ports];
    memset(p, 0, sizeof *p);
    p->name = name != NULL ? name : "";
    p->storage = storage;
    p->capacity = capacity;
    for (size_t i = 0; i < n_rx_ids; i++) {
        p->filter[i] = rx_ids[i] & CAN_SFF_MASK;
    }
    p->n_filter = n_rx_ids;
    *port = self->n_ports++;
    return SIL_BUS_OK;
}

/* Exact standard IDs only, as can_bus's filter (EFF and RTR bits must match too, i.e. be clear). */
static bool sil_bus_accepts(const sil_bus_port_t *p, canid_t id)
{
    if ((id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG)) != 0u) {
        return false;
    }
    for (size_t i = 0; i < p->n_filter; i++) {
        if (p->filter[i] == id) {
            return true;
        }
    }
    return false;
}

sil_bus_status_t sil_bus_send(sil_bus_t *self, size_t port, const struct can_frame *frame, tank_error_t *err)
{
    if (port >= self->n_ports) {
        tank_error_set(err, "sil_bus: send from port %zu: only %zu ports", port, self->n_ports);
        return SIL_BUS_ERR_NO_PORT;
    }
    self->ports[port].stats.sent++;
    if (self->tap != NULL) {
        self->tap(self->tap_user, port, frame);
    }
    sil_bus_status_t st = SIL_BUS_OK;
    for (size_t i = 0; i < self->n_ports; i++) {
        sil_bus_port_t *p = &self->ports[i];
        if (i == port) {
            continue;
        }
        if (!sil_bus_accepts(p, frame->can_id)) {
            p->stats.filtered++;
            continue;
        }
        if (p->count == p->capacity) {
            p->stats.overflows++;
            if (st == SIL_BUS_OK) {
                tank_error_set(
                    err, "sil_bus: receive queue of '%s' full (%zu frames): frame 0x%03X from '%s' dropped",
                    p->name, p->capacity, (unsigned)frame->can_id, self->ports[port].name);
            }
            st = SIL_BUS_OVERFLOW;
            continue;
        }
        p->storage[(p->head + p->count) % p->capacity] = *frame;
        p->count++;
        p->stats.queued++;
        if (p->count > p->stats.max_depth) {
            p->stats.max_depth = p->count;
        }
    }
    return st;
}

bool sil_bus_recv(sil_bus_t *self, size_t port, struct can_frame *out)
{
    if (port >= self->n_ports || self->ports[port].count == 0u) {
        return false;
    }
    sil_bus_port_t *p = &self->ports[port];
    *out = p->storage[p->head];
    p->head = (p->head + 1u) % p->capacity;
    p->count--;
    p->stats.received++;
    return true;
}

size_t sil_bus_pending(const sil_bus_t *self, size_t port)
{
    return port < self->n_ports ? self->ports[port].count : 0u;
}

size_t sil_bus_discard(sil_bus_t *self, size_t port)
{
    if (port >= self->n_ports) {
        return 0u;
    }
    sil_bus_port_t *p = &self->ports[port];
    const size_t n = p->count;
    p->head = 0;
    p->count = 0;
    return n;
}

const sil_bus_port_stats_t *sil_bus_stats(const sil_bus_t *self, size_t port)
{
    return port < self->n_ports ? &self->ports[port].stats : NULL;
}
