#define _GNU_SOURCE /* recvmmsg */
#include "can_bus.h"

#include <errno.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <linux/if_arp.h>
#include <poll.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <time.h>
#include <unistd.h>

/* CAN_RAW_FILTER takes an array; a fixed bound keeps the open path allocation-free. */
#define CAN_BUS_MAX_FILTERS 64u

__attribute__((format(printf, 4, 5))) static can_bus_status_t fail(tank_error_t *err, can_bus_status_t status,
                                                                   int sys_errno, const char *fmt, ...)
{
    if (err != NULL) {
        /* The messages name the failed call and carry its strerror text themselves. */
        char text[TANK_ERROR_MESSAGE_MAX];
        va_list ap;
        va_start(ap, fmt);
        if (vsnprintf(text, sizeof text, fmt, ap) < 0) {
            text[0] = '\0';
        }
        va_end(ap);
        tank_error_set(err, "%s", text);
        err->sys_errno = sys_errno;
    }
    return status;
}

static void close_fd(can_bus_t *self)
{
    if (self->fd >= 0) {
        (void)close(self->fd);
    }
    self->fd = -1;
}

static can_bus_status_t check_interface(int fd, const char *ifname, tank_error_t *err)
{
    struct ifreq ifr;
    memset(&ifr, 0, sizeof ifr);
    memcpy(ifr.ifr_name, ifname, strlen(ifname) + 1u);
    if (ioctl(fd, SIOCGIFFLAGS, &ifr) < 0) {
        const int e = errno;
        if (e == ENODEV) {
            return fail(
                err, CAN_BUS_ERR_NO_IFACE, e,
                "CAN interface '%s' does not exist (see 'ip link'; for a virtual bus: 'ip link add dev "
                "%s type vcan && ip link set %s up', or run inside scripts/vcan-sandbox)",
                ifname, ifname, ifname);
        }
        return fail(err, CAN_BUS_ERR_SYSCALL, e, "ioctl(SIOCGIFFLAGS) on '%s' failed: %s", ifname,
                    strerror(e));
    }
    if ((ifr.ifr_flags & IFF_UP) == 0) {
        return fail(
            err, CAN_BUS_ERR_IFACE_DOWN, 0,
            "CAN interface '%s' is down: bring it up with 'ip link set %s up' (a real controller also "
            "needs its bitrate: 'ip link set %s type can bitrate 500000')",
            ifname, ifname, ifname);
    }
    memset(&ifr, 0, sizeof ifr);
    memcpy(ifr.ifr_name, ifname, strlen(ifname) + 1u);
    if (ioctl(fd, SIOCGIFHWADDR, &ifr) < 0) {
        const int e = errno;
        return fail(err, CAN_BUS_ERR_SYSCALL, e, "ioctl(SIOCGIFHWADDR) on '%s' failed: %s", ifname,
                    strerror(e));
    }
    if (ifr.ifr_hwaddr.sa_family != ARPHRD_CAN) {
        return fail(err, CAN_BUS_ERR_NOT_CAN, 0, "interface '%s' is not a CAN interface (link type %u)",
                    ifname, (unsigned)ifr.ifr_hwaddr.sa_family);
    }
    return CAN_BUS_OK;
}

static can_bus_status_t set_opt(int fd, int level, int name, const void *val, socklen_t len, const char *what,
                                const char *ifname, tank_error_t *err)
{
    if (setsockopt(fd, level, name, val, len) < 0) {
        const int e = errno;
        return fail(err, CAN_BUS_ERR_SYSCALL, e, "setsockopt(%s) for '%s' failed: %s", what, ifname,
                    strerror(e));
    }
    return CAN_BUS_OK;
}

