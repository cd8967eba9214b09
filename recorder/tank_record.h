/*
 * tank_record: the pure parts of tank-record, the run recorder of `hil run` (main.c has the sockets).
 *
 * tank-record writes, in one process, what `candump -L IFACE` and an LCM logger write: every CAN frame of
 * the interface as a candump log line and every LCM message of a udpm URL as an event of LCM's log format
 * (.lcmlog), both with the kernel's receive time. It reads whole batches per system call (recvmmsg) and
 * sleeps between batches, so one lockstep period costs it far less than a system call, where candump and a
 * Python LCM handler cost some 30 (each slow in the User-Mode Linux sandbox; docs/experiments.md).
 *
 * Formats:
 *   candump log line  "(SSSSSSSSSS.UUUUUU) IFACE ID#DATA\n" exactly as can-utils' candump -L writes it for
 *                     a classic frame: ID as 3 hex digits (standard), 8 (extended, or an error frame with
 *                     its flag), upper-case data bytes without separators, "R" for a remote frame with its
 *                     DLC digit when not 0.
 *   LCM datagram      LCM's udpm wire format: "LC02" short messages (big-endian magic, sequence number, the
 *                     NUL-terminated channel, the payload). "LC03" fragments carry messages above 65,499
 *                     bytes, which nothing in this project publishes (the C publishers encode into 8 KiB):
 *                     they are counted and reported, not recorded.
 *   LCM log event     28-byte big-endian header (sync word 0xEDA1DA01, event number, timestamp us,
 *                     channel length, data length), the channel, the data: what lcm.EventLog reads.
 *
 * No allocation, no global state.
 */
#ifndef TANK_RECORD_H
#define TANK_RECORD_H

#include <linux/can.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "tank_error.h"

/* Longest candump log line tank_record_candump_line writes, including the newline and the NUL. */
#define TANK_RECORD_CANDUMP_LINE_MAX 80u
/* Bytes of an LCM log event header. */
#define TANK_RECORD_EVENT_HEADER 28u
/* Longest channel name LCM allows (lcm.h: LCM_MAX_CHANNEL_NAME_LENGTH). */
#define TANK_RECORD_CHANNEL_MAX 63u

typedef enum {
    TANK_RECORD_OK = 0,
    TANK_RECORD_FRAGMENT, /* an LC03 fragment of a message above 65,499 bytes: not recorded */
    TANK_RECORD_BAD,      /* not an LCM datagram (too short, other magic, channel not terminated) */
} tank_record_status_t;

/* An LCM udpm URL: group address and port (host byte order) and the receive buffer asked for. */
typedef struct {
    uint32_t group;         /* IPv4 multicast group, host byte order */
    uint16_t port;          /* UDP port */
    uint32_t recv_buf_size; /* bytes (recv_buf_size=N), 0 when not given */
} tank_record_udpm_t;

/* Parses "udpm://A.B.C.D:PORT?key=value&..." (an empty string or NULL: LCM's default
 * udpm://239.255.76.67:7667). Only udpm is recorded; ttl and other options are accepted and not needed
 * to receive. Returns false with err (may be NULL) naming what is wrong and what is allowed. */
bool tank_record_parse_udpm(const char *url, tank_record_udpm_t *out, tank_error_t *err);

/* Splits one received datagram (buf, len bytes) into channel (not terminated, *channel_len bytes) and
 * payload. Pointers point into buf. */
tank_record_status_t tank_record_lcm_datagram(const uint8_t *buf, size_t len, const char **channel,
                                              size_t *channel_len, const uint8_t **data, size_t *data_len);

/* Writes the 28-byte event header of an LCM log event into out. */
void tank_record_event_header(uint8_t out[TANK_RECORD_EVENT_HEADER], uint64_t event_number, int64_t utime_us,
                              uint32_t channel_len, uint32_t data_len);

/* Writes the candump -L line of frame, received at sec.usec (kernel receive time), into buf (cap >=
 * TANK_RECORD_CANDUMP_LINE_MAX). Returns the line's length without the NUL, 0 when iface is longer than
 * IFNAMSIZ - 1 or cap is too small. */
size_t tank_record_candump_line(char *buf, size_t cap, int64_t sec, int64_t usec, const char *iface,
                                const struct can_frame *frame);

#endif
