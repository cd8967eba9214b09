/*
 * libFuzzer target for the receive path: arbitrary bytes become a sequence of can_frame structs (with a time
 * step each) fed through rig_decode, rig_rx_process, rig_rx_poll_timeouts and the text formatter.
 *
 * Input: repeated records of 1 + sizeof(struct can_frame) bytes: a time step (in ms) and the raw frame (any
 * can_id flags, any can_dlc 0..255, any data). Besides "no crash, no sanitizer report" it checks that a frame
 * that decodes re-encodes to a frame that decodes to the same message.
 */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "rig.h"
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
    if (rig_encode(msg, &tx, &f) != RIG_OK) {
        abort(); /* decode accepted a value that encode refuses */
    }
    rig_msg_t again;
    if (rig_decode(&f, &again) != RIG_OK || memcmp(&again, msg, sizeof again) != 0) {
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
    uint64_t now_us = 0;
    const size_t rec = 1u + sizeof(struct can_frame);
    for (size_t off = 0; off + rec <= size; off += rec) {
        now_us += (uint64_t)data[off] * 1000u;
        struct can_frame f;
        memcpy(&f, data + off + 1u, sizeof f);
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
    }
    return 0;
}
