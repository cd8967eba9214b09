#include "signal_codec.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

const char *signal_codec_strerror(signal_codec_status_t status)
{
    switch (status) {
    case SIGNAL_CODEC_OK:
        return "ok";
    case SIGNAL_CODEC_ERR_LAYOUT:
        return "bad signal layout (ID, DLC, bits outside the frame, length or factor)";
    case SIGNAL_CODEC_ERR_PARSE:
        return "signal layout text: unknown key, bad number or missing key";
    case SIGNAL_CODEC_ERR_DLC:
        return "frame shorter than the signal's DLC";
    case SIGNAL_CODEC_ERR_RANGE:
        return "value outside the signal's range or bits";
    }
    return "unknown signal_codec status";
}

/* Position (DBC bit number) of the k-th bit from the least significant one. */
static unsigned bit_position(const signal_codec_t *sig, unsigned k)
{
    if (sig->order == SIGNAL_CODEC_LITTLE_ENDIAN) {
        return (unsigned)sig->start_bit + k;
    }
    /* Big endian: walk from the MSB (start_bit) down the sawtooth, index i = length - 1 - k. */
    unsigned pos = sig->start_bit;
    for (unsigned i = 0; i + 1u + k < sig->length; ++i) {
        pos = pos % 8u == 0u ? pos + 15u : pos - 1u;
    }
    return pos;
}

static const char *label(const char *name)
{
    return name != NULL ? name : "signal";
}

signal_codec_status_t signal_codec_check(const signal_codec_t *sig, const char *name, tank_error_t *err)
{
    if (sig == NULL) {
        tank_error_set(err, "%s: no layout", label(name));
        return SIGNAL_CODEC_ERR_LAYOUT;
    }
    if (sig->can_id > 0x7FFu) {
        tank_error_set(err, "%s: CAN ID 0x%X; allowed: 11-bit IDs 0x000..0x7FF", label(name),
                       (unsigned)sig->can_id);
        return SIGNAL_CODEC_ERR_LAYOUT;
    }
    if (sig->dlc < 1u || sig->dlc > SIGNAL_CODEC_MAX_DLC) {
        tank_error_set(err, "%s: DLC %u; allowed: 1..8 (classic CAN)", label(name), (unsigned)sig->dlc);
        return SIGNAL_CODEC_ERR_LAYOUT;
    }
    if (sig->length < 1u || sig->length > SIGNAL_CODEC_MAX_BITS) {
        tank_error_set(err, "%s: length %u bits; allowed: 1..32", label(name), (unsigned)sig->length);
        return SIGNAL_CODEC_ERR_LAYOUT;
    }
    if (sig->order != SIGNAL_CODEC_LITTLE_ENDIAN && sig->order != SIGNAL_CODEC_BIG_ENDIAN) {
        tank_error_set(err, "%s: byte order %d; allowed: little (Intel) or big (Motorola)", label(name),
                       (int)sig->order);
        return SIGNAL_CODEC_ERR_LAYOUT;
    }
    const unsigned frame_bits = 8u * sig->dlc;
    if (sig->start_bit >= frame_bits) {
        tank_error_set(err, "%s: start bit %u outside the %u-byte frame (bits 0..%u)", label(name),
                       (unsigned)sig->start_bit, (unsigned)sig->dlc, frame_bits - 1u);
        return SIGNAL_CODEC_ERR_LAYOUT;
    }
    /* Big endian walks up by bytes; check each bit on the way (the walk itself stays below 64 + 15). */
    for (unsigned k = 0; k < sig->length; ++k) {
        if (bit_position(sig, k) >= frame_bits) {
            tank_error_set(err, "%s: %u bits from start bit %u (%s) run past the %u-byte frame", label(name),
                           (unsigned)sig->length, (unsigned)sig->start_bit,
                           sig->order == SIGNAL_CODEC_BIG_ENDIAN ? "big endian" : "little endian",
                           (unsigned)sig->dlc);
            return SIGNAL_CODEC_ERR_LAYOUT;
        }
    }
    if (!isfinite(sig->factor) || !(fabs(sig->factor) > 0.0) || !isfinite(sig->offset)) {
        tank_error_set(err, "%s: factor %g, offset %g; allowed: a finite non-zero factor and a finite offset",
                       label(name), sig->factor, sig->offset);
        return SIGNAL_CODEC_ERR_LAYOUT;
    }
    if (!isfinite(sig->min) || !isfinite(sig->max) || sig->min > sig->max) {
        tank_error_set(err, "%s: range [%g, %g]; allowed: finite, min <= max", label(name), sig->min,
                       sig->max);
        return SIGNAL_CODEC_ERR_LAYOUT;
    }
    return SIGNAL_CODEC_OK;
}

