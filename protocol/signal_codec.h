/*
 * signal_codec: one signal of a user's DBC, packed and unpacked at run time (the vendor profile,
 * docs/real-rig.md "A vendor DBC"). The layout comes from `scripts/hil vendor-map` (cantools parsed the DBC);
 * this module only checks it and moves bits. It has no DBC parser.
 *
 * Bit numbering is the DBC's: bit b is bit (b % 8) of byte (b / 8).
 *   little endian (Intel, @1): start_bit is the least significant bit; the signal grows to higher bits.
 *   big endian (Motorola, @0): start_bit is the most significant bit; the signal continues with the next
 *     lower bit of the same byte and then with bit 7 of the next byte (the DBC's "sawtooth" order).
 * phys = raw * factor + offset, raw two's complement when is_signed. Signals of 1..32 bits.
 *
 * Pure functions: no allocation, no global state; the caller owns every struct.
 */
#ifndef TANK_PROTOCOL_SIGNAL_CODEC_H
#define TANK_PROTOCOL_SIGNAL_CODEC_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "tank_error.h"

/* Longest signal this codec packs, bits; classic CAN payload, bytes. */
#define SIGNAL_CODEC_MAX_BITS 32u
#define SIGNAL_CODEC_MAX_DLC 8u
/* Longest text of one signal's layout (signal_codec_parse). */
#define SIGNAL_CODEC_TEXT_MAX 256u

typedef enum {
    SIGNAL_CODEC_OK = 0,
    SIGNAL_CODEC_ERR_LAYOUT, /* bad mapping: ID, DLC, bits outside the frame, length, factor (err says) */
    SIGNAL_CODEC_ERR_PARSE,  /* signal_codec_parse: unknown key, bad number, missing key */
    SIGNAL_CODEC_ERR_DLC,    /* decode: the frame is shorter than the mapping's DLC */
    SIGNAL_CODEC_ERR_RANGE   /* encode: NaN, or a value outside [min, max] or outside what the bits hold */
} signal_codec_status_t;

typedef enum {
    SIGNAL_CODEC_LITTLE_ENDIAN = 0, /* Intel, DBC @1 */
    SIGNAL_CODEC_BIG_ENDIAN = 1     /* Motorola, DBC @0 */
} signal_codec_order_t;

typedef struct {
    uint32_t can_id;   /* 11-bit ID, 0..0x7FF */
    uint8_t dlc;       /* the frame's length in the DBC, 1..8 bytes */
    uint8_t start_bit; /* the DBC's start bit, 0..63 */
    uint8_t length;    /* bits, 1..32 */
    signal_codec_order_t order;
    bool is_signed; /* raw is two's complement */
    double factor;  /* physical per raw unit, finite and not 0 */
    double offset;  /* physical at raw 0 */
    double min;     /* physical range the DBC gives; min = max = 0: the range of the bits */
    double max;
    uint32_t cycle_ms; /* GenMsgCycleTime of the frame, 0 when the DBC has none */
} signal_codec_t;

const char *signal_codec_strerror(signal_codec_status_t status);

/* Checks a layout: ID, DLC, length, the bits inside the DLC, a finite non-zero factor, min <= max. name
 * (may be NULL) prefixes the message in err. */
signal_codec_status_t signal_codec_check(const signal_codec_t *sig, const char *name, tank_error_t *err);

/* Parses "id=0x2A1 dlc=8 start=7 length=16 order=big signed=1 factor=0.01 offset=0 min=0 max=50
 * cycle_ms=10" (keys in any order; id, dlc, start, length, order required; signed 0, factor 1, offset 0,
 * min = max = 0, cycle_ms 0 by default) and checks it. */
signal_codec_status_t signal_codec_parse(const char *text, signal_codec_t *out, const char *name,
                                         tank_error_t *err);

/* Raw bits of the signal from data (dlc bytes), sign-extended when is_signed. */
signal_codec_status_t signal_codec_get_raw(const signal_codec_t *sig, const uint8_t *data, size_t dlc,
                                           int64_t *raw);

/* Physical value of the signal in data (dlc bytes). SIGNAL_CODEC_ERR_DLC when dlc < sig->dlc. */
signal_codec_status_t signal_codec_decode(const signal_codec_t *sig, const uint8_t *data, size_t dlc,
                                          double *phys);

/* Writes phys into the signal's bits of data (sig->dlc bytes, other bits kept), rounding to the nearest
 * raw value. SIGNAL_CODEC_ERR_RANGE (data untouched) for NaN, a value outside [min, max] when the DBC gives
 * a range, or a raw value the bits cannot hold. */
signal_codec_status_t signal_codec_encode(const signal_codec_t *sig, double phys, uint8_t *data);

#endif