static can_bus_status_t configure(can_bus_t *self, const char *ifname, const canid_t *rx_ids, size_t n_rx_ids,
                                  tank_error_t *err)
{
    const int fd = self->fd;
    can_bus_status_t st = check_interface(fd, ifname, err);
    if (st != CAN_BUS_OK) {
        return st;
    }
    if (rx_ids != NULL) {
        struct can_filter filters[CAN_BUS_MAX_FILTERS];
        for (size_t i = 0; i < n_rx_ids; ++i) {
            filters[i].can_id = rx_ids[i] & CAN_SFF_MASK;
            /* Matching the EFF and RTR flags too keeps extended and remote frames with the same bits out. */
            filters[i].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
        }
        st = set_opt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, n_rx_ids > 0u ? filters : NULL,
                     (socklen_t)(n_rx_ids * sizeof filters[0]), "CAN_RAW_FILTER", ifname, err);
        if (st != CAN_BUS_OK) {
            return st;
        }
    }
    const can_err_mask_t err_mask = CAN_ERR_TX_TIMEOUT | CAN_ERR_CRTL | CAN_ERR_PROT | CAN_ERR_TRX |
                                    CAN_ERR_ACK | CAN_ERR_BUSOFF | CAN_ERR_BUSERROR | CAN_ERR_RESTARTED;
    const int off = 0;
    const int on = 1;
    if ((st = set_opt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask, "CAN_RAW_ERR_FILTER",
                      ifname, err)) != CAN_BUS_OK ||
        (st = set_opt(fd, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &off, sizeof off, "CAN_RAW_RECV_OWN_MSGS",
                      ifname, err)) != CAN_BUS_OK ||
        (st = set_opt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on, "SO_TIMESTAMPNS", ifname, err)) !=
            CAN_BUS_OK ||
        (st = set_opt(fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on, "SO_RXQ_OVFL", ifname, err)) !=
            CAN_BUS_OK) {
        return st;
    }
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = self->ifindex;
    if (bind(fd, (const struct sockaddr *)&addr, sizeof addr) < 0) {
        const int e = errno;
        return fail(err, CAN_BUS_ERR_SYSCALL, e, "bind() to CAN interface '%s' failed: %s", ifname,
                    strerror(e));
    }
    return CAN_BUS_OK;
}

can_bus_status_t can_bus_open(can_bus_t *self, const char *ifname, const canid_t *rx_ids, size_t n_rx_ids,
                              tank_error_t *err)
{
    tank_error_clear(err);
    if (self == NULL || ifname == NULL) {
        return fail(err, CAN_BUS_ERR_ARG, 0, "can_bus_open: NULL bus or interface name");
    }
    memset(self, 0, sizeof *self);
    self->fd = -1;
    const size_t len = strlen(ifname);
    if (len == 0u || len >= IFNAMSIZ) {
        return fail(err, CAN_BUS_ERR_ARG, 0, "CAN interface name '%s' must have 1..%d characters", ifname,
                    IFNAMSIZ - 1);
    }
    if (n_rx_ids > CAN_BUS_MAX_FILTERS) {
        return fail(err, CAN_BUS_ERR_ARG, 0, "%zu receive IDs for '%s'; at most %u", n_rx_ids, ifname,
                    CAN_BUS_MAX_FILTERS);
    }
    memcpy(self->ifname, ifname, len + 1u);
    self->fd = socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
    if (self->fd < 0) {
        const int e = errno;
        self->fd = -1;
        if (e == EAFNOSUPPORT || e == EPROTONOSUPPORT) {
            return fail(
                err, CAN_BUS_ERR_NO_AF_CAN, e,
                "this kernel has no SocketCAN (socket(PF_CAN, SOCK_RAW, CAN_RAW): %s); run the command "
                "inside scripts/vcan-sandbox -- CMD, or load the can and can_raw modules",
                strerror(e));
        }
        return fail(err, CAN_BUS_ERR_SYSCALL, e, "socket(PF_CAN, SOCK_RAW, CAN_RAW) failed: %s", strerror(e));
    }
    self->ifindex = (int)if_nametoindex(ifname);
    if (self->ifindex == 0) {
        const int e = errno;
        close_fd(self);
        return fail(
            err, CAN_BUS_ERR_NO_IFACE, e,
            "CAN interface '%s' does not exist (see 'ip link'; for a virtual bus: 'ip link add dev %s type "
            "vcan && ip link set %s up', or run inside scripts/vcan-sandbox)",
            ifname, ifname, ifname);
    }
    const can_bus_status_t st = configure(self, ifname, rx_ids, n_rx_ids, err);
    if (st != CAN_BUS_OK) {
        close_fd(self);
    }
    return st;
}