/* One "key=value" of signal_codec_parse; false when the value is not a number of the key's kind. */
static bool parse_value(const char *key, const char *value, signal_codec_t *out, unsigned *seen)
{
    char *end = NULL;
    errno = 0;
    if (strcmp(key, "order") == 0) {
        if (strcmp(value, "little") == 0 || strcmp(value, "intel") == 0) {
            out->order = SIGNAL_CODEC_LITTLE_ENDIAN;
        } else if (strcmp(value, "big") == 0 || strcmp(value, "motorola") == 0) {
            out->order = SIGNAL_CODEC_BIG_ENDIAN;
        } else {
            return false;
        }
        *seen |= 1u << 4u;
        return true;
    }
    static const char *const ints[] = {"id", "dlc", "start", "length", "signed", "cycle_ms"};
    for (unsigned i = 0; i < sizeof ints / sizeof ints[0]; ++i) {
        if (strcmp(key, ints[i]) != 0) {
            continue;
        }
        const unsigned long v = strtoul(value, &end, 0);
        if (errno != 0 || end == value || *end != '\0' || value[0] == '-' || v > 0xFFFFFFFFul) {
            return false;
        }
        switch (i) {
        case 0:
            out->can_id = (uint32_t)v;
            break;
        case 1:
            out->dlc = v > 255u ? 255u : (uint8_t)v;
            break;
        case 2:
            out->start_bit = v > 255u ? 255u : (uint8_t)v;
            break;
        case 3:
            out->length = v > 255u ? 255u : (uint8_t)v;
            break;
        case 4:
            if (v > 1u) {
                return false;
            }
            out->is_signed = v == 1u;
            break;
        default:
            out->cycle_ms = (uint32_t)v;
            break;
        }
        /* id, dlc, start, length are bits 0..3 of the required set. */
        *seen |= i < 4u ? 1u << i : 0u;
        return true;
    }
    static const char *const reals[] = {"factor", "offset", "min", "max"};
    double *const dst[] = {&out->factor, &out->offset, &out->min, &out->max};
    for (unsigned i = 0; i < sizeof reals / sizeof reals[0]; ++i) {
        if (strcmp(key, reals[i]) == 0) {
            const double v = strtod(value, &end);
            if (errno != 0 || end == value || *end != '\0' || !isfinite(v)) {
                return false;
            }
            *dst[i] = v;
            return true;
        }
    }
    return false;
}

#define SIGNAL_CODEC_REQUIRED 0x1Fu /* id, dlc, start, length, order */

