#include "rig_rx.h"

#include <string.h>

rig_status_t rig_rx_init(rig_rx_t *rx, const rig_rx_config_t *cfg)
{
    if (rx == NULL || cfg == NULL || (cfg->streams == NULL && cfg->n_streams > 0u)) {
        return RIG_ERR_NULL;
    }
    if (cfg->n_streams == 0u || cfg->n_streams > RIG_RX_MAX_STREAMS) {
        return RIG_ERR_CONFIG;
    }
    memset(rx, 0, sizeof *rx);
    for (size_t i = 0; i < cfg->n_streams; ++i) {
        const rig_rx_stream_config_t *sc = &cfg->streams[i];
        const rig_frame_info_t *info = rig_frame_info(sc->id);
        if (info == NULL) {
            return RIG_ERR_CONFIG;
        }
        for (size_t j = 0; j < i; ++j) {
            if (rx->streams[j].info == info) {
                return RIG_ERR_CONFIG;
            }
        }
        const e2e_checker_config_t ecfg = {
            .data_id = (uint16_t)info->id,
            .timeout_us = sc->timeout_us,
            .max_delta = sc->max_delta == 0u ? 1u : sc->max_delta,
            .event_driven = sc->event_driven,
        };
        if (!e2e_checker_init(&rx->streams[i].checker, &ecfg)) {
            return RIG_ERR_CONFIG;
        }
        rx->streams[i].info = info;
    }
    rx->n_streams = cfg->n_streams;
    return RIG_OK;
}

static rig_rx_stream_t *find_stream(rig_rx_t *rx, canid_t id)
{
    for (size_t i = 0; i < rx->n_streams; ++i) {
        if (rx->streams[i].info->id == id) {
            return &rx->streams[i];
        }
    }
    return NULL;
}

rig_status_t rig_rx_process(rig_rx_t *rx, const struct can_frame *frame, uint64_t now_us, rig_msg_t *out,
                            e2e_verdict_t *verdict)
{
    e2e_verdict_t v = E2E_NONE;
    if (verdict != NULL) {
        *verdict = E2E_NONE;
    }
    if (rx == NULL || frame == NULL || out == NULL) {
        return RIG_ERR_NULL;
    }
    memset(out, 0, sizeof *out);
    const rig_frame_info_t *known = rig_frame_of(frame);
    if (known == NULL) {
        rx->unknown_frames++;
        return RIG_ERR_UNKNOWN_ID;
    }
    rig_rx_stream_t *stream = find_stream(rx, known->id);
    if (stream == NULL) {
        rx->unsubscribed_frames++;
        out->kind = known->kind;
        out->node = known->node;
        return RIG_ERR_NOT_SUBSCRIBED;
    }
    const rig_frame_info_t *info = stream->info;
    stream->stats.frames++;
    const uint8_t dlc = frame->can_dlc <= CAN_MAX_DLEN ? frame->can_dlc : CAN_MAX_DLEN;
    stream->stats.bytes += dlc;
    if (frame->can_dlc == info->dlc) {
        if (info->e2e) {
            e2e_result_t res;
            v = e2e_check(&stream->checker, frame->data, info->dlc, now_us, &res);
            stream->stats.e2e[v]++;
            stream->stats.lost_frames += res.lost_frames;
            /* A gap judged by e2e_check counts as a TIMEOUT episode too. */
            stream->stats.e2e[E2E_TIMEOUT] = e2e_checker_counters(&stream->checker)->verdicts[E2E_TIMEOUT];
        } else {
            e2e_checker_refresh(&stream->checker, now_us);
        }
    }
    const rig_status_t st = rig_decode(frame, out);
    if (st != RIG_OK) {
        stream->stats.drops++;
        if (st == RIG_ERR_DLC || st == RIG_ERR_RANGE) {
            stream->stats.decode_errors++;
        }
    }
    if (verdict != NULL) {
        *verdict = v;
    }
    return st;
}

size_t rig_rx_poll_timeouts(rig_rx_t *rx, uint64_t now_us, canid_t *timed_out, size_t cap)
{
    size_t n = 0;
    for (size_t i = 0; i < rx->n_streams; ++i) {
        rig_rx_stream_t *s = &rx->streams[i];
        if (e2e_poll_timeout(&s->checker, now_us) == E2E_TIMEOUT) {
            if (timed_out != NULL && n < cap) {
                timed_out[n] = s->info->id;
            }
            ++n;
        }
        s->stats.e2e[E2E_TIMEOUT] = e2e_checker_counters(&s->checker)->verdicts[E2E_TIMEOUT];
    }
    return n;
}

const rig_stream_stats_t *rig_rx_stats(const rig_rx_t *rx, canid_t id)
{
    for (size_t i = 0; i < rx->n_streams; ++i) {
        if (rx->streams[i].info->id == id) {
            return &rx->streams[i].stats;
        }
    }
    return NULL;
}
