/*
 * End-to-end protection of CAN payloads after AUTOSAR E2E Profile 11 (both data-ID nibbles implicit):
 *
 *   byte 0              CRC-8 SAE J1850 (poly 0x1D, init 0xFF, xor-out 0xFF) over
 *                       data ID low byte, data ID high byte, payload bytes 1..len-1
 *   byte 1, bits 0..3   alive counter 0..14; 15 is never sent
 *
 * The sender keeps one e2e_tx_t per stream; the receiver keeps one e2e_checker_t per stream. Neither
 * allocates; both are plain structs the caller owns. Time comes in as now_us arguments (any monotonic
 * microsecond clock, e.g. tank_clock_t), so tests drive the timeout with a fake clock.
 */
#ifndef TANK_E2E_H
#define TANK_E2E_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* Highest alive counter value; the counter runs 0, 1, ..., 14, 0, ... (modulo 15). */
#define E2E_COUNTER_MAX 14u
/* Smallest protected payload: CRC byte plus counter byte. Classic CAN caps payloads at 8 bytes. */
#define E2E_MIN_LEN 2u
#define E2E_MAX_LEN 8u

/* Receiver verdict for one frame (e2e_check) or one supervision poll (e2e_poll_timeout). */
typedef enum {
    /* Not E2E-checked (a stream without protection, or a frame rejected before the check). */
    E2E_NONE = 0,
    /* First valid frame after init, after a timeout or after a gap longer than the timeout: the counter
     * becomes the reference; data usable. */
    E2E_INITIAL,
    /* Counter advanced by 1..max_delta with a good CRC; data usable. result.lost_frames = delta - 1. */
    E2E_OK,
    /* Same counter as the last accepted frame: a duplicate; data must not be used, timeout not refreshed. */
    E2E_REPEATED,
    /* Counter advanced by more than max_delta (result.lost_frames = delta - 1), or is 15. The CRC is good
     * and the counter becomes the new reference, but frames were lost: the caller decides (the controller
     * treats it as a stale sample). */
    E2E_WRONG_SEQUENCE,
    /* CRC mismatch, or a payload shorter than 2 / longer than 8 bytes; nothing of the frame is used. */
    E2E_CRC_ERROR,
    /* No new data (INITIAL, OK or WRONG_SEQUENCE) for longer than the configured timeout. */
    E2E_TIMEOUT,
    /* The stream has no E2E at all (a CiA 401 module's PDO, a vendor's frame): never produced by e2e_check.
     * The data are usable, but nothing proves they are fresh, in sequence or uncorrupted beyond the CAN CRC:
     * only the receiver's timeouts and plausibility checks guard them (docs/protocol.md). */
    E2E_UNPROTECTED,
    E2E_VERDICT_COUNT
} e2e_verdict_t;

/* Sender side of one stream. */
typedef struct {
    uint8_t counter; /* next alive counter to send, 0..14 */
} e2e_tx_t;

typedef struct {
    uint16_t data_id;    /* the stream's data ID; this project uses the CAN ID */
    uint64_t timeout_us; /* max age of the newest data before TIMEOUT; 0 disables the timeout */
    uint8_t max_delta;   /* largest counter step still OK, 1..14; 1 = any lost frame is WRONG_SEQUENCE */
    /* Event-driven stream (SETPOINT_CMD, EMCY): silence is normal, so never TIMEOUT (neither polled nor
     * counted); a frame arriving more than timeout_us after the previous new data is still INITIAL. This
     * lets separate sender processes (tank-bus send-setpoint) each start at counter 0. */
    bool event_driven;
} e2e_checker_config_t;

/* Verdict counters of one checker; they only grow. */
typedef struct {
    uint64_t verdicts[E2E_VERDICT_COUNT]; /* indexed by e2e_verdict_t; TIMEOUT counts episodes, not polls */
    uint64_t lost_frames;                 /* sum of lost_frames over OK and WRONG_SEQUENCE verdicts */
} e2e_counters_t;

/* Receiver side of one stream. Fields are private; read counters through e2e_checker_counters(). */
typedef struct {
    e2e_checker_config_t cfg;
    bool synced;          /* a reference counter exists */
    uint8_t last_counter; /* reference counter, 0..14 */
    bool armed;           /* the timeout reference time is set */
    bool timed_out;       /* currently in a timeout episode */
    uint64_t last_new_us; /* time of the newest data (or of the first poll) */
    e2e_counters_t counters;
} e2e_checker_t;

/* Details of one e2e_check. */
typedef struct {
    e2e_verdict_t verdict;
    uint8_t counter;     /* received alive counter (low nibble of byte 1); 0 if the payload was too short */
    uint8_t lost_frames; /* frames missed before this one (OK or WRONG_SEQUENCE), else 0 */
} e2e_result_t;

/* CRC-8 SAE J1850 of len bytes (init 0xFF, xor-out 0xFF): "123456789" gives 0x4B. data may be NULL if len 0.
 */
uint8_t e2e_crc8_j1850(const uint8_t *data, size_t len);

/* The Profile 11 CRC of a payload: over data_id (low, high) and payload[1..len-1]. len must be >= 1. */
uint8_t e2e_payload_crc(uint16_t data_id, const uint8_t *payload, size_t len);

/* Starts a sender stream at counter 0. */
void e2e_tx_init(e2e_tx_t *self);

/* Writes the alive counter into the low nibble of payload[1] (keeping its high nibble, which belongs to
 * signals), then the CRC into payload[0], and advances the counter (14 -> 0). Returns false, touching
 * nothing, when payload is NULL or len is outside 2..8. */
bool e2e_protect(e2e_tx_t *self, uint16_t data_id, uint8_t *payload, size_t len);

/* Starts a receiver stream: no reference counter, timeout not armed, counters zero.
 * Returns false (self untouched) when cfg is NULL or max_delta is outside 1..14. */
bool e2e_checker_init(e2e_checker_t *self, const e2e_checker_config_t *cfg);

/* Checks one received payload at time now_us and updates the reference counter, the timeout reference and
 * the verdict counters. result may be NULL. A frame arriving while timed out, or more than timeout_us after
 * the previous new data, re-synchronises: INITIAL (on a cyclic stream that gap counts as a TIMEOUT episode
 * even if e2e_poll_timeout was not called during it). */
e2e_verdict_t e2e_check(e2e_checker_t *self, const uint8_t *payload, size_t len, uint64_t now_us,
                        e2e_result_t *result);

/* Records new data on a stream that has no E2E protection, so its timeout is still supervised. */
void e2e_checker_refresh(e2e_checker_t *self, uint64_t now_us);

/* Timeout supervision: returns E2E_TIMEOUT while no new data arrived for more than timeout_us, else E2E_OK.
 * The first call (or first frame) arms the reference time, so a stream that never sends times out
 * timeout_us after supervision began. Counts one TIMEOUT per episode. Always E2E_OK if timeout_us is 0 or
 * the stream is event-driven. */
e2e_verdict_t e2e_poll_timeout(e2e_checker_t *self, uint64_t now_us);

/* True while the stream is in a timeout episode (set by e2e_poll_timeout, cleared by new data). */
bool e2e_checker_timed_out(const e2e_checker_t *self);

/* The checker's verdict counters (lifetime of the checker). */
const e2e_counters_t *e2e_checker_counters(const e2e_checker_t *self);

/* Upper-case name of a verdict ("OK", "WRONG_SEQUENCE", ...); "INVALID" for a value outside the enum. */
const char *e2e_verdict_name(e2e_verdict_t verdict);

#endif
