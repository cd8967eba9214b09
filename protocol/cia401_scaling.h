/*
 * cia401_scaling: the raw-value scaling of a CANopen CiA 401 I/O module (rig.profile = cia401,
 * docs/real-rig.md "CANopen CiA 401 I/O module"), checked once for the controller's master
 * (controller/canopen_master.h) and the emulated module (plant_emulator/cia401_node.h), which read the
 * same [cia401] keys.
 *
 * Each line is given by two raw values (INTEGER16 counts, as doubles): the analogue inputs (0x6401) by
 * cia401.ai_raw_4ma / ai_raw_20ma, the raw values at 4 and 20 mA; the analogue output (0x6411) by
 * cia401.ao_raw_zero / ao_raw_full, the raw values at 0 flow and at cia401.ao_flow_full. The two of a pair
 * must be finite and at least one count apart, or the line through them has no slope to divide by.
 *
 * Pure: no allocation, no global state.
 */
#ifndef TANK_PROTOCOL_CIA401_SCALING_H
#define TANK_PROTOCOL_CIA401_SCALING_H

#include "tank_error.h"

typedef enum {
    CIA401_SCALING_OK = 0,
    CIA401_SCALING_ERR_PAIR, /* a pair not finite or less than one count apart (err names the keys) */
} cia401_scaling_status_t;

/* Checks both pairs, inputs first. On failure err (may be NULL) names the pair's keys and values and what
 * is allowed: "cia401.ai_raw_4ma = 4000 and cia401.ai_raw_20ma = 4000: ...; allowed: ...". */
cia401_scaling_status_t cia401_scaling_check(double ai_raw_4ma, double ai_raw_20ma, double ao_raw_zero,
                                             double ao_raw_full, tank_error_t *err);

#endif
