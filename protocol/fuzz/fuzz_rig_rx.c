/*
 * libFuzzer target for the receive path: arbitrary bytes become a sequence of can_frame structs (with a time
 * step each) fed through rig_decode, rig_rx_process, rig_rx_poll_timeouts and the text formatter.
 *
 * Input: repeated records of 1 + sizeof(struct can_frame) bytes: a control byte (time step in ms, CRC fix-up
 * flag) and the raw frame (any can_id flags, any can_dlc 0..255, any data). Besides "no crash, no sanitizer
 * report" it checks that a frame that decodes re-encodes to a frame that decodes to the same message. The
 * same bytes also fill a typed message (arbitrary doubles, NaN and infinities included, arbitrary enum
 * values) for rig_encode: what it accepts must decode.
 */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "rig.h"
#include "rig_rx.h"
#include "rig_text.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void check_reencode(const rig_msg_t *msg)
{
    rig_tx_state_t tx;
    rig_tx_init(&tx);
    const canid_t id = rig_can_id(msg->kind, msg->node);
    const rig_frame_info_t *info = rig_frame_info(id);
    if (info == NULL) {
        abort();
    }
    if (info->e2e && !rig_tx_set_counter(&tx, id, msg->e2e_counter)) {
        abort();
    }
    struct can_frame f;
    if (rig_encode(msg, &tx, &f, NULL) != RIG_OK) {
        abort(); /* decode accepted a value that encode refuses */
    }
    rig_msg_t again;
    if (rig_decode(&f, &again) != RIG_OK || memcmp(&again, msg, sizeof again) != 0) {
        abort();
    }
}

static double as_double(const uint8_t *p)
{
    double v;
    memcpy(&v, p, sizeof v);
    return v;
}

static uint32_t as_u32(const uint8_t *p)
{
    uint32_t v;
    memcpy(&v, p, sizeof v);
    return v;
}

/* rec: 16 bytes. Enum fields get any int; bools only 0/1 (anything else would be undefined behaviour). */
static void fuzz_encode(const uint8_t *rec, rig_tx_state_t *tx)
{
    const rig_frame_info_t *info = rig_frame_at(rec[0] % rig_frame_count());
    rig_msg_t m;
    memset(&m, 0, sizeof m);
    m.kind = info->kind;
    m.node = info->node;
    const double x = as_double(rec + 8);
    const int e = (int)(int8_t)rec[1];
    switch (m.kind) {
    case RIG_MSG_SYNC:
        m.sync.counter = rec[2];
        break;
    case RIG_MSG_EMCY:
        m.emcy.code = (uint16_t)as_u32(rec + 2);
        m.emcy.severity = (rig_severity_t)e;
        m.emcy.info = as_u32(rec + 4);
        break;
    case RIG_MSG_PUMP_CMD:
        m.pump_cmd =
            (rig_pump_cmd_t){.flow_cm3s = x, .enable = (rec[2] & 1u) != 0u, .mode = (rig_pump_mode_t)e};
        break;
    case RIG_MSG_LEVEL:
        m.level = (rig_level_t){.level_cm = x, .status = rec[2]};
        break;
    case RIG_MSG_PUMP_FB:
        m.pump_fb = (rig_pump_fb_t){
            .flow_cm3s = x, .status = (rig_pump_state_t)e, .faults = rec[2], .sync_echo = rec[3]};
        break;
    case RIG_MSG_SETPOINT:
        m.setpoint.h2_cm = x;
        break;
    case RIG_MSG_CTRL_CMD:
        m.ctrl_cmd =
            (rig_ctrl_cmd_t){.command = (rig_ctrl_command_t)e, .algorithm = (rig_algorithm_t)(int8_t)rec[2]};
        break;
    case RIG_MSG_CTRL_STATUS:
        m.ctrl_status = (rig_ctrl_status_t){.state = (rig_ctrl_state_t)e,
                                            .algorithm = (rig_algorithm_t)(int8_t)rec[2],
                                            .h2_setpoint_cm = x,
                                            .faults = as_u32(rec + 4)};
        break;
    case RIG_MSG_HEARTBEAT:
        m.heartbeat = (rig_heartbeat_t){.state = (rig_nmt_state_t)e, .fault = (rec[2] & 1u) != 0u};
        break;
    case RIG_MSG_LEVEL_SWITCH:
        m.level_switch =
            (rig_level_switch_t){.tank = {(rig_switch_state_t)e, (rig_switch_state_t)(int8_t)rec[2]},
                                 .not_ready = (rec[3] & 1u) != 0u};
        break;
    case RIG_MSG_NODE_INFO:
        m.node_info = (rig_node_info_t){
            .protocol_major = (uint8_t)e, .protocol_minor = rec[2], .layout_hash = as_u32(rec + 4)};
        break;
    case RIG_MSG_NONE:
        abort();
    }
    struct can_frame f;
    const rig_status_t st = rig_encode(&m, tx, &f, NULL);
    rig_msg_t back;
    if (st == RIG_OK && rig_decode(&f, &back) != RIG_OK) {
        abort(); /* encode produced a frame decode rejects */
    }
    if (st != RIG_OK && st != RIG_ERR_RANGE) {
        abort();
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    rig_rx_stream_config_t streams[RIG_RX_MAX_STREAMS];
    for (size_t i = 0; i < rig_frame_count(); ++i) {
        const rig_frame_info_t *info = rig_frame_at(i);
        streams[i] = (rig_rx_stream_config_t){
            .id = info->id,
            .timeout_us = info->cycle_ms == 0u ? 500000u : (uint64_t)info->cycle_ms * 3000u,
            .max_delta = (uint8_t)(1u + i % 3u),
            .event_driven = info->cycle_ms == 0u,
        };
    }
    const rig_rx_config_t cfg = {.streams = streams, .n_streams = rig_frame_count()};
    rig_rx_t rx;
    if (rig_rx_init(&rx, &cfg) != RIG_OK) {
        abort();
    }
    rig_tx_state_t tx;
    rig_tx_init(&tx);
    uint64_t now_us = 0;
    const size_t rec = 1u + sizeof(struct can_frame);
    for (size_t off = 0; off + rec <= size; off += rec) {
        /* Bit 7 of the step byte: give the frame a valid E2E CRC, so the fuzzer gets past the CRC check (1 in
         * 256 by chance) to the counter and signal checks. Bits 0..6: time step in ms. */
        now_us += (uint64_t)(data[off] & 0x7Fu) * 1000u;
        struct can_frame f;
        memcpy(&f, data + off + 1u, sizeof f);
        if ((data[off] & 0x80u) != 0u && f.can_dlc >= 1u && f.can_dlc <= CAN_MAX_DLEN) {
            f.data[0] = e2e_payload_crc((uint16_t)(f.can_id & CAN_SFF_MASK), f.data, f.can_dlc);
        }
        rig_msg_t msg;
        const rig_status_t st = rig_decode(&f, &msg);
        if (st == RIG_OK) {
            check_reencode(&msg);
        }
        e2e_verdict_t verdict;
        const rig_status_t rst = rig_rx_process(&rx, &f, now_us, &msg, &verdict);
        if ((unsigned)rst >= RIG_STATUS_COUNT || (unsigned)verdict >= E2E_VERDICT_COUNT) {
            abort();
        }
        char line[RIG_TEXT_LINE_MAX];
        (void)rig_text_frame_line(line, sizeof line, now_us, &f, rst, &msg, verdict);
        canid_t ids[4];
        (void)rig_rx_poll_timeouts(&rx, now_us, ids, 4);
        fuzz_encode(data + off + 1u, &tx);
    }
    return 0;
}
