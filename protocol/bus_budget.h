/*
 * bus_budget: the worst-case load of a set of classic CAN frames (11-bit IDs) on a bus of a given bit rate.
 *
 * Bits of one data frame with n data bytes (ISO 11898-1):
 *   SOF 1, ID 11, RTR 1, IDE 1, r0 1, DLC 4, data 8n, CRC 15      34 + 8n bits that are bit-stuffed
 *   CRC delimiter 1, ACK 2, EOF 7                                  10 bits, not stuffed
 *   intermission 3                                                the bus is not free before it ends
 * = 47 + 8n bits without stuffing. A stuff bit follows every 5 equal bits; its worst case over the 34 + 8n
 * stuffed bits is floor((34 + 8n - 1) / 4) (a stuff bit itself starts the next run), so 8 bytes take
 * 111 .. 135 bits, 4 bytes 79 .. 95, 1 byte 55 .. 65.
 *
 * Frames sent once per control period (SYNC and what answers it) scale with the period; the others keep
 * their DBC cycle time. Event frames (cycle 0) are left out of the cyclic load and listed with 0.
 *
 * Pure functions: no allocation, no global state; the caller owns every array.
 */
#ifndef TANK_PROTOCOL_BUS_BUDGET_H
#define TANK_PROTOCOL_BUS_BUDGET_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "tank_error.h"

/* Bits of the frame outside the data field, intermission included; and the stuffed part without data. */
#define BUS_BUDGET_OVERHEAD_BITS 47u
#define BUS_BUDGET_STUFFED_BASE_BITS 34u
/* Largest classic CAN payload, bytes. */
#define BUS_BUDGET_MAX_DLC 8u

typedef enum {
    BUS_BUDGET_OK = 0,
    BUS_BUDGET_ERR_ARG,        /* NULL array, n = 0, period or bit rate not positive and finite */
    BUS_BUDGET_ERR_FRAME,      /* a frame's DLC above 8 (err names the frame) */
    BUS_BUDGET_ERR_UNREACHABLE /* min_period: the frames that do not scale already exceed the limit */
} bus_budget_status_t;

typedef struct {
    const char *name;  /* for messages only, may be NULL */
    uint8_t dlc;       /* data bytes, 0..8 */
    uint32_t cycle_ms; /* DBC GenMsgCycleTime; 0: sent on events, not in the cyclic load */
    bool per_period;   /* sent once per control period: its cycle is the period asked for, not cycle_ms */
} bus_budget_frame_t;

typedef struct {
    double rate_hz;        /* frames per second (0 for an event frame) */
    unsigned bits_nominal; /* 47 + 8 dlc */
    unsigned bits_worst;   /* bits_nominal + worst-case stuff bits */
    double bps_nominal;    /* rate_hz * bits_nominal, bit/s */
    double bps_worst;      /* rate_hz * bits_worst, bit/s */
} bus_budget_row_t;

typedef struct {
    double bps_nominal;  /* bit/s, no stuff bits */
    double bps_worst;    /* bit/s, worst-case stuffing of every frame */
    double load_nominal; /* bps_nominal / bit rate, 0..1 (above 1: the bus cannot carry it) */
    double load_worst;   /* bps_worst / bit rate */
} bus_budget_total_t;

/* Readable text of a status. Never NULL. */
const char *bus_budget_strerror(bus_budget_status_t status);

/* Bits on the bus of one classic 11-bit data frame with dlc bytes (dlc above 8 counts as 8), with the
 * worst-case stuff bits when worst_case. */
unsigned bus_budget_frame_bits(uint8_t dlc, bool worst_case);

/* Load of frames[0..n) at control period period_s (s) on a bus of bitrate_bps (bit/s). rows (may be NULL)
 * gets one row per frame. On failure err (may be NULL) says which argument or frame and what is allowed. */
bus_budget_status_t bus_budget_compute(const bus_budget_frame_t *frames, size_t n, double period_s,
                                       double bitrate_bps, bus_budget_row_t *rows, bus_budget_total_t *total,
                                       tank_error_t *err);

/* Shortest control period (s) at which the worst-case load stays at or below limit (a fraction, 0..1] of
 * bitrate_bps. BUS_BUDGET_ERR_UNREACHABLE when the frames that do not scale with the period already take
 * the limit (err gives their load). */
bus_budget_status_t bus_budget_min_period(const bus_budget_frame_t *frames, size_t n, double bitrate_bps,
                                          double limit, double *period_s, tank_error_t *err);

#endif
