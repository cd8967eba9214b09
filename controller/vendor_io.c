#include "vendor_io.h"

#include <string.h>

#include "rig.h"

void vendor_io_init(vendor_io_t *self, const vendor_map_t *map)
{
    memset(self, 0, sizeof *self);
    self->map = *map;
}

static canid_t vendor_io_id(const vendor_io_t *self, vendor_map_signal_t s)
{
    return (canid_t)self->map.sig[s].can_id;
}

bool vendor_io_owns(const vendor_io_t *self, canid_t id)
{
    return id == vendor_io_id(self, VENDOR_MAP_H1) || id == vendor_io_id(self, VENDOR_MAP_H2) ||
           id == vendor_io_id(self, VENDOR_MAP_FLOW_FB);
}

size_t vendor_io_rx_ids(const vendor_io_t *self, canid_t *ids, size_t cap)
{
    const vendor_map_signal_t rx[] = {VENDOR_MAP_H1, VENDOR_MAP_H2, VENDOR_MAP_FLOW_FB};
    size_t n = 0;
    for (size_t i = 0; i < sizeof rx / sizeof rx[0]; i++) {
        const canid_t id = vendor_io_id(self, rx[i]);
        bool seen = false;
        for (size_t j = 0; j < i; j++) {
            seen = seen || vendor_io_id(self, rx[j]) == id;
        }
        if (seen) {
            continue;
        }
        if (n < cap) {
            ids[n] = id;
        }
        n++;
    }
    return n;
}

/* The physical value of s in frame; false (counted) when the frame is short or the value outside the DBC's
 * range (min = max = 0: the bits' range, always within). */
static bool vendor_io_value(vendor_io_t *self, vendor_map_signal_t s, const struct can_frame *frame,
                            double *phys)
{
    const signal_codec_t *sig = &self->map.sig[s];
    if (signal_codec_decode(sig, frame->data, frame->can_dlc, phys) != SIGNAL_CODEC_OK) {
        self->stats.bad_dlc++;
        return false;
    }
    if (sig->min < sig->max && !(*phys >= sig->min && *phys <= sig->max)) {
        self->stats.out_of_range++;
        return false;
    }
    return true;
}

/* Whether status signal s (when mapped) says healthy; a status that cannot be read is not healthy. */
static bool vendor_io_healthy(const vendor_io_t *self, vendor_map_signal_t s, const struct can_frame *frame)
{
    if (!self->map.mapped[s]) {
        return true;
    }
    int64_t raw = 0;
    if (signal_codec_get_raw(&self->map.sig[s], frame->data, frame->can_dlc, &raw) != SIGNAL_CODEC_OK) {
        return false;
    }
    return vendor_map_status_ok(&self->map, s, raw);
}

void vendor_io_on_frame(vendor_io_t *self, const struct can_frame *frame, vendor_io_input_t *out)
{
    memset(out, 0, sizeof *out);
    const canid_t id = frame->can_id & CAN_EFF_MASK;
    if ((frame->can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG)) != 0u) {
        return; /* the map has 11-bit data frames only */
    }
    bool used = false;
    static const vendor_map_signal_t levels[2] = {VENDOR_MAP_H1, VENDOR_MAP_H2};
    static const vendor_map_signal_t statuses[2] = {VENDOR_MAP_H1_STATUS, VENDOR_MAP_H2_STATUS};
    for (int i = 0; i < 2; i++) {
        if (vendor_io_id(self, levels[i]) != id) {
            continue;
        }
        double h = 0.0;
        if (!vendor_io_value(self, levels[i], frame, &h)) {
            out->bad_level[i] = true;
            continue;
        }
        uint8_t flags = vendor_io_healthy(self, statuses[i], frame) ? 0u : RIG_LEVEL_SENSOR_FAULT;
        if (h < 0.0) {
            flags |= RIG_LEVEL_UNDER_RANGE;
            h = 0.0;
        } else if (h > RIG_LEVEL_MAX_CM) {
            flags |= RIG_LEVEL_OVER_RANGE;
            h = RIG_LEVEL_MAX_CM;
        }
        out->level[i] = true;
        out->level_cm[i] = h;
        out->level_flags[i] = flags;
        used = true;
    }
    if (vendor_io_id(self, VENDOR_MAP_FLOW_FB) == id) {
        double q = 0.0;
        if (!vendor_io_value(self, VENDOR_MAP_FLOW_FB, frame, &q)) {
            out->bad_pump_fb = true;
        } else {
            out->pump_fb = true;
            out->flow_cm3s = q;
            out->pump_state = !vendor_io_healthy(self, VENDOR_MAP_PUMP_FAULT, frame)
                                  ? (uint8_t)RIG_PUMP_FAULT
                                  : (uint8_t)(q > 0.0 ? RIG_PUMP_RUNNING : RIG_PUMP_STOPPED);
            out->sync_echo = self->sync_counter;
            used = true;
        }
    }
    if (used) {
        self->stats.frames++;
    }
}

void vendor_io_on_sync(vendor_io_t *self, uint8_t counter)
{
    self->sync_counter = counter;
}

vendor_io_status_t vendor_io_encode_cmd(vendor_io_t *self, double flow_cm3s, bool enable,
                                        struct can_frame *out)
{
    const signal_codec_t *flow = &self->map.sig[VENDOR_MAP_FLOW_CMD];
    const signal_codec_t *en = &self->map.sig[VENDOR_MAP_ENABLE];
    memset(out, 0, sizeof *out);
    out->can_id = (canid_t)flow->can_id;
    out->can_dlc = flow->dlc;
    if (signal_codec_encode(flow, flow_cm3s, out->data) == SIGNAL_CODEC_OK &&
        signal_codec_encode(en, enable ? 1.0 : 0.0, out->data) == SIGNAL_CODEC_OK) {
        return VENDOR_IO_OK;
    }
    self->stats.cmd_refused++;
    memset(out->data, 0, sizeof out->data);
    /* vendor_map_parse made sure flow 0 and enable 0 can be encoded; should they not, the frame stays 0. */
    if (signal_codec_encode(flow, 0.0, out->data) != SIGNAL_CODEC_OK ||
        signal_codec_encode(en, 0.0, out->data) != SIGNAL_CODEC_OK) {
        memset(out->data, 0, sizeof out->data);
    }
    return VENDOR_IO_ERR_RANGE;
}
