/*
 * Parser for the log format of `candump -l` (and `candump -L`): one frame per line,
 *   (1734148800.123456) vcan0 110#5C03A00B00000000
 * Classic CAN only: 3-digit standard IDs, 8-digit extended or error-frame IDs, up to 8 data bytes, remote
 * frames "R" with an optional DLC digit. CAN FD lines ("##") are reported as such. No allocation.
 */
#ifndef TANK_CANDUMP_LOG_H
#define TANK_CANDUMP_LOG_H

#include <linux/can.h>
#include <net/if.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "tank_error.h"

typedef enum {
    CANDUMP_LOG_OK = 0,
    CANDUMP_LOG_SKIP,  /* empty line or a '#' comment */
    CANDUMP_LOG_BAD,   /* not a candump -l line; err names what is wrong */
    CANDUMP_LOG_CAN_FD /* a CAN FD frame; this rig uses classic CAN */
} candump_log_status_t;

typedef struct {
    uint64_t ts_us;       /* timestamp, us (since the epoch for live captures) */
    char iface[IFNAMSIZ]; /* interface name as logged */
    struct can_frame frame;
} candump_log_entry_t;

/* Parses one line (a trailing newline is allowed). On CANDUMP_LOG_BAD, err (may be NULL) gets a short
 * reason such as "data: odd number of hex digits"; the parser sees one line, so the caller places it
 * (tank_error_locate with the file and line). */
candump_log_status_t candump_log_parse(const char *line, candump_log_entry_t *out, tank_error_t *err);

#endif