can_bus_status_t can_bus_send(can_bus_t *self, const struct can_frame *frame, tank_error_t *err)
{
    return can_bus_send_wait(self, frame, CAN_BUS_SEND_RETRIES, NULL, err);
}

can_bus_status_t can_bus_send_wait(can_bus_t *self, const struct can_frame *frame, unsigned max_waits,
                                   unsigned *waits, tank_error_t *err)
{
    if (waits != NULL) {
        *waits = 0u;
    }
    if (self == NULL || frame == NULL || self->fd < 0 || frame->can_dlc > CAN_MAX_DLEN) {
        return fail(err, CAN_BUS_ERR_ARG, 0, "can_bus_send: %s",
                    frame != NULL && frame->can_dlc > CAN_MAX_DLEN ? "DLC above 8"
                                                                   : "NULL argument or bus not open");
    }
    unsigned retries = 0;
    for (;;) {
        const ssize_t n = write(self->fd, frame, CAN_MTU);
        if (n == (ssize_t)CAN_MTU) {
            self->stats.tx_frames++;
            return CAN_BUS_OK;
        }
        if (n >= 0) {
            return fail(err, CAN_BUS_ERR_IO, EIO, "write on %s moved %zd of %d bytes", self->ifname, n,
                        (int)CAN_MTU);
        }
        const int e = errno;
        if (e == EINTR) {
            continue;
        }
        if (e != ENOBUFS && e != EAGAIN) {
            return fail(err, CAN_BUS_ERR_IO, e, "write on %s failed: %s", self->ifname, strerror(e));
        }
        if (retries >= max_waits) {
            self->stats.tx_drops++;
            return CAN_BUS_DROPPED;
        }
        ++retries;
        if (waits != NULL) {
            *waits = retries;
        }
        self->stats.tx_retries++;
        /* EAGAIN: the socket buffer is full and POLLOUT says when it drains. ENOBUFS: the device queue is
         * full while the socket stays writable, so POLLOUT returns at once; wait the slot out instead. */
        struct pollfd pfd = {.fd = self->fd, .events = POLLOUT, .revents = 0};
        int r;
        do {
            r = e == EAGAIN ? poll(&pfd, 1, CAN_BUS_SEND_WAIT_MS) : poll(NULL, 0, CAN_BUS_SEND_WAIT_MS);
        } while (r < 0 && errno == EINTR);
    }
}

bool can_bus_event_from_frame(const struct can_frame *frame, can_bus_event_t *event)
{
    if (frame == NULL || event == NULL || (frame->can_id & CAN_ERR_FLAG) == 0u) {
        return false;
    }
    memset(event, 0, sizeof *event);
    const canid_t cls = frame->can_id & CAN_ERR_MASK;
    const uint8_t ctrl = frame->data[1];
    if ((cls & CAN_ERR_TX_TIMEOUT) != 0u) {
        event->flags |= CAN_BUS_EV_TX_TIMEOUT;
    }
    if ((cls & CAN_ERR_CRTL) != 0u) {
        if ((ctrl & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) != 0u) {
            event->flags |= CAN_BUS_EV_ERROR_PASSIVE;
        }
        if ((ctrl & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) != 0u) {
            event->flags |= CAN_BUS_EV_ERROR_WARNING;
        }
        if ((ctrl & (CAN_ERR_CRTL_RX_OVERFLOW | CAN_ERR_CRTL_TX_OVERFLOW)) != 0u ||
            ctrl == CAN_ERR_CRTL_UNSPEC) {
            event->flags |= CAN_BUS_EV_CONTROLLER_PROBLEM;
        }
    }
    if ((cls & CAN_ERR_TRX) != 0u) {
        event->flags |= CAN_BUS_EV_CONTROLLER_PROBLEM;
    }
    if ((cls & CAN_ERR_PROT) != 0u) {
        event->flags |= CAN_BUS_EV_PROTOCOL;
    }
    if ((cls & CAN_ERR_ACK) != 0u) {
        event->flags |= CAN_BUS_EV_NO_ACK;
    }
    if ((cls & CAN_ERR_BUSOFF) != 0u) {
        event->flags |= CAN_BUS_EV_BUS_OFF;
    }
    if ((cls & CAN_ERR_BUSERROR) != 0u) {
        event->flags |= CAN_BUS_EV_BUS_ERROR;
    }
    if ((cls & CAN_ERR_RESTARTED) != 0u) {
        event->flags |= CAN_BUS_EV_RESTARTED;
    }
#ifdef CAN_ERR_CNT
    if ((cls & CAN_ERR_CNT) != 0u) {
        event->tx_errors = frame->data[6];
        event->rx_errors = frame->data[7];
    }
#endif
    return true;
}

