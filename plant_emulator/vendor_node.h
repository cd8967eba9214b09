/*
 * vendor_node: the emulated rig as a vendor's drive and transmitters (tank-plant with rig.profile = vendor;
 * docs/real-rig.md "A vendor DBC"): the levels and the pump feedback go out in the vendor's frames and the
 * pump command comes in as the vendor's command message, by the same [vendor] map as the controller's
 * (protocol/vendor_map.h), through protocol/signal_codec. No E2E, no NMT: the vendor's nodes have none.
 *
 *   levels     each sample in its message (h1's, h2's; one frame when both share one), clamped to the DBC's
 *              [min, max]; a mapped status says `ok` while the transmitter is healthy and another value
 *              (ok + 1, or ok - 1 at the top of its bits) while it announces a fault;
 *   drive      the flow in flow_fb's message, clamped to its range; a mapped pump_fault says `ok` or not;
 *   command    flow_cmd and enable from their message; a frame shorter than the DBC's DLC or a flow outside
 *              its range is no command.
 * Bits of a message the map does not name are sent as 0.
 *
 * Pure: no I/O, no clock, no allocation. The caller owns the vendor_node_t.
 */
#ifndef TANK_VENDOR_NODE_H
#define TANK_VENDOR_NODE_H

#include <linux/can.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "vendor_map.h"

/* Level frames of one instant at most (h1's and h2's messages). */
#define VENDOR_NODE_LEVEL_FRAMES 2u

typedef struct {
    vendor_map_t map;
    double level_cm[2]; /* last sample of each transmitter (a shared message carries both) */
    bool fault[2];
    uint64_t encode_refused; /* values the bits could not hold (NaN): sent as 0 */
} vendor_node_t;

/* Takes a checked map (vendor_map_parse). */
void vendor_node_init(vendor_node_t *self, const vendor_map_t *map);

/* The level frames of an instant: sampled[i] says transmitter i has a new reading level_cm[i] (cm), fault[i]
 * whether it announces a fault. Writes up to VENDOR_NODE_LEVEL_FRAMES frames into out; returns their
 * number. */
size_t vendor_node_levels(vendor_node_t *self, const bool sampled[2], const double level_cm[2],
                          const bool fault[2], struct can_frame out[VENDOR_NODE_LEVEL_FRAMES]);

/* The drive's feedback frame: flow (cm^3/s) and whether the drive announces a fault. */
void vendor_node_drive(vendor_node_t *self, double flow_cm3s, bool fault, struct can_frame *out);

/* The ID of the command message. */
canid_t vendor_node_cmd_id(const vendor_node_t *self);

/* Decodes a command frame: true with flow (cm^3/s) and enable; false for a frame that is no command (not
 * the command's ID, shorter than its DLC, a flow outside the DBC's range). */
bool vendor_node_decode_cmd(const vendor_node_t *self, const struct can_frame *frame, double *flow_cm3s,
                            bool *enable);

#endif
