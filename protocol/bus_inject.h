/*
 * bus_inject: the bus-level faults of the fault campaign (docs/experiments.md, docs/safety.md), as a pure
 * planner: it is shown every frame the injector process receives and says which frames to send and what
 * to do with the link. `tank-bus inject` (protocol/tank_bus_main.c) wires it to a SocketCAN socket.
 *
 * Time is the controller's: SYNC(n) is sent in controller period n, so the planner counts SYNC frames
 * (8-bit counter, wrap-around followed) and the fault is active for controller time t = n * period_s in
 * [at_s, at_s + duration_s). In lockstep this lands the injection on an exact period, whatever the load.
 *
 * Faults:
 *   FLOOD       a babbling node: rate_hz frames per second of controller time on flood_id (DLC 8), spread
 *               over the periods (fractional counts carried). vcan has no bit rate and no arbitration, so
 *               the default rate is what would fill 90 % of a 500 kbit/s bus with 8-byte standard frames
 *               (BUS_INJECT_FLOOD_RATE_HZ: 111 bits each without stuffing); on vcan it loads the receivers
 *               but cannot delay the level frames as a real bus would.
 *   GARBAGE     rate_hz random frames per second: half on the E2E-protected IDs the nodes subscribe to
 *               (LEVEL1, LEVEL2, PUMP_FB, PUMP_CMD) with a wrong DLC or a wrong CRC, half on random IDs
 *               (never SYNC: the lockstep handshake is the emulation's clock) with random DLC and data; a
 *               random frame that lands on an E2E-protected ID always gets a wrong CRC, so garbage never
 *               forms a valid protected frame.
 *   DUPLICATE   a second node on LEVEL2's ID: after each genuine LEVEL2 frame one more with its own alive
 *               counter sequence (starting at 0) and a correct CRC, carrying value_cm (NaN: the genuine
 *               reading, as a second sensor configured with the same node ID would).
 *   FORGE       a forger: after each genuine LEVEL2 frame a LEVEL2 with value_cm (default 0 cm), status 0,
 *               the next alive counter (genuine + 1) and a correct CRC.
 *   ERROR_FRAMES rate_hz CAN error frames per second (CAN_ERR_FLAG | CAN_ERR_PROT | CAN_ERR_BUSERROR, a
 *               bit error in the data field): what a controller reports on a disturbed bus.
 *   BUS_OFF     at at_s a CAN_ERR_BUSOFF error frame and BUS_INJECT_LINK_DOWN (the caller sets the
 *               interface down for duration_s of WALL clock: nothing moves on a downed vcan, not even
 *               SYNC), then the caller brings it up and sends bus_inject_restarted_frame().
 *
 * Pure and deterministic: no allocation, no I/O, no global state; the same seed and frames give the same
 * plan. The caller owns the bus_inject_t.
 */
#ifndef TANK_BUS_INJECT_H
#define TANK_BUS_INJECT_H

#include <linux/can.h>
#include <linux/can/error.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "rig.h"

/* 90 % of 500 kbit/s in 8-byte standard data frames of 111 bits (44 header/CRC/EOF + 64 data + 3 IFS). */
#define BUS_INJECT_FLOOD_RATE_HZ (0.9 * 500000.0 / 111.0)
/* Default flood ID: below PUMP_CMD's neighbours and the level frames (0x110), not a frame of the DBC. */
#define BUS_INJECT_FLOOD_ID 0x101u
/* Most frames one call can ask for (a flood at the default rate needs 41 per 10 ms period). */
#define BUS_INJECT_MAX_OUT 256u

typedef enum {
    BUS_INJECT_FLOOD = 0,
    BUS_INJECT_GARBAGE,
    BUS_INJECT_DUPLICATE,
    BUS_INJECT_FORGE,
    BUS_INJECT_ERROR_FRAMES,
    BUS_INJECT_BUS_OFF,
} bus_inject_kind_t;