void can_bus_event_describe(const can_bus_event_t *event, char *buf, size_t cap)
{
    static const struct {
        uint32_t flag;
        const char *name;
    } names[] = {
        {CAN_BUS_EV_BUS_OFF, "bus-off"},
        {CAN_BUS_EV_ERROR_PASSIVE, "error-passive"},
        {CAN_BUS_EV_ERROR_WARNING, "error-warning"},
        {CAN_BUS_EV_CONTROLLER_PROBLEM, "controller-problem"},
        {CAN_BUS_EV_TX_TIMEOUT, "tx-timeout"},
        {CAN_BUS_EV_NO_ACK, "no-ack"},
        {CAN_BUS_EV_PROTOCOL, "protocol-violation"},
        {CAN_BUS_EV_RESTARTED, "restarted"},
        {CAN_BUS_EV_BUS_ERROR, "bus-error"},
    };
    if (buf == NULL || cap == 0u) {
        return;
    }
    buf[0] = '\0';
    if (event == NULL) {
        return;
    }
    size_t used = 0;
    for (size_t i = 0; i < sizeof names / sizeof names[0]; ++i) {
        if ((event->flags & names[i].flag) == 0u) {
            continue;
        }
        const int n = snprintf(buf + used, cap - used, "%s%s", used > 0u ? "," : "", names[i].name);
        if (n < 0 || (size_t)n >= cap - used) {
            return;
        }
        used += (size_t)n;
    }
    if (used == 0u) {
        (void)snprintf(buf, cap, "other");
    }
}

static void count_event(can_bus_t *self, const can_bus_event_t *ev)
{
    self->stats.error_frames++;
    if ((ev->flags & CAN_BUS_EV_BUS_OFF) != 0u) {
        self->stats.bus_off++;
    }
    if ((ev->flags & CAN_BUS_EV_ERROR_PASSIVE) != 0u) {
        self->stats.error_passive++;
    }
    if ((ev->flags & CAN_BUS_EV_CONTROLLER_PROBLEM) != 0u) {
        self->stats.controller_problems++;
    }
    if ((ev->flags & CAN_BUS_EV_TX_TIMEOUT) != 0u) {
        self->stats.tx_timeouts++;
    }
}

