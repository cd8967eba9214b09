/*
 * SocketCAN (CAN_RAW) access for one node: a non-blocking socket bound to one interface, kernel filters for
 * exactly the IDs the node consumes, error frames as events, kernel receive timestamps and the kernel's drop
 * count (SO_RXQ_OVFL). Classic CAN only (CAN_MTU frames).
 *
 * The host kernel of the development machine has no CAN: run anything that opens a bus inside
 * scripts/vcan-sandbox. can_bus_open says so when AF_CAN is missing.
 *
 * Ownership: the caller owns can_bus_t; can_bus_open fills it, can_bus_close releases the socket. No
 * allocation.
 */
#ifndef TANK_CAN_BUS_H
#define TANK_CAN_BUS_H

#include <linux/can.h>
#include <net/if.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "tank_error.h"

/* Retry budget of can_bus_send when the kernel's TX queue is full (ENOBUFS/EAGAIN): up to
 * CAN_BUS_SEND_RETRIES waits of at most CAN_BUS_SEND_WAIT_MS each (3 ms in all), then the frame is dropped
 * and counted: a control loop must not stall on a congested bus. */
#define CAN_BUS_SEND_RETRIES 3
#define CAN_BUS_SEND_WAIT_MS 1

typedef enum {
    CAN_BUS_OK = 0,
    CAN_BUS_TIMEOUT, /* recv: nothing arrived within timeout_ms */
    CAN_BUS_EVENT,   /* recv: an error frame arrived (see can_bus_event_from_frame) */
    CAN_BUS_DROPPED, /* send: TX queue stayed full through the retry budget; frame counted and dropped */
    CAN_BUS_ERR_ARG, /* NULL argument, empty/too long interface name, too many IDs, bad frame */
    CAN_BUS_ERR_NO_AF_CAN,  /* kernel without SocketCAN (EAFNOSUPPORT): use scripts/vcan-sandbox */
    CAN_BUS_ERR_NO_IFACE,   /* no interface of that name */
    CAN_BUS_ERR_IFACE_DOWN, /* interface exists but is not up */
    CAN_BUS_ERR_NOT_CAN,    /* interface exists but is not a CAN interface */
    CAN_BUS_ERR_SYSCALL,    /* another system call failed (err->sys_errno, the message names it) */
    CAN_BUS_ERR_IO          /* read/write failed or moved other than CAN_MTU bytes (ENETDOWN, ...) */
} can_bus_status_t;

/* Kinds of bus trouble carried by error frames (bit set in can_bus_event_t.flags). */
#define CAN_BUS_EV_BUS_OFF 0x01u            /* controller went bus-off: it no longer sends or receives */
#define CAN_BUS_EV_ERROR_PASSIVE 0x02u      /* TX or RX error counter above 127 */
#define CAN_BUS_EV_ERROR_WARNING 0x04u      /* TX or RX error counter above 95 */
#define CAN_BUS_EV_CONTROLLER_PROBLEM 0x08u /* other controller problem (RX/TX overflow, ...) */
#define CAN_BUS_EV_TX_TIMEOUT 0x10u         /* the driver gave up sending a frame */
#define CAN_BUS_EV_NO_ACK 0x20u             /* nobody acknowledged: no other node on the bus */
#define CAN_BUS_EV_PROTOCOL 0x40u           /* protocol violation (bit, stuff, form errors) */
#define CAN_BUS_EV_RESTARTED 0x80u          /* controller restarted after bus-off */
#define CAN_BUS_EV_BUS_ERROR 0x100u         /* bus error (usually with PROTOCOL or NO_ACK) */

typedef struct {
    uint32_t flags;    /* CAN_BUS_EV_* */
    uint8_t tx_errors; /* error counters when the driver reports them (data[6], data[7]), else 0 */
    uint8_t rx_errors;
} can_bus_event_t;

/* Counters; they only grow. */
typedef struct {
    uint64_t rx_frames;     /* data frames received */
    uint64_t tx_frames;     /* frames written */
    uint64_t tx_retries;    /* waits because the TX queue was full */
    uint64_t tx_drops;      /* frames given up after the retry budget */
    uint64_t error_frames;  /* error frames received */
    uint64_t bus_off;       /* error frames with CAN_BUS_EV_BUS_OFF */
    uint64_t error_passive; /* error frames with CAN_BUS_EV_ERROR_PASSIVE */
    uint64_t controller_problems;
    uint64_t tx_timeouts;
    uint64_t rx_overflow; /* frames the kernel dropped for this socket (SO_RXQ_OVFL, cumulative) */
} can_bus_stats_t;

typedef struct {
    int fd; /* -1 when closed */
    int ifindex;
    char ifname[IFNAMSIZ];
    can_bus_stats_t stats;
} can_bus_t;

/* Opens ifname (e.g. "vcan0", "can0") for CAN_RAW with:
 * - a kernel filter for exactly rx_ids[0..n_rx_ids-1] (standard 11-bit IDs); rx_ids NULL (n_rx_ids 0):
 *   receive every frame (a monitor); rx_ids non-NULL with n_rx_ids 0: receive no data frames (send only);
 *   at most 64 IDs;
 * - error frames for bus-off, controller problems, TX timeouts, protocol and ACK errors, restarts;
 * - own frames not looped back to this socket (other sockets on the host still see them);
 * - nanosecond kernel receive timestamps and the drop counter; non-blocking.
 * On failure returns the status, fills err (may be NULL: a message naming the interface, the problem and
 * what to do; sys_errno of the failed call, 0 if none) and leaves self closed (fd -1). */