typedef enum {
    BUS_INJECT_OK = 0,
    BUS_INJECT_ERR_KIND,   /* unknown kind */
    BUS_INJECT_ERR_PERIOD, /* period_s not in [0.0005, 1] s */
    BUS_INJECT_ERR_TIME,   /* at_s or duration_s negative or not finite */
    BUS_INJECT_ERR_RATE,   /* rate_hz not in (0, 1e6] or more than BUS_INJECT_MAX_OUT frames per period */
    BUS_INJECT_ERR_ID,     /* flood_id not a standard 11-bit ID */
    BUS_INJECT_ERR_VALUE,  /* value_cm outside the LEVEL range (NaN allowed for DUPLICATE only) */
} bus_inject_status_t;

/* What the caller must do with the link after sending the frames of this call. */
typedef enum {
    BUS_INJECT_LINK_KEEP = 0,
    BUS_INJECT_LINK_DOWN = 1, /* BUS_OFF: set the interface down for duration_s wall seconds, then up */
} bus_inject_link_t;

typedef struct {
    bus_inject_kind_t kind;
    double period_s;   /* controller period (time.period), s */
    double at_s;       /* start, controller time, s */
    double duration_s; /* length, controller time (BUS_OFF: wall clock), s */
    double rate_hz;    /* FLOOD, GARBAGE, ERROR_FRAMES: frames per second of controller time */
    canid_t flood_id;  /* FLOOD */
    double value_cm;   /* FORGE, DUPLICATE (NaN: copy the genuine reading) */
    uint64_t seed;     /* GARBAGE */
} bus_inject_config_t;

typedef struct {
    bus_inject_config_t cfg;
    bool have_sync;
    uint8_t last_sync;
    uint64_t periods;  /* SYNC frames counted (with wrap-around), the current controller period */
    double owed;       /* frames due but not yet sent (fractional carry) */
    bool link_done;    /* BUS_OFF has been carried out */
    uint64_t rng;      /* splitmix64 state */
    rig_tx_state_t tx; /* alive counters of the frames it sends */
    uint64_t sent;     /* frames asked for so far */
} bus_inject_t;

/* Fills cfg with the defaults of kind: period 10 ms, at 10 s, 10 s long, the rate of the kind (flood: the
 * 90 % bus load, garbage 200/s, error frames 100/s), flood_id BUS_INJECT_FLOOD_ID, value 0 cm (DUPLICATE:
 * NaN), seed 1. */
void bus_inject_default_config(bus_inject_kind_t kind, bus_inject_config_t *cfg);

/* Checks cfg (see bus_inject_status_t) and resets the planner. */
bus_inject_status_t bus_inject_init(bus_inject_t *self, const bus_inject_config_t *cfg);

/* One frame received from the bus. Writes the frames to send now into out[0..cap) and returns how many;
 * *link says what to do with the interface afterwards. Frames beyond cap are not carried over. */
size_t bus_inject_on_frame(bus_inject_t *self, const struct can_frame *in, struct can_frame *out, size_t cap,
                           bus_inject_link_t *link);

/* Controller time of the current period (s), from the SYNC frames seen. */
double bus_inject_time_s(const bus_inject_t *self);

/* True once the window has passed (the injector may exit). */
bool bus_inject_finished(const bus_inject_t *self);

/* The error frame announcing that the controller restarted after bus-off (CAN_ERR_RESTARTED). */
void bus_inject_restarted_frame(struct can_frame *out);

/* "flood", "garbage", "duplicate", "forge", "error_frames", "bus_off"; NULL for an unknown kind. */
const char *bus_inject_kind_name(bus_inject_kind_t kind);

/* The kind of a name (as above); false for an unknown name. */
bool bus_inject_kind_from_name(const char *name, bus_inject_kind_t *kind);

const char *bus_inject_strerror(bus_inject_status_t status);

#endif
