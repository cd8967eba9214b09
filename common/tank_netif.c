#include "tank_netif.h"

#include <errno.h>
#include <linux/netlink.h>
#include <linux/rtnetlink.h>
#include <net/if.h>
#include <stdint.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

/* One RTM_GETLINK answer: the interface's attributes fit in a few kB (IFLA_STATS64 is the largest). */
#define TANK_NETIF_ANSWER_MAX 16384u

typedef struct {
    struct nlmsghdr hdr;
    struct ifinfomsg info;
} tank_netif_request_t;

/* The first attribute of the given type among the attributes in data[0..len), or NULL. The kernel's
 * RTA_NEXT macros mix signed and unsigned lengths; this walks them with size_t. */
static const struct rtattr *tank_netif_attr(const unsigned char *data, size_t len, unsigned short type)
{
    size_t off = 0;
    while (off + sizeof(struct rtattr) <= len) {
        const struct rtattr *a = (const struct rtattr *)(const void *)(data + off);
        if (a->rta_len < sizeof *a || a->rta_len > len - off) {
            return NULL;
        }
        if (a->rta_type == type) {
            return a;
        }
        off += RTA_ALIGN((size_t)a->rta_len);
    }
    return NULL;
}

/* Copies IFLA_INFO_KIND from inside the IFLA_LINKINFO attribute of one RTM_NEWLINK message into kind. */
static void tank_netif_find_kind(const struct nlmsghdr *msg, char *kind, size_t size)
{
    const size_t head = NLMSG_SPACE(sizeof(struct ifinfomsg));
    const unsigned char *attrs = (const unsigned char *)msg + head;
    const struct rtattr *info = tank_netif_attr(attrs, msg->nlmsg_len - head, IFLA_LINKINFO);
    if (info == NULL) {
        return;
    }
    const unsigned char *inner = (const unsigned char *)info + RTA_LENGTH(0u);
    const struct rtattr *k = tank_netif_attr(inner, info->rta_len - RTA_LENGTH(0u), IFLA_INFO_KIND);
    if (k == NULL) {
        return;
    }
    const size_t payload = k->rta_len - RTA_LENGTH(0u);
    const size_t n = strnlen((const char *)k + RTA_LENGTH(0u), payload);
    const size_t copy = n < size - 1u ? n : size - 1u;
    memcpy(kind, (const char *)k + RTA_LENGTH(0u), copy);
    kind[copy] = '\0';
}

tank_netif_status_t tank_netif_kind(const char *ifname, char *kind, size_t size, tank_error_t *err)
{
    kind[0] = '\0';
    const unsigned index =
        ifname != NULL && ifname[0] != '\0' && strlen(ifname) < IFNAMSIZ ? if_nametoindex(ifname) : 0u;
    if (index == 0u) {
        tank_error_set(err, "no network interface '%s'", ifname != NULL ? ifname : "");
        return TANK_NETIF_ERR_NO_SUCH;
    }
    const int fd = socket(AF_NETLINK, SOCK_RAW | SOCK_CLOEXEC, NETLINK_ROUTE);
    if (fd < 0) {
        tank_error_set_errno(err, errno, "%s: netlink socket", ifname);
        return TANK_NETIF_ERR_SYS;
    }
    /* The kernel answers at once; the timeout only keeps a broken netlink from hanging start-up. */
    const struct timeval wait = {.tv_sec = 1, .tv_usec = 0};
    tank_netif_request_t req;
    memset(&req, 0, sizeof req);
    req.hdr.nlmsg_len = NLMSG_LENGTH(sizeof req.info);
    req.hdr.nlmsg_type = RTM_GETLINK;
    req.hdr.nlmsg_flags = NLM_F_REQUEST;
    req.hdr.nlmsg_seq = 1;
    req.info.ifi_family = AF_UNSPEC;
    req.info.ifi_index = (int)index;
    if (setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &wait, sizeof wait) != 0 ||
        send(fd, &req, req.hdr.nlmsg_len, 0) != (ssize_t)req.hdr.nlmsg_len) {
        tank_error_set_errno(err, errno, "%s: netlink RTM_GETLINK request", ifname);
        (void)close(fd);
        return TANK_NETIF_ERR_SYS;
    }
    uint32_t buf[TANK_NETIF_ANSWER_MAX / sizeof(uint32_t)]; /* netlink messages are 4-byte aligned */
    const ssize_t got = recv(fd, buf, sizeof buf, 0);
    const int recv_errno = errno;
    (void)close(fd);
    if (got < 0) {
        tank_error_set_errno(err, recv_errno, "%s: netlink RTM_GETLINK answer", ifname);
        return TANK_NETIF_ERR_SYS;
    }
    const unsigned char *data = (const unsigned char *)buf;
    size_t off = 0;
    while (off + sizeof(struct nlmsghdr) <= (size_t)got) {
        const struct nlmsghdr *msg = (const struct nlmsghdr *)(const void *)(data + off);
        if (msg->nlmsg_len < sizeof *msg || msg->nlmsg_len > (size_t)got - off) {
            break;
        }
        if (msg->nlmsg_type == NLMSG_ERROR && msg->nlmsg_len >= NLMSG_LENGTH(sizeof(struct nlmsgerr))) {
            /* NLMSG_DATA casts the const away: the same offset, const kept. */
            const struct nlmsgerr *e =
                (const struct nlmsgerr *)(const void *)((const unsigned char *)msg + NLMSG_HDRLEN);
            if (e->error == -ENODEV) {
                tank_error_set(err, "no network interface '%s'", ifname);
                return TANK_NETIF_ERR_NO_SUCH;
            }
            tank_error_set_errno(err, -e->error, "%s: netlink RTM_GETLINK", ifname);
            return TANK_NETIF_ERR_SYS;
        }
        if (msg->nlmsg_type == RTM_NEWLINK && msg->nlmsg_len >= NLMSG_SPACE(sizeof(struct ifinfomsg))) {
            tank_netif_find_kind(msg, kind, size);
            tank_error_clear(err);
            return TANK_NETIF_OK;
        }
        off += NLMSG_ALIGN((size_t)msg->nlmsg_len);
    }
    tank_error_set(err, "%s: netlink RTM_GETLINK: no link message in the answer", ifname);
    return TANK_NETIF_ERR_SYS;
}

bool tank_netif_kind_is_virtual_can(const char *kind)
{
    return strcmp(kind, "vcan") == 0 || strcmp(kind, "vxcan") == 0;
}

const char *tank_netif_strerror(tank_netif_status_t status)
{
    switch (status) {
    case TANK_NETIF_OK:
        return "ok";
    case TANK_NETIF_ERR_NO_SUCH:
        return "no such network interface";
    case TANK_NETIF_ERR_SYS:
        return "netlink request failed";
    }
    return "unknown tank_netif status";
}
