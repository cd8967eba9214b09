#include "vendor_map.h"

#include <stdio.h>

#include "rig.h"

static const char *const vendor_map_keys[VENDOR_MAP_COUNT] = {
    "h1", "h2", "flow_fb", "flow_cmd", "enable", "h1_status", "h2_status", "pump_fault",
};

const char *vendor_map_key(vendor_map_signal_t signal)
{
    return (unsigned)signal < VENDOR_MAP_COUNT ? vendor_map_keys[signal] : NULL;
}

static bool vendor_map_required(vendor_map_signal_t s)
{
    return s <= VENDOR_MAP_ENABLE;
}

static bool vendor_map_is_status(vendor_map_signal_t s)
{
    return s >= VENDOR_MAP_H1_STATUS;
}

/* The frame bits (bit b = bit b % 8 of byte b / 8) a layout occupies, walked in the DBC's order. */
static uint64_t vendor_map_bits(const signal_codec_t *sig)
{
    uint64_t mask = 0;
    unsigned p = sig->start_bit;
    for (unsigned i = 0; i < sig->length && p < 64u; i++) {
        mask |= UINT64_C(1) << p;
        if (sig->order == SIGNAL_CODEC_LITTLE_ENDIAN) {
            p++;
        } else {
            p = p % 8u == 0u ? p + 15u : p - 1u; /* after bit 0 of a byte comes bit 7 of the next */
        }
    }
    return mask;
}

/* Sets err and gives the refusal. */
#define VENDOR_MAP_REFUSE(...) (tank_error_set(err, __VA_ARGS__), VENDOR_MAP_ERR_CONFIG)

/* The signal whose message a status or a command signal must share. */
static vendor_map_signal_t vendor_map_partner(vendor_map_signal_t s)
{
    switch (s) {
    case VENDOR_MAP_H1_STATUS:
        return VENDOR_MAP_H1;
    case VENDOR_MAP_H2_STATUS:
        return VENDOR_MAP_H2;
    case VENDOR_MAP_PUMP_FAULT:
        return VENDOR_MAP_FLOW_FB;
    case VENDOR_MAP_ENABLE:
        return VENDOR_MAP_FLOW_CMD;
    case VENDOR_MAP_H1:
    case VENDOR_MAP_H2:
    case VENDOR_MAP_FLOW_FB:
    case VENDOR_MAP_FLOW_CMD:
    case VENDOR_MAP_COUNT:
        break;
    }
    return VENDOR_MAP_COUNT;
}

