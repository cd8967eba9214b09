#include "candump_log.h"

#include <ctype.h>
#include <linux/can/error.h>
#include <string.h>

static int hex_value(char c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    return -1;
}

static candump_log_status_t bad(tank_error_t *err, const char *why)
{
    tank_error_set(err, "%s", why);
    return CANDUMP_LOG_BAD;
}

static const char *skip_spaces(const char *p)
{
    while (*p == ' ' || *p == '\t') {
        ++p;
    }
    return p;
}

static bool at_end(const char *p)
{
    p = skip_spaces(p);
    return *p == '\0' || *p == '\n' || *p == '\r';
}

/* "(SECONDS.MICROS)" */
static const char *parse_timestamp(const char *p, uint64_t *ts_us)
{
    if (*p != '(') {
        return NULL;
    }
    ++p;
    uint64_t sec = 0;
    int digits = 0;
    while (isdigit((unsigned char)*p) && digits < 12) {
        sec = sec * 10u + (uint64_t)(*p - '0');
        ++p;
        ++digits;
    }
    if (digits == 0 || *p != '.') {
        return NULL;
    }
    ++p;
    uint64_t frac = 0;
    digits = 0;
    while (isdigit((unsigned char)*p) && digits < 6) {
        frac = frac * 10u + (uint64_t)(*p - '0');
        ++p;
        ++digits;
    }
    if (digits != 6 || *p != ')') {
        return NULL;
    }
    *ts_us = sec * 1000000u + frac;
    return p + 1;
}

candump_log_status_t candump_log_parse(const char *line, candump_log_entry_t *out, tank_error_t *err)
{
    tank_error_clear(err);
    if (line == NULL || out == NULL) {
        return bad(err, "NULL argument");
    }
    memset(out, 0, sizeof *out);
    const char *p = skip_spaces(line);
    if (at_end(p) || *p == '#') {
        return CANDUMP_LOG_SKIP;
    }
    p = parse_timestamp(p, &out->ts_us);
    if (p == NULL) {
        return bad(err, "timestamp: expected (SECONDS.MICROSECONDS)");
    }
    p = skip_spaces(p);
    size_t n = 0;
    while (*p != '\0' && *p != ' ' && *p != '\t' && *p != '\n') {
        if (n + 1u >= IFNAMSIZ) {
            return bad(err, "interface name longer than 15 characters");
        }
        out->iface[n++] = *p++;
    }
    if (n == 0u) {
        return bad(err, "missing interface name");
    }
    p = skip_spaces(p);
    canid_t id = 0;
    size_t id_digits = 0;
    int h;
    while ((h = hex_value(*p)) >= 0 && id_digits < 8u) {
        id = (id << 4) | (canid_t)h;
        ++p;
        ++id_digits;
    }
    if (*p != '#') {
        return bad(err, "frame: expected ID#DATA");
    }
    if (id_digits == 3u) {
        if (id > CAN_SFF_MASK) {
            return bad(err, "standard ID above 0x7FF");
        }
    } else if (id_digits == 8u) {
        /* candump writes error frames as 8 digits with the error flag bit set. */
        if ((id & CAN_ERR_FLAG) == 0u) {
            id = (id & CAN_EFF_MASK) | CAN_EFF_FLAG;
        } else {
            id = (id & CAN_ERR_MASK) | CAN_ERR_FLAG;
        }
    } else {
        return bad(err, "ID: expected 3 (standard) or 8 (extended) hex digits");
    }
    ++p;
    if (*p == '#') {
        return CANDUMP_LOG_CAN_FD;
    }
    out->frame.can_id = id;
    if (*p == 'R' || *p == 'r') {
        out->frame.can_id |= CAN_RTR_FLAG;
        ++p;
        if (isdigit((unsigned char)*p)) {
            const unsigned dlc = (unsigned)(*p - '0');
            if (dlc > CAN_MAX_DLEN) {
                return bad(err, "remote frame DLC above 8");
            }
            out->frame.can_dlc = (uint8_t)dlc;
            ++p;
        }
        return at_end(p) ? CANDUMP_LOG_OK : bad(err, "trailing characters after the remote frame");
    }
    size_t len = 0;
    for (;;) {
        if (*p == '.') {
            ++p;
            continue;
        }
        const int hi = hex_value(*p);
        if (hi < 0) {
            break;
        }
        const int lo = hex_value(p[1]);
        if (lo < 0) {
            return bad(err, "data: odd number of hex digits");
        }
        if (len >= CAN_MAX_DLEN) {
            return bad(err, "data: more than 8 bytes");
        }
        out->frame.data[len++] = (uint8_t)((hi << 4) | lo);
        p += 2;
    }
    out->frame.can_dlc = (uint8_t)len;
    if (*p == '_') {
        /* A raw DLC 9..15 for 8 data bytes (len8_dlc); the length stays 8. */
        if (len != CAN_MAX_DLEN || hex_value(p[1]) < 9) {
            return bad(err, "data: a _DLC suffix needs 8 bytes and a DLC of 9..F");
        }
        p += 2;
    }
    /* candump -L/-l may append " T" / " R" direction flags of newer versions: accept a single word. */
    if (!at_end(p)) {
        p = skip_spaces(p);
        if ((*p == 'T' || *p == 'R') && at_end(p + 1)) {
            return CANDUMP_LOG_OK;
        }
        return bad(err, "trailing characters after the data");
    }
    return CANDUMP_LOG_OK;
}
