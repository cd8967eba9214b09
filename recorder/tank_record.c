#include "tank_record.h"

#include <arpa/inet.h>
#include <net/if.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define TANK_RECORD_MAGIC_SHORT 0x4c433032u /* "LC02" */
#define TANK_RECORD_MAGIC_LONG 0x4c433033u  /* "LC03" */
#define TANK_RECORD_EVENT_SYNC 0xEDA1DA01u
/* LCM's default URL (lcm_create(NULL)). */
#define TANK_RECORD_DEFAULT_GROUP "239.255.76.67"
#define TANK_RECORD_DEFAULT_PORT 7667u
/* The receive buffer a URL may ask for, bytes (LCM takes any int; the kernel caps it at rmem_max). */
#define TANK_RECORD_RECV_BUF_MAX 1073741824ul

static uint32_t tank_record_be32(const uint8_t *p)
{
    return ((uint32_t)p[0] << 24) | ((uint32_t)p[1] << 16) | ((uint32_t)p[2] << 8) | (uint32_t)p[3];
}

static void tank_record_put_be32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)(v >> 24);
    p[1] = (uint8_t)(v >> 16);
    p[2] = (uint8_t)(v >> 8);
    p[3] = (uint8_t)v;
}

static void tank_record_put_be64(uint8_t *p, uint64_t v)
{
    tank_record_put_be32(p, (uint32_t)(v >> 32));
    tank_record_put_be32(p + 4, (uint32_t)v);
}

/* One "key=value" option of the URL's query; only recv_buf_size matters to a receiver. */
static bool tank_record_option(const char *opt, size_t len, tank_record_udpm_t *out, tank_error_t *err)
{
    static const char key[] = "recv_buf_size=";
    const size_t key_len = sizeof key - 1u;
    if (len <= key_len || strncmp(opt, key, key_len) != 0) {
        return true; /* ttl, transmit_only, ...: the sender's business */
    }
    char digits[16];
    const size_t n = len - key_len;
    if (n >= sizeof digits) {
        tank_error_set(err, "lcm url: recv_buf_size = '%.*s': allowed 1..%lu bytes", (int)n, opt + key_len,
                       TANK_RECORD_RECV_BUF_MAX);
        return false;
    }
    memcpy(digits, opt + key_len, n);
    digits[n] = '\0';
    char *end = NULL;
    const unsigned long v = strtoul(digits, &end, 10);
    if (end == digits || *end != '\0' || digits[0] == '-' || v == 0u || v > TANK_RECORD_RECV_BUF_MAX) {
        tank_error_set(err, "lcm url: recv_buf_size = '%s': allowed 1..%lu bytes", digits,
                       TANK_RECORD_RECV_BUF_MAX);
        return false;
    }
    out->recv_buf_size = (uint32_t)v;
    return true;
}

bool tank_record_parse_udpm(const char *url, tank_record_udpm_t *out, tank_error_t *err)
{
    memset(out, 0, sizeof *out);
    static const char scheme[] = "udpm://";
    if (url == NULL || url[0] == '\0') {
        url = "udpm://" TANK_RECORD_DEFAULT_GROUP ":7667";
    }
    if (strncmp(url, scheme, sizeof scheme - 1u) != 0) {
        tank_error_set(err, "lcm url '%s': only udpm://GROUP:PORT URLs can be recorded", url);
        return false;
    }
    const char *host = url + sizeof scheme - 1u;
    const char *query = strchr(host, '?');
    const size_t host_len = query != NULL ? (size_t)(query - host) : strlen(host);
    char addr[64];
    if (host_len >= sizeof addr) {
        tank_error_set(err, "lcm url '%s': the address is too long", url);
        return false;
    }
    memcpy(addr, host, host_len);
    addr[host_len] = '\0';
    unsigned long port = TANK_RECORD_DEFAULT_PORT;
    char *colon = strchr(addr, ':');
    if (colon != NULL) {
        *colon = '\0';
        char *end = NULL;
        port = strtoul(colon + 1, &end, 10);
        if (end == colon + 1 || *end != '\0' || port == 0u || port > 65535u) {
            tank_error_set(err, "lcm url '%s': port '%s': allowed 1..65535", url, colon + 1);
            return false;
        }
    }
    struct in_addr group;
    if (inet_pton(AF_INET, addr[0] != '\0' ? addr : TANK_RECORD_DEFAULT_GROUP, &group) != 1 ||
        !IN_MULTICAST(ntohl(group.s_addr))) {
        tank_error_set(err, "lcm url '%s': '%s' is not an IPv4 multicast group (224.0.0.0/4)", url, addr);
        return false;
    }
    out->group = ntohl(group.s_addr);
    out->port = (uint16_t)port;
    for (const char *opt = query != NULL ? query + 1 : NULL; opt != NULL && *opt != '\0';) {
        const char *amp = strchr(opt, '&');
        const size_t len = amp != NULL ? (size_t)(amp - opt) : strlen(opt);
        if (!tank_record_option(opt, len, out, err)) {
            return false;
        }
        opt = amp != NULL ? amp + 1 : NULL;
    }
    tank_error_clear(err);
    return true;
}

