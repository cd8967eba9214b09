#include "vendor_node.h"

#include <math.h>
#include <string.h>

void vendor_node_init(vendor_node_t *self, const vendor_map_t *map)
{
    memset(self, 0, sizeof *self);
    self->map = *map;
}

/* value held to the signal's range (the DBC's [min, max]; none given: what the bits hold is checked by the
 * codec). */
static double vendor_node_clamp(const signal_codec_t *sig, double value)
{
    if (sig->min < sig->max) {
        return fmin(fmax(value, sig->min), sig->max);
    }
    return value;
}

/* Writes value into s's bits of data; a value the bits cannot hold leaves them 0 (a transmitter's
 * saturated reading is within the DBC's range, which the clamp keeps). */
static void vendor_node_put(vendor_node_t *self, vendor_map_signal_t s, double value, uint8_t *data)
{
    const vendor_map_t *map = &self->map;
    if (map->mapped[s] &&
        signal_codec_encode(&map->sig[s], vendor_node_clamp(&map->sig[s], value), data) != SIGNAL_CODEC_OK) {
        self->encode_refused++;
    }
}

/* The raw status value for healthy or faulty. */
static double vendor_node_status(const vendor_map_t *map, vendor_map_signal_t s, bool fault)
{
    const int64_t ok = map->ok[s];
    if (!fault) {
        return (double)ok;
    }
    const signal_codec_t *sig = &map->sig[s];
    const int64_t top =
        sig->is_signed ? (INT64_C(1) << (sig->length - 1u)) - 1 : (INT64_C(1) << sig->length) - 1;
    return (double)(ok < top ? ok + 1 : ok - 1);
}

static void vendor_node_frame(const signal_codec_t *sig, struct can_frame *out)
{
    memset(out, 0, sizeof *out);
    out->can_id = (canid_t)sig->can_id;
    out->can_dlc = sig->dlc;
}

size_t vendor_node_levels(vendor_node_t *self, const bool sampled[2], const double level_cm[2],
                          const bool fault[2], struct can_frame out[VENDOR_NODE_LEVEL_FRAMES])
{
    static const vendor_map_signal_t levels[2] = {VENDOR_MAP_H1, VENDOR_MAP_H2};
    static const vendor_map_signal_t statuses[2] = {VENDOR_MAP_H1_STATUS, VENDOR_MAP_H2_STATUS};
    for (int i = 0; i < 2; i++) {
        if (sampled[i]) {
            self->level_cm[i] = level_cm[i];
            self->fault[i] = fault[i];
        }
    }
    const bool shared = self->map.sig[VENDOR_MAP_H1].can_id == self->map.sig[VENDOR_MAP_H2].can_id;
    size_t n = 0;
    for (int i = 0; i < 2; i++) {
        if (!sampled[i] || (shared && i == 1 && sampled[0])) {
            continue; /* a shared message goes out once */
        }
        struct can_frame *f = &out[n++];
        vendor_node_frame(&self->map.sig[levels[i]], f);
        for (int j = 0; j < 2; j++) {
            if (j == i || shared) {
                vendor_node_put(self, levels[j], self->level_cm[j], f->data);
                vendor_node_put(self, statuses[j],
                                vendor_node_status(&self->map, statuses[j], self->fault[j]), f->data);
            }
        }
    }
    return n;
}

void vendor_node_drive(vendor_node_t *self, double flow_cm3s, bool fault, struct can_frame *out)
{
    vendor_node_frame(&self->map.sig[VENDOR_MAP_FLOW_FB], out);
    vendor_node_put(self, VENDOR_MAP_FLOW_FB, flow_cm3s, out->data);
    vendor_node_put(self, VENDOR_MAP_PUMP_FAULT, vendor_node_status(&self->map, VENDOR_MAP_PUMP_FAULT, fault),
                    out->data);
}

canid_t vendor_node_cmd_id(const vendor_node_t *self)
{
    return (canid_t)self->map.sig[VENDOR_MAP_FLOW_CMD].can_id;
}

bool vendor_node_decode_cmd(const vendor_node_t *self, const struct can_frame *frame, double *flow_cm3s,
                            bool *enable)
{
    const signal_codec_t *flow = &self->map.sig[VENDOR_MAP_FLOW_CMD];
    if ((frame->can_id & CAN_EFF_MASK) != vendor_node_cmd_id(self) ||
        (frame->can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG)) != 0u) {
        return false;
    }
    double q = 0.0;
    int64_t en = 0;
    if (signal_codec_decode(flow, frame->data, frame->can_dlc, &q) != SIGNAL_CODEC_OK ||
        signal_codec_get_raw(&self->map.sig[VENDOR_MAP_ENABLE], frame->data, frame->can_dlc, &en) !=
            SIGNAL_CODEC_OK) {
        return false;
    }
    if (flow->min < flow->max && !(q >= flow->min && q <= flow->max)) {
        return false;
    }
    *flow_cm3s = q;
    *enable = en != 0;
    return true;
}
