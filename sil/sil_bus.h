/*
 * sil_bus: an in-memory CAN bus between the nodes of one process (tank-sil: the controller node and the
 * plant runner), carrying the very frames the SocketCAN bus carries (struct can_frame, rig_encode, E2E).
 *
 * Each port is one node's socket: a receive filter (exact standard IDs, like can_bus_open's rx_ids) and a
 * FIFO receive queue in storage the caller owns. A frame sent from a port is queued at every other port
 * whose filter passes it, never at its own (can_bus turns CAN_RAW_RECV_OWN_MSGS off), in send order, and
 * handed to the tap (the candump view of the bus) once. A full queue drops the frame at that port and
 * counts an overflow (the socket's SO_RXQ_OVFL); the sender is told (SIL_BUS_OVERFLOW), since a lockstep
 * exchange that fills a queue is a bug, not load.
 *
 * Memory: no allocation at all; queues live in the caller's storage, which must outlive the bus. Not
 * thread safe. No global state.
 */
#ifndef TANK_SIL_BUS_H
#define TANK_SIL_BUS_H

#include <linux/can.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "tank_error.h"

/* Ports of one bus (nodes attached). */
#define SIL_BUS_MAX_PORTS 4u
/* Receive filter entries per port. */
#define SIL_BUS_MAX_FILTERS 32u

typedef enum {
    SIL_BUS_OK = 0,
    SIL_BUS_OVERFLOW,    /* sil_bus_send: a receiving port's queue was full; the frame was dropped there */
    SIL_BUS_ERR_ARG,     /* sil_bus_init/sil_bus_attach: a NULL pointer, capacity 0, too many ports/IDs */
    SIL_BUS_ERR_NO_PORT, /* a port index that was not attached */
} sil_bus_status_t;

/* Fixed text of a status. Never NULL. */
const char *sil_bus_strerror(sil_bus_status_t status);

/* Counters of one port (only grow). */
typedef struct {
    uint64_t sent;      /* frames sent from this port */
    uint64_t queued;    /* frames queued at this port */
    uint64_t received;  /* frames taken with sil_bus_recv */
    uint64_t filtered;  /* frames of other ports this port's filter refused */
    uint64_t overflows; /* frames dropped here because the queue was full */
    size_t max_depth;   /* largest queue length seen, frames */
} sil_bus_port_stats_t;

typedef struct {
    const char *name; /* for messages ("controller", "plant"); not copied, must outlive the bus */
    struct can_frame *storage;
    size_t capacity; /* frames in storage, >= 1 */
    size_t head;     /* index of the oldest queued frame */
    size_t count;
    canid_t filter[SIL_BUS_MAX_FILTERS];
    size_t n_filter; /* 0: receives nothing */
    sil_bus_port_stats_t stats;
} sil_bus_port_t;

/* Called once per frame sent, before it is queued anywhere: port = the sender. */
typedef void (*sil_bus_tap_fn)(void *user, size_t port, const struct can_frame *frame);

typedef struct {
    sil_bus_port_t ports[SIL_BUS_MAX_PORTS];
    size_t n_ports;
    sil_bus_tap_fn tap; /* may be NULL */
    void *tap_user;
} sil_bus_t;

/* An empty bus with no port; tap (may be NULL) sees every frame sent. */
void sil_bus_init(sil_bus_t *self, sil_bus_tap_fn tap, void *tap_user);

/* Attaches a port that receives the standard IDs rx_ids[0..n_rx_ids) into storage[0..capacity); its index
 * (0, 1, ... in attach order) goes to *port. SIL_BUS_ERR_ARG (err says which argument) when storage or
 * port is NULL, capacity is 0, n_rx_ids > SIL_BUS_MAX_FILTERS or the bus has SIL_BUS_MAX_PORTS already. */
sil_bus_status_t sil_bus_attach(sil_bus_t *self, const char *name, struct can_frame *storage, size_t capacity,
                                const canid_t *rx_ids, size_t n_rx_ids, size_t *port, tank_error_t *err);

/* Sends frame from port: the tap, then the queue of every other port whose filter has frame->can_id.
 * SIL_BUS_OVERFLOW when at least one such queue was full (err names the port and the frame; the other
 * ports still got it); SIL_BUS_ERR_NO_PORT for an unknown port. */
sil_bus_status_t sil_bus_send(sil_bus_t *self, size_t port, const struct can_frame *frame, tank_error_t *err);

/* Takes the oldest queued frame of port into *out. False when the queue is empty (or the port unknown). */
bool sil_bus_recv(sil_bus_t *self, size_t port, struct can_frame *out);

/* Frames queued at port now (0 for an unknown port). */
size_t sil_bus_pending(const sil_bus_t *self, size_t port);

/* Drops every frame queued at port (a node that is not listening yet or any more); returns how many. */
size_t sil_bus_discard(sil_bus_t *self, size_t port);

/* Counters of port, or NULL for an unknown port. */
const sil_bus_port_stats_t *sil_bus_stats(const sil_bus_t *self, size_t port);

#endif