tank_record_status_t tank_record_lcm_datagram(const uint8_t *buf, size_t len, const char **channel,
                                              size_t *channel_len, const uint8_t **data, size_t *data_len)
{
    if (len < 8u) {
        return TANK_RECORD_BAD;
    }
    const uint32_t magic = tank_record_be32(buf);
    if (magic == TANK_RECORD_MAGIC_LONG) {
        return TANK_RECORD_FRAGMENT;
    }
    if (magic != TANK_RECORD_MAGIC_SHORT) {
        return TANK_RECORD_BAD;
    }
    const uint8_t *name = buf + 8;
    const size_t room = len - 8u;
    const uint8_t *nul =
        memchr(name, '\0', room < TANK_RECORD_CHANNEL_MAX + 1u ? room : TANK_RECORD_CHANNEL_MAX + 1u);
    if (nul == NULL || nul == name) {
        return TANK_RECORD_BAD;
    }
    *channel = (const char *)name;
    *channel_len = (size_t)(nul - name);
    *data = nul + 1;
    *data_len = len - 8u - *channel_len - 1u;
    return TANK_RECORD_OK;
}

void tank_record_event_header(uint8_t out[TANK_RECORD_EVENT_HEADER], uint64_t event_number, int64_t utime_us,
                              uint32_t channel_len, uint32_t data_len)
{
    tank_record_put_be32(out, TANK_RECORD_EVENT_SYNC);
    tank_record_put_be64(out + 4, event_number);
    tank_record_put_be64(out + 12, (uint64_t)utime_us);
    tank_record_put_be32(out + 20, channel_len);
    tank_record_put_be32(out + 24, data_len);
}

size_t tank_record_candump_line(char *buf, size_t cap, int64_t sec, int64_t usec, const char *iface,
                                const struct can_frame *frame)
{
    static const char hex[] = "0123456789ABCDEF";
    if (cap < TANK_RECORD_CANDUMP_LINE_MAX || strlen(iface) >= IFNAMSIZ) {
        return 0u;
    }
    int n;
    const canid_t id = frame->can_id;
    if ((id & CAN_ERR_FLAG) != 0u) {
        n = snprintf(buf, cap, "(%010lld.%06lld) %s %08X#", (long long)sec, (long long)usec, iface,
                     (unsigned)(id & (CAN_ERR_MASK | CAN_ERR_FLAG)));
    } else if ((id & CAN_EFF_FLAG) != 0u) {
        n = snprintf(buf, cap, "(%010lld.%06lld) %s %08X#", (long long)sec, (long long)usec, iface,
                     (unsigned)(id & CAN_EFF_MASK));
    } else {
        n = snprintf(buf, cap, "(%010lld.%06lld) %s %03X#", (long long)sec, (long long)usec, iface,
                     (unsigned)(id & CAN_SFF_MASK));
    }
    if (n < 0 || (size_t)n + 2u * CAN_MAX_DLEN + 2u > cap) {
        return 0u;
    }
    size_t off = (size_t)n;
    const unsigned len = frame->can_dlc > CAN_MAX_DLEN ? CAN_MAX_DLEN : frame->can_dlc;
    if ((id & CAN_RTR_FLAG) != 0u) {
        buf[off++] = 'R';
        if (frame->can_dlc > 0u && frame->can_dlc <= CAN_MAX_DLEN) {
            buf[off++] = hex[frame->can_dlc];
        }
    } else {
        for (unsigned i = 0; i < len; i++) {
            buf[off++] = hex[frame->data[i] >> 4];
            buf[off++] = hex[frame->data[i] & 0x0Fu];
        }
    }
    buf[off++] = '\n';
    buf[off] = '\0';
    return off;
}