can_bus_status_t can_bus_open(can_bus_t *self, const char *ifname, const canid_t *rx_ids, size_t n_rx_ids,
                              tank_error_t *err);

/* Sends one classic CAN frame without blocking. When the TX queue is full, waits (poll POLLOUT, at most
 * CAN_BUS_SEND_WAIT_MS) and retries up to CAN_BUS_SEND_RETRIES times, then returns CAN_BUS_DROPPED
 * (stats.tx_drops; not an error, err untouched). CAN_BUS_ERR_IO for another write failure or a short write,
 * CAN_BUS_ERR_ARG for a NULL argument, a closed bus or a DLC above 8: err (caller-owned, may be NULL) names
 * the call and the interface, with err->sys_errno the write's errno (EIO for a short write, 0 for ERR_ARG).
 * EINTR-safe. */
can_bus_status_t can_bus_send(can_bus_t *self, const struct can_frame *frame, tank_error_t *err);

/* can_bus_send with a retry budget of the caller's: up to max_waits waits (0: one try, no wait) before
 * CAN_BUS_DROPPED, so a caller can give a pump-off frame the waits and a telemetry frame none. *waits
 * (may be NULL) is set to the waits spent (each at most CAN_BUS_SEND_WAIT_MS), whatever the result. */
can_bus_status_t can_bus_send_wait(can_bus_t *self, const struct can_frame *frame, unsigned max_waits,
                                   unsigned *waits, tank_error_t *err);

/* Waits up to timeout_ms (0: just check, -1: forever) for one frame. CAN_BUS_OK: a data frame in *frame and
 * its kernel receive time (CLOCK_REALTIME, us since the epoch; 0 if the kernel gave none) in *kernel_ts_us
 * (may be NULL). CAN_BUS_EVENT: *frame is an error frame (decode with can_bus_event_from_frame; counters are
 * already updated). CAN_BUS_TIMEOUT: nothing arrived. CAN_BUS_ERR_IO: poll or the read failed, the socket
 * reported an error, or the read was not CAN_MTU bytes (e.g. the interface went down); CAN_BUS_ERR_ARG: a
 * NULL argument or a closed bus. On an error err (caller-owned, may be NULL) names the call and the
 * interface, err->sys_errno the system's errno (ENETDOWN for a socket error event, EIO for a short read).
 * EINTR restarts the wait (with the full timeout). timeout_ms 0 makes no poll at all, only the non-blocking
 * read (one system call per frame, and one for the empty queue); a pending socket error then comes from the
 * read with its own errno (ENETDOWN for an interface that went down). */
can_bus_status_t can_bus_recv(can_bus_t *self, struct can_frame *frame, uint64_t *kernel_ts_us,
                              int timeout_ms, tank_error_t *err);

/* One entry of can_bus_recv_batch. */
typedef struct {
    struct can_frame frame;
    uint64_t kernel_ts_us;   /* as can_bus_recv's (0 if the kernel gave none) */
    can_bus_status_t status; /* CAN_BUS_OK (data frame), CAN_BUS_EVENT (error frame, counted), CAN_BUS_ERR_IO
                                (not CAN_MTU bytes: a frame of another size, e.g. CAN FD) */
} can_bus_rx_t;

/* Reads up to cap queued frames in one system call (recvmmsg), without waiting: what can_bus_recv with
 * timeout 0 does for each, for the price of one read. CAN_BUS_OK with *n >= 1 entries in out (each with
 * its own status; counters updated as can_bus_recv updates them); CAN_BUS_TIMEOUT with *n = 0 when nothing
 * is queued; CAN_BUS_ERR_IO (*n = 0) when the read failed, with err naming it and err->sys_errno the errno
 * (ENETDOWN for an interface that went down; a failure after some frames comes with the next call);
 * CAN_BUS_ERR_ARG for a NULL argument, cap 0 or above CAN_BUS_RX_BATCH_MAX, or a closed bus. Fewer than
 * cap entries mean the queue was empty when the call returned. */
#define CAN_BUS_RX_BATCH_MAX 64u
can_bus_status_t can_bus_recv_batch(can_bus_t *self, can_bus_rx_t *out, size_t cap, size_t *n,
                                    tank_error_t *err);

/* How long ago the kernel received a frame whose can_bus_recv time is kernel_ts_us: CLOCK_REALTIME now minus
 * it, us. 0 when kernel_ts_us is 0 (no timestamp) or in the future (the realtime clock was stepped back).
 * A process maps it onto its own monotonic clock as now - age: the kernel stamps on CLOCK_REALTIME only, so
 * a step of the realtime clock between reception and this call shifts the age by the step (NTP slews and
 * does not step a running system). */
uint64_t can_bus_age_us(uint64_t kernel_ts_us);

/* Decodes an error frame (can_id with CAN_ERR_FLAG) into event flags. Returns false for a non-error frame. */
bool can_bus_event_from_frame(const struct can_frame *frame, can_bus_event_t *event);

/* Comma-separated names of the set flags ("bus-off,error-passive"), written into buf (always terminated). */
void can_bus_event_describe(const can_bus_event_t *event, char *buf, size_t cap);

/* The socket, for a process's own poll/epoll loop (POLLIN: call can_bus_recv with timeout 0). -1 if closed.
 */
int can_bus_fd(const can_bus_t *self);

const can_bus_stats_t *can_bus_stats(const can_bus_t *self);

/* Readable name of a status. Never NULL. */
const char *can_bus_strerror(can_bus_status_t status);

/* Closes the socket; safe to call on a closed bus. */
void can_bus_close(can_bus_t *self);

#endif
