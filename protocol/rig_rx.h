/*
 * rig_rx: the receive path of a node on the tank rig's bus. Each subscribed stream (a frame of the DBC) has
 * its own E2E checker (e2e.h) and statistics; every frame goes through rig_decode (rig.h).
 *
 * Nothing here allocates or keeps global mutable state: the caller owns the rig_rx_t.
 */
#ifndef TANK_PROTOCOL_RIG_RX_H
#define TANK_PROTOCOL_RIG_RX_H

#include <linux/can.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "e2e.h"
#include "rig.h"

#define RIG_RX_MAX_STREAMS RIG_NUM_FRAMES

typedef struct {
    canid_t id;          /* a frame of the DBC */
    uint64_t timeout_us; /* no new data for longer than this: TIMEOUT (0: no supervision) */
    uint8_t max_delta;   /* E2E frames: largest OK counter step, 1..14 (0 means 1) */
    bool event_driven;   /* see e2e_checker_config_t: no TIMEOUT; a gap > timeout_us re-synchronises */
} rig_rx_stream_config_t;

typedef struct {
    const rig_rx_stream_config_t *streams; /* copied by rig_rx_init; need not outlive it */
    size_t n_streams;                      /* 1..RIG_RX_MAX_STREAMS */
} rig_rx_config_t;

typedef struct {
    const rig_frame_info_t *info;
    e2e_checker_t checker;
    rig_stream_stats_t stats;
} rig_rx_stream_t;

typedef struct {
    rig_rx_stream_t streams[RIG_RX_MAX_STREAMS];
    size_t n_streams;
    uint64_t unknown_frames;      /* frames with an ID not in the DBC */
    uint64_t unsubscribed_frames; /* DBC frames this receiver is not configured for */
} rig_rx_t;

/* RIG_ERR_CONFIG for an ID not in the DBC, a duplicate ID, n_streams 0 or above RIG_RX_MAX_STREAMS. */
rig_status_t rig_rx_init(rig_rx_t *rx, const rig_rx_config_t *cfg);

/* Processes one received frame at time now_us: DLC check, E2E check of protected frames (the checker sees
 * every frame with the right DLC, so CRC errors and counter jumps are counted even if signals are bad), then
 * decode. Returns the decode status; *verdict (may be NULL) gets the E2E verdict (E2E_NONE for unprotected
 * frames and frames rejected before the check). Use the data when status is RIG_OK and the verdict is
 * E2E_NONE (unprotected), E2E_INITIAL or E2E_OK. */
rig_status_t rig_rx_process(rig_rx_t *rx, const struct can_frame *frame, uint64_t now_us, rig_msg_t *out,
                            e2e_verdict_t *verdict);

/* Timeout supervision of every stream at now_us. Returns how many streams are timed out and writes up to
 * cap of their IDs into timed_out (may be NULL if cap is 0). */
size_t rig_rx_poll_timeouts(rig_rx_t *rx, uint64_t now_us, canid_t *timed_out, size_t cap);

/* Statistics of one received stream, NULL if the receiver does not have it. */
const rig_stream_stats_t *rig_rx_stats(const rig_rx_t *rx, canid_t id);

#endif