vendor_map_status_t vendor_map_parse(const char *const text[VENDOR_MAP_COUNT],
                                     const int64_t ok[VENDOR_MAP_COUNT], vendor_map_t *out, tank_error_t *err)
{
    *out = (vendor_map_t){0};
    for (int i = 0; i < (int)VENDOR_MAP_COUNT; i++) {
        const vendor_map_signal_t s = (vendor_map_signal_t)i;
        char name[32];
        (void)snprintf(name, sizeof name, "vendor.%s", vendor_map_keys[i]);
        if (text[i] == NULL || text[i][0] == '\0') {
            if (vendor_map_required(s)) {
                return VENDOR_MAP_REFUSE("%s is empty: rig.profile = vendor needs h1, h2, flow_fb, flow_cmd "
                                         "and enable mapped (`scripts/hil vendor-map` writes them)",
                                         name);
            }
            continue;
        }
        if (signal_codec_parse(text[i], &out->sig[i], name, err) != SIGNAL_CODEC_OK) {
            return VENDOR_MAP_ERR_CONFIG;
        }
        const signal_codec_t *g = &out->sig[i];
        if (rig_frame_info(g->can_id) != NULL) {
            tank_error_set(err,
                           "%s: ID 0x%03X is %s of protocol/tank_rig.dbc, which stays on the bus in the "
                           "vendor profile; allowed: an ID that is not in tank_rig.dbc",
                           name, (unsigned)g->can_id, rig_frame_info(g->can_id)->name);
            return VENDOR_MAP_ERR_CONFIG;
        }
        if (vendor_map_is_status(s)) {
            const int64_t hi =
                g->is_signed ? (INT64_C(1) << (g->length - 1u)) - 1 : (INT64_C(1) << g->length) - 1;
            const int64_t lo = g->is_signed ? -(INT64_C(1) << (g->length - 1u)) : 0;
            if (ok[i] < lo || ok[i] > hi) {
                tank_error_set(
                    err, "vendor.%s_ok = %lld does not fit the %u-bit signal; allowed: %lld .. %lld",
                    vendor_map_keys[i], (long long)ok[i], (unsigned)g->length, (long long)lo, (long long)hi);
                return VENDOR_MAP_ERR_CONFIG;
            }
            out->ok[i] = ok[i];
        }
        out->mapped[i] = true;
    }
    for (int i = 0; i < (int)VENDOR_MAP_COUNT; i++) {
        const vendor_map_signal_t p = vendor_map_partner((vendor_map_signal_t)i);
        if (out->mapped[i] && p != VENDOR_MAP_COUNT && out->sig[i].can_id != out->sig[p].can_id) {
            tank_error_set(
                err, "vendor.%s (ID 0x%03X) is not in the message of vendor.%s (ID 0x%03X); allowed: %s",
                vendor_map_keys[i], (unsigned)out->sig[i].can_id, vendor_map_keys[p],
                (unsigned)out->sig[p].can_id,
                i == VENDOR_MAP_ENABLE ? "one pump command frame with both"
                                       : "a status in the frame of the value it qualifies");
            return VENDOR_MAP_ERR_CONFIG;
        }
    }
    const uint32_t fb = out->sig[VENDOR_MAP_FLOW_FB].can_id;
    const uint32_t cmd = out->sig[VENDOR_MAP_FLOW_CMD].can_id;
    if (fb == out->sig[VENDOR_MAP_H1].can_id || fb == out->sig[VENDOR_MAP_H2].can_id) {
        return VENDOR_MAP_REFUSE("vendor.flow_fb: its message carries a level too; allowed: a pump feedback "
                                 "message of its own (it is the period's last frame, the lockstep echo)");
    }
    for (int i = VENDOR_MAP_H1; i <= VENDOR_MAP_FLOW_FB; i++) {
        if (out->sig[i].can_id == cmd) {
            return VENDOR_MAP_REFUSE(
                "vendor.%s: its message is the pump command's (vendor.flow_cmd); allowed: "
                "a received message other than the one the controller sends",
                vendor_map_keys[i]);
        }
    }
    /* The safe command must be expressible: flow 0 with enable off (and enable on for running). */
    uint8_t probe[SIGNAL_CODEC_MAX_DLC] = {0};
    if (signal_codec_encode(&out->sig[VENDOR_MAP_FLOW_CMD], 0.0, probe) != SIGNAL_CODEC_OK ||
        signal_codec_encode(&out->sig[VENDOR_MAP_ENABLE], 0.0, probe) != SIGNAL_CODEC_OK ||
        signal_codec_encode(&out->sig[VENDOR_MAP_ENABLE], 1.0, probe) != SIGNAL_CODEC_OK) {
        return VENDOR_MAP_REFUSE(
            "vendor.flow_cmd / vendor.enable: the command cannot say flow 0 and enable 0 "
            "or 1; allowed: a flow range that holds 0 and an enable that holds 0 and 1");
    }
    /* Signals of one message: one DLC, one cycle, no shared bits. */
    for (int i = 0; i < (int)VENDOR_MAP_COUNT; i++) {
        for (int j = i + 1; j < (int)VENDOR_MAP_COUNT; j++) {
            const signal_codec_t *a = &out->sig[i];
            const signal_codec_t *b = &out->sig[j];
            if (!out->mapped[i] || !out->mapped[j] || a->can_id != b->can_id) {
                continue;
            }
            if (a->dlc != b->dlc || a->cycle_ms != b->cycle_ms) {
                return VENDOR_MAP_REFUSE("vendor.%s and vendor.%s are in one message but give different dlc "
                                         "or cycle_ms; allowed: the message's own values for both",
                                         vendor_map_keys[i], vendor_map_keys[j]);
            }
            if ((vendor_map_bits(a) & vendor_map_bits(b)) != 0u) {
                return VENDOR_MAP_REFUSE("vendor.%s and vendor.%s share bits of their message; allowed: "
                                         "signals that do not overlap",
                                         vendor_map_keys[i], vendor_map_keys[j]);
            }
        }
    }
    tank_error_clear(err);
    return VENDOR_MAP_OK;
}

bool vendor_map_status_ok(const vendor_map_t *map, vendor_map_signal_t status, int64_t raw)
{
    return !map->mapped[status] || raw == map->ok[status];
}
