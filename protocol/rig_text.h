/*
 * Human-readable text for decoded frames (tank-bus, logs): one line per frame with timestamp, ID, name,
 * signals in physical units and the E2E verdict. Pure formatting, no I/O, no allocation.
 */
#ifndef TANK_RIG_TEXT_H
#define TANK_RIG_TEXT_H

#include <linux/can.h>
#include <stddef.h>
#include <stdint.h>

#include "e2e.h"
#include "rig.h"

/* Longest line rig_text_frame_line writes, including the terminating NUL. */
#define RIG_TEXT_LINE_MAX 256u

/* Signals of a decoded message, e.g. "level=13.601 cm status=OK". Returns the length written (output
 * truncated, always NUL-terminated, when cap is too small). */
size_t rig_text_signals(const rig_msg_t *msg, char *buf, size_t cap);

/* One line for a received frame:
 *   "1734148800.123456 0x110 LEVEL1           cnt=3  level=13.601 cm status=OK  E2E=OK"
 * status and msg are what rig_decode/rig_rx_process returned; verdict the E2E verdict (E2E_NONE: the E2E
 * column is left out). For status != RIG_OK the raw bytes and the error (with the offending signal) are
 * shown instead of the signals. ts_us: microseconds since the epoch (0: no timestamp column value "-"). */
size_t rig_text_frame_line(char *buf, size_t cap, uint64_t ts_us, const struct can_frame *frame,
                           rig_status_t status, const rig_msg_t *msg, e2e_verdict_t verdict);

#endif
