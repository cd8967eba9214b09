/*
 * vendor_io: the controller's I/O in rig.profile = vendor (docs/real-rig.md "A vendor DBC"): the user's
 * transmitters and drive send frames of their own, described by their DBC and mapped onto our rig signals
 * by [vendor] (protocol/vendor_map.h, checked at load).
 *
 * Receive: a frame of a mapped message is decoded through protocol/signal_codec into what the native
 * LEVEL1/LEVEL2/PUMP_FB frames carry, for controller_on_level / controller_on_pump_fb:
 *   levels      cm; a mapped status not equal to its `ok` value is RIG_LEVEL_SENSOR_FAULT (the supervisor's
 *               SENSORn_FAULT); below 0 cm UNDER_RANGE and above RIG_LEVEL_MAX_CM OVER_RANGE, clamped, as
 *               our sensors report them;
 *   pump fb     cm^3/s; a mapped pump_fault not `ok` is the drive state RIG_PUMP_FAULT (PUMP_FAULT), else
 *               RUNNING for a flow above 0 and STOPPED; the SYNC echo is the counter of the last SYNC the
 *               controller sent (vendor_io_on_sync): the vendor drive has none, and the drive's frame after
 *               SYNC n answers n;
 *   bad         a frame shorter than the DBC's DLC, or a value outside the DBC's [min, max]: the streams the
 *               message carries get an error each (controller_on_bad_frame: the E2E error count and the
 *               leaky bucket, so E2E_LEVELn / E2E_PUMP_FB after supervisor.e2e_error_limit in a row) and are
 *               not refreshed (LEVELn_TIMEOUT / PUMP_FB_TIMEOUT run on).
 * There is no E2E: every input's verdict is E2E_UNPROTECTED (e2e.h). The vendor nodes have no NMT
 * heartbeat either: a decoded frame of a node stands for its heartbeat (OPERATIONAL, no fault flag), so a
 * silent node is LEVELn_TIMEOUT / PUMP_FB_TIMEOUT first and HB_<node> later.
 *
 * Send: the pump command (flow_cmd, enable) as the vendor's command message, vendor_io_encode_cmd.
 *
 * Pure: no I/O, no clock, no allocation. The caller owns the vendor_io_t. Not thread safe.
 */
#ifndef TANK_VENDOR_IO_H
#define TANK_VENDOR_IO_H

#include <linux/can.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "tank_error.h"
#include "vendor_map.h"

/* Distinct received messages at most: h1, h2, flow_fb (statuses travel with their values). */
#define VENDOR_IO_RX_MAX 3u

typedef enum {
    VENDOR_IO_OK = 0,
    VENDOR_IO_ERR_RANGE, /* vendor_io_encode_cmd: a flow the command signal cannot carry; 0 and off went out
                          */
} vendor_io_status_t;

/* What one received frame carried. */
typedef struct {
    bool level[2];          /* level[i]: tank i + 1 was in the frame and decoded */
    double level_cm[2];     /* clamped to 0 .. RIG_LEVEL_MAX_CM */
    uint8_t level_flags[2]; /* RIG_LEVEL_* */
    bool pump_fb;           /* the drive's feedback was in the frame and decoded */
    double flow_cm3s;
    uint8_t pump_state; /* RIG_PUMP_STOPPED, RUNNING or FAULT */
    uint8_t sync_echo;  /* counter of the last SYNC sent */
    bool bad_level[2];  /* the frame carries level i but cannot be used (DLC, range) */
    bool bad_pump_fb;
} vendor_io_input_t;

typedef struct {
    uint64_t frames;       /* decoded and used */
    uint64_t bad_dlc;      /* shorter than the DBC's DLC */
    uint64_t out_of_range; /* a value outside the DBC's [min, max] */
    uint64_t cmd_refused;  /* commands the command signal could not carry */
} vendor_io_stats_t;

typedef struct {
    vendor_map_t map;
    uint8_t sync_counter;
    vendor_io_stats_t stats;
} vendor_io_t;

/* Takes a checked map (vendor_map_parse). */
void vendor_io_init(vendor_io_t *self, const vendor_map_t *map);

/* True for an ID of a mapped received message (h1, h2, flow_fb and their statuses). */
bool vendor_io_owns(const vendor_io_t *self, canid_t id);

/* Writes the distinct received IDs (<= VENDOR_IO_RX_MAX); returns their number (<= cap written). */
size_t vendor_io_rx_ids(const vendor_io_t *self, canid_t *ids, size_t cap);

/* Decodes a received frame into *out (all false for an ID that is not ours). */
void vendor_io_on_frame(vendor_io_t *self, const struct can_frame *frame, vendor_io_input_t *out);

/* The SYNC just sent: its counter is the echo of the drive's next feedback. */
void vendor_io_on_sync(vendor_io_t *self, uint8_t counter);

/* The command message for flow_cm3s (cm^3/s) and enable; the bits of the message the map does not name are
 * 0. A flow the signal cannot carry (NaN, outside the DBC's range or its bits) is VENDOR_IO_ERR_RANGE and
 * the frame says flow 0, enable off (a command the drive cannot be told is no command). */
vendor_io_status_t vendor_io_encode_cmd(vendor_io_t *self, double flow_cm3s, bool enable,
                                        struct can_frame *out);

static inline const vendor_io_stats_t *vendor_io_stats(const vendor_io_t *self)
{
    return &self->stats;
}

#endif
