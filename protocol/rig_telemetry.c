#include "rig_telemetry.h"

#include <stdio.h>
#include <string.h>

static int64_t to_i64(uint64_t v)
{
    return v > (uint64_t)INT64_MAX ? INT64_MAX : (int64_t)v;
}

static void fill_stream(rig_telemetry_t *self, size_t i, const rig_frame_info_t *info, bool rx,
                        const rig_stream_stats_t *s)
{
    tankhil_bus_stream_t *out = &self->streams[i];
    (void)snprintf(self->names[i], RIG_TELEMETRY_NAME_LEN, "%s", info->name);
    out->name = self->names[i];
    out->can_id = (int32_t)info->id;
    out->rx = rx ? 1 : 0;
    out->frames = to_i64(s->frames);
    out->bytes = to_i64(s->bytes);
    out->drops = to_i64(s->drops);
    out->e2e_ok = to_i64(s->e2e[E2E_OK] + s->e2e[E2E_INITIAL]);
    out->e2e_repeated = to_i64(s->e2e[E2E_REPEATED]);
    out->e2e_wrong_sequence = to_i64(s->e2e[E2E_WRONG_SEQUENCE]);
    out->e2e_lost_frames = to_i64(s->lost_frames);
    out->e2e_crc_error = to_i64(s->e2e[E2E_CRC_ERROR]);
    out->e2e_timeout = to_i64(s->e2e[E2E_TIMEOUT]);
    out->decode_errors = to_i64(s->decode_errors);
}

void rig_telemetry_fill(rig_telemetry_t *self, int64_t utime_us, const char *node, const char *iface,
                        const can_bus_stats_t *bus, const rig_rx_t *rx, const rig_tx_state_t *tx)
{
    memset(&self->msg, 0, sizeof self->msg);
    (void)snprintf(self->node, sizeof self->node, "%s", node != NULL ? node : "");
    (void)snprintf(self->iface, sizeof self->iface, "%s", iface != NULL ? iface : "");
    self->msg.utime = utime_us;
    self->msg.node = self->node;
    self->msg.iface = self->iface;
    if (bus != NULL) {
        self->msg.error_frames = to_i64(bus->error_frames);
        self->msg.bus_off = to_i64(bus->bus_off);
        self->msg.error_passive = to_i64(bus->error_passive);
        self->msg.rx_overflow = to_i64(bus->rx_overflow);
    }
    size_t n = 0;
    if (rx != NULL) {
        for (size_t i = 0; i < rx->n_streams && n < RIG_TELEMETRY_MAX_STREAMS; ++i) {
            fill_stream(self, n++, rx->streams[i].info, true, &rx->streams[i].stats);
        }
    }
    if (tx != NULL) {
        for (size_t i = 0; i < rig_frame_count() && n < RIG_TELEMETRY_MAX_STREAMS; ++i) {
            const rig_frame_info_t *info = rig_frame_at(i);
            const rig_stream_stats_t *s = rig_tx_stats(tx, info->id);
            if (s->frames > 0u || s->drops > 0u) {
                fill_stream(self, n++, info, false, s);
            }
        }
    }
    self->msg.num_streams = (int32_t)n;
    self->msg.streams = self->streams;
}