static void read_cmsgs(can_bus_t *self, struct msghdr *msg, uint64_t *ts_us)
{
    for (struct cmsghdr *c = CMSG_FIRSTHDR(msg); c != NULL; c = CMSG_NXTHDR(msg, c)) {
        if (c->cmsg_level != SOL_SOCKET) {
            continue;
        }
        if (c->cmsg_type == SCM_TIMESTAMPNS && c->cmsg_len >= CMSG_LEN(sizeof(struct timespec))) {
            struct timespec ts;
            memcpy(&ts, CMSG_DATA(c), sizeof ts);
            *ts_us = (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
        } else if (c->cmsg_type == SO_RXQ_OVFL && c->cmsg_len >= CMSG_LEN(sizeof(uint32_t))) {
            uint32_t dropped;
            memcpy(&dropped, CMSG_DATA(c), sizeof dropped);
            self->stats.rx_overflow = dropped;
        }
    }
}

can_bus_status_t can_bus_recv(can_bus_t *self, struct can_frame *frame, uint64_t *kernel_ts_us,
                              int timeout_ms, tank_error_t *err)
{
    if (self == NULL || frame == NULL || self->fd < 0) {
        return fail(err, CAN_BUS_ERR_ARG, 0, "can_bus_recv: NULL argument or bus not open");
    }
    if (kernel_ts_us != NULL) {
        *kernel_ts_us = 0u;
    }
    /* timeout 0 reads at once: the non-blocking read says EAGAIN when nothing is queued and returns a
     * pending socket error (ENETDOWN) itself, so a poll first would only cost a system call per frame (the
     * drain loops of both processes, each period; slow in the User-Mode Linux sandbox). */
    if (timeout_ms != 0) {
        struct pollfd pfd = {.fd = self->fd, .events = POLLIN, .revents = 0};
        int r;
        do {
            r = poll(&pfd, 1, timeout_ms);
        } while (r < 0 && errno == EINTR);
        if (r < 0) {
            const int e = errno;
            return fail(err, CAN_BUS_ERR_IO, e, "poll on %s failed: %s", self->ifname, strerror(e));
        }
        if (r == 0) {
            return CAN_BUS_TIMEOUT;
        }
        if ((pfd.revents & POLLIN) == 0) {
            /* POLLERR/POLLHUP/POLLNVAL without data: the socket is unusable (interface gone). */
            return fail(err, CAN_BUS_ERR_IO, ENETDOWN, "socket on %s reported poll events 0x%x", self->ifname,
                        (unsigned)pfd.revents);
        }
    }
    /* Room for a timestamp and the drop counter. */
    union {
        char buf[CMSG_SPACE(sizeof(struct timespec)) + CMSG_SPACE(sizeof(uint32_t))];
        struct cmsghdr align;
    } control;
    struct iovec iov = {.iov_base = frame, .iov_len = sizeof *frame};
    struct msghdr msg;
    memset(&msg, 0, sizeof msg);
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control.buf;
    msg.msg_controllen = sizeof control.buf;
    ssize_t n;
    do {
        n = recvmsg(self->fd, &msg, MSG_DONTWAIT);
    } while (n < 0 && errno == EINTR);
    if (n < 0) {
        const int e = errno;
        if (e == EAGAIN || e == EWOULDBLOCK) {
            return CAN_BUS_TIMEOUT;
        }
        return fail(err, CAN_BUS_ERR_IO, e, "recvmsg on %s failed: %s", self->ifname, strerror(e));
    }
    if (n != (ssize_t)CAN_MTU) {
        return fail(err, CAN_BUS_ERR_IO, EIO, "recvmsg on %s returned %zd of %d bytes", self->ifname, n,
                    (int)CAN_MTU);
    }
    uint64_t ts_us = 0u;
    read_cmsgs(self, &msg, &ts_us);
    if (kernel_ts_us != NULL) {
        *kernel_ts_us = ts_us;
    }
    if ((frame->can_id & CAN_ERR_FLAG) != 0u) {
        can_bus_event_t ev;
        if (can_bus_event_from_frame(frame, &ev)) {
            count_event(self, &ev);
        }
        return CAN_BUS_EVENT;
    }
    self->stats.rx_frames++;
    return CAN_BUS_OK;
}

can_bus_status_t can_bus_recv_batch(can_bus_t *self, can_bus_rx_t *out, size_t cap, size_t *n,
                                    tank_error_t *err)
{
    if (n != NULL) {
        *n = 0u;
    }
    if (self == NULL || out == NULL || n == NULL || self->fd < 0 || cap == 0u || cap > CAN_BUS_RX_BATCH_MAX) {
        return fail(err, CAN_BUS_ERR_ARG, 0,
                    "can_bus_recv_batch: NULL argument, closed bus or %zu entries "
                    "(allowed 1..%u)",
                    cap, CAN_BUS_RX_BATCH_MAX);
    }
    struct mmsghdr msgs[CAN_BUS_RX_BATCH_MAX];
    struct iovec iov[CAN_BUS_RX_BATCH_MAX];
    struct {
        _Alignas(struct cmsghdr) char buf[CMSG_SPACE(sizeof(struct timespec)) + CMSG_SPACE(sizeof(uint32_t))];
    } control[CAN_BUS_RX_BATCH_MAX];
    memset(msgs, 0, cap * sizeof msgs[0]);
    /* The kernel fills the control buffers; zeroed, no analyser sees an uninitialised one handed out. */
    memset(control, 0, cap * sizeof control[0]);
    for (size_t i = 0; i < cap; ++i) {
        iov[i].iov_base = &out[i].frame;
        iov[i].iov_len = sizeof out[i].frame;
        msgs[i].msg_hdr.msg_iov = &iov[i];
        msgs[i].msg_hdr.msg_iovlen = 1;
        msgs[i].msg_hdr.msg_control = control[i].buf;
        msgs[i].msg_hdr.msg_controllen = sizeof control[i].buf;
    }
    int got;
    do {
        got = recvmmsg(self->fd, msgs, (unsigned)cap, MSG_DONTWAIT, NULL);
    } while (got < 0 && errno == EINTR);
    if (got < 0) {
        const int e = errno;
        if (e == EAGAIN || e == EWOULDBLOCK) {
            return CAN_BUS_TIMEOUT;
        }
        return fail(err, CAN_BUS_ERR_IO, e, "recvmmsg on %s failed: %s", self->ifname, strerror(e));
    }
    if (got == 0) {
        return CAN_BUS_TIMEOUT;
    }
    for (size_t i = 0; i < (size_t)got; ++i) {
        can_bus_rx_t *rx = &out[i];
        rx->kernel_ts_us = 0u;
        if (msgs[i].msg_len != CAN_MTU) {
            rx->status = CAN_BUS_ERR_IO;
            continue;
        }
        read_cmsgs(self, &msgs[i].msg_hdr, &rx->kernel_ts_us);
        if ((rx->frame.can_id & CAN_ERR_FLAG) != 0u) {
            can_bus_event_t ev;
            if (can_bus_event_from_frame(&rx->frame, &ev)) {
                count_event(self, &ev);
            }
            rx->status = CAN_BUS_EVENT;
        } else {
            self->stats.rx_frames++;
            rx->status = CAN_BUS_OK;
        }
    }
    *n = (size_t)got;
    return CAN_BUS_OK;
}

uint64_t can_bus_age_us(uint64_t kernel_ts_us)
{
    struct timespec now;
    if (kernel_ts_us == 0u || clock_gettime(CLOCK_REALTIME, &now) != 0) {
        return 0u;
    }
    const uint64_t now_us = (uint64_t)now.tv_sec * 1000000u + (uint64_t)now.tv_nsec / 1000u;
    return now_us > kernel_ts_us ? now_us - kernel_ts_us : 0u;
}

int can_bus_fd(const can_bus_t *self)
{
    return self == NULL ? -1 : self->fd;
}

const can_bus_stats_t *can_bus_stats(const can_bus_t *self)
{
    return &self->stats;
}

const char *can_bus_strerror(can_bus_status_t status)
{
    switch (status) {
    case CAN_BUS_OK:
        return "ok";
    case CAN_BUS_TIMEOUT:
        return "no frame within the timeout";
    case CAN_BUS_EVENT:
        return "error frame received";
    case CAN_BUS_DROPPED:
        return "TX queue full after the retry budget; frame dropped";
    case CAN_BUS_ERR_ARG:
        return "invalid argument";
    case CAN_BUS_ERR_NO_AF_CAN:
        return "kernel has no SocketCAN (AF_CAN); run inside scripts/vcan-sandbox";
    case CAN_BUS_ERR_NO_IFACE:
        return "CAN interface does not exist";
    case CAN_BUS_ERR_IFACE_DOWN:
        return "CAN interface is down";
    case CAN_BUS_ERR_NOT_CAN:
        return "interface is not a CAN interface";
    case CAN_BUS_ERR_SYSCALL:
        return "system call failed";
    case CAN_BUS_ERR_IO:
        return "CAN read/write failed or moved other than CAN_MTU bytes";
    }
    return "unknown can_bus status";
}

void can_bus_close(can_bus_t *self)
{
    if (self != NULL) {
        close_fd(self);
    }
}