signal_codec_status_t signal_codec_parse(const char *text, signal_codec_t *out, const char *name,
                                         tank_error_t *err)
{
    if (text == NULL || out == NULL || strlen(text) >= SIGNAL_CODEC_TEXT_MAX) {
        tank_error_set(err, "%s: no layout text, or longer than %u characters", label(name),
                       SIGNAL_CODEC_TEXT_MAX - 1u);
        return SIGNAL_CODEC_ERR_PARSE;
    }
    signal_codec_t s = {.factor = 1.0};
    char buf[SIGNAL_CODEC_TEXT_MAX];
    memcpy(buf, text, strlen(text) + 1u);
    unsigned seen = 0;
    char *save = NULL;
    for (char *tok = strtok_r(buf, " \t", &save); tok != NULL; tok = strtok_r(NULL, " \t", &save)) {
        char *eq = strchr(tok, '=');
        if (eq == NULL) {
            tank_error_set(err, "%s: '%s' is not KEY=VALUE", label(name), tok);
            return SIGNAL_CODEC_ERR_PARSE;
        }
        *eq = '\0';
        if (!parse_value(tok, eq + 1, &s, &seen)) {
            tank_error_set(
                err,
                "%s: %s=%s: unknown key or bad value; allowed: id, dlc, start, length, signed (0/1), "
                "cycle_ms (unsigned integers), order (little/intel, big/motorola), factor, offset, "
                "min, max (numbers)",
                label(name), tok, eq + 1);
            return SIGNAL_CODEC_ERR_PARSE;
        }
    }
    if ((seen & SIGNAL_CODEC_REQUIRED) != SIGNAL_CODEC_REQUIRED) {
        tank_error_set(err, "%s: '%s' lacks one of id, dlc, start, length, order (all required)", label(name),
                       text);
        return SIGNAL_CODEC_ERR_PARSE;
    }
    const signal_codec_status_t st = signal_codec_check(&s, name, err);
    if (st == SIGNAL_CODEC_OK) {
        *out = s;
    }
    return st;
}

signal_codec_status_t signal_codec_get_raw(const signal_codec_t *sig, const uint8_t *data, size_t dlc,
                                           int64_t *raw)
{
    if (dlc < sig->dlc) {
        return SIGNAL_CODEC_ERR_DLC;
    }
    uint64_t u = 0;
    for (unsigned k = 0; k < sig->length; ++k) {
        const unsigned pos = bit_position(sig, k);
        if (((data[pos / 8u] >> (pos % 8u)) & 1u) != 0u) {
            u |= (uint64_t)1u << k;
        }
    }
    if (sig->is_signed && (u >> (sig->length - 1u)) != 0u) {
        *raw = (int64_t)u - ((int64_t)1 << sig->length);
    } else {
        *raw = (int64_t)u;
    }
    return SIGNAL_CODEC_OK;
}

signal_codec_status_t signal_codec_decode(const signal_codec_t *sig, const uint8_t *data, size_t dlc,
                                          double *phys)
{
    int64_t raw = 0;
    const signal_codec_status_t st = signal_codec_get_raw(sig, data, dlc, &raw);
    if (st == SIGNAL_CODEC_OK) {
        *phys = (double)raw * sig->factor + sig->offset;
    }
    return st;
}

static bool has_range(const signal_codec_t *sig)
{
    return sig->max > sig->min;
}

signal_codec_status_t signal_codec_encode(const signal_codec_t *sig, double phys, uint8_t *data)
{
    if (!isfinite(phys) || (has_range(sig) && (phys < sig->min || phys > sig->max))) {
        return SIGNAL_CODEC_ERR_RANGE;
    }
    const double r = round((phys - sig->offset) / sig->factor);
    const double lo = sig->is_signed ? -ldexp(1.0, sig->length - 1) : 0.0;
    const double hi = sig->is_signed ? ldexp(1.0, sig->length - 1) - 1.0 : ldexp(1.0, sig->length) - 1.0;
    if (!(r >= lo && r <= hi)) {
        return SIGNAL_CODEC_ERR_RANGE;
    }
    const int64_t raw = (int64_t)r;
    const uint64_t u = (uint64_t)raw & (((uint64_t)1 << sig->length) - 1u);
    for (unsigned k = 0; k < sig->length; ++k) {
        const unsigned pos = bit_position(sig, k);
        const uint8_t mask = (uint8_t)(1u << (pos % 8u));
        if (((u >> k) & 1u) != 0u) {
            data[pos / 8u] = (uint8_t)(data[pos / 8u] | mask);
        } else {
            data[pos / 8u] = (uint8_t)(data[pos / 8u] & (uint8_t)~mask);
        }
    }
    return SIGNAL_CODEC_OK;
}
