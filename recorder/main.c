/*
 * tank-record: the recorder of `hil run` (scripts/hiltools/runner.py). One process writes what
 * `candump -L IFACE` and an LCM logger would write (tank_record.h): the bus log and the LCM event log.
 *
 * Both sockets are read in batches (recvmmsg, up to TANK_RECORD_BATCH datagrams a call) and the process
 * sleeps --batch-ms between batches, so a lockstep run's few thousand frames and messages per second of
 * wall time cost a few dozen system calls. Both kernel receive queues are enlarged to hold what arrives
 * while it sleeps; when the kernel grants less than TANK_RECORD_MIN_RCVBUF (no privilege beyond
 * net.core.rmem_max) it does not sleep at all and reads each wake-up's batch. The kernel's drop counters
 * (SO_RXQ_OVFL) are reported, never hidden.
 *
 * stdout: "ready" once both sockets listen (the runner starts the plant only then). stderr, at the end:
 * "tank-record: summary can_frames=N lcm_messages=N can_dropped=N lcm_dropped=N lcm_unrecorded=N" (the
 * runner reads it; lcm_unrecorded: fragmented or truncated messages above 65,499 bytes, which this project
 * never publishes). SIGINT/SIGTERM/SIGHUP: what is queued is read and written, then exit 0.
 * Exit status: 0 stopped by a signal, 1 a read or write failed, 2 bad usage or a socket that cannot be
 * opened (no such CAN interface, no multicast route).
 */
#define _GNU_SOURCE /* recvmmsg */
#include <arpa/inet.h>
#include <errno.h>
#include <getopt.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <netinet/in.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <sys/uio.h>
#include <time.h>
#include <unistd.h>

#include "tank_cli.h"
#include "tank_record.h"

#define PROG "tank-record"
/* Datagrams read per recvmmsg call. */
#define TANK_RECORD_BATCH 64u
/* Largest LCM datagram (LCM's short-message limit on Linux is 65,499 bytes plus its header). */
#define TANK_RECORD_DATAGRAM_MAX 65536u
/* Receive queue asked for on both sockets, bytes: some seconds of lockstep traffic. */
#define TANK_RECORD_RCVBUF (8 * 1024 * 1024)
/* Below this granted queue the process does not sleep between batches (it could overflow meanwhile). */
#define TANK_RECORD_MIN_RCVBUF (1024 * 1024)
/* Default sleep between batches, ms. */
#define TANK_RECORD_BATCH_MS 20
/* stdio buffer of each log file, bytes. */
#define TANK_RECORD_FILE_BUFFER (256 * 1024)

static const char usage_text[] =
    "Usage: " PROG " --iface NAME --bus-log FILE --lcm-url URL --lcm-log FILE [--batch-ms N]\n"
    "\n"
    "Records every CAN frame of the interface as a candump -L log line (FILE of --bus-log) and every LCM\n"
    "message of the udpm URL as an event of LCM's log format (FILE of --lcm-log), with the kernel's receive\n"
    "time, reading both in batches. Prints 'ready' on stdout when it listens; stops on SIGINT/SIGTERM after\n"
    "writing what is queued, with a summary line on stderr.\n"
    "  --batch-ms N   sleep between batches, 0..1000 ms (default 20; 0: read at every wake-up)\n"
    "Exit status: 0 stopped by a signal, 1 a read or write failed, 2 bad usage or a socket that cannot be\n"
    "opened.\n";

typedef struct {
    int fd;
    FILE *out;
    const char *path;
    struct mmsghdr msgs[TANK_RECORD_BATCH];
    struct iovec iov[TANK_RECORD_BATCH];
    struct {
        _Alignas(struct cmsghdr) char buf[CMSG_SPACE(sizeof(struct timeval)) + CMSG_SPACE(sizeof(uint32_t))];
    } control[TANK_RECORD_BATCH];
    uint32_t dropped; /* the kernel's drop counter of the socket (SO_RXQ_OVFL, cumulative) */
    int rcvbuf;       /* granted receive queue, bytes */
} source_t;

typedef struct {
    source_t can;
    source_t lcm;
    const char *iface;
    struct can_frame frames[TANK_RECORD_BATCH];
    uint8_t *datagrams; /* TANK_RECORD_BATCH * TANK_RECORD_DATAGRAM_MAX bytes */
    uint64_t can_frames;
    uint64_t lcm_messages;
    uint64_t lcm_unrecorded;
} recorder_t;

static int fail_errno(const char *what, const char *detail)
{
    fprintf(stderr, PROG ": %s%s: %s\n", what, detail, strerror(errno));
    return 2;
}

/* Enlarges the receive queue (SO_RCVBUFFORCE where allowed, else up to rmem_max) and reads back what
 * was granted. */
static void enlarge_queue(source_t *src)
{
    const int want = TANK_RECORD_RCVBUF;
    if (setsockopt(src->fd, SOL_SOCKET, SO_RCVBUFFORCE, &want, sizeof want) != 0) {
        /* Without CAP_NET_ADMIN: the kernel caps it at net.core.rmem_max, a smaller queue is no error. */
        (void)setsockopt(src->fd, SOL_SOCKET, SO_RCVBUF, &want, sizeof want);
    }
    socklen_t len = sizeof src->rcvbuf;
    if (getsockopt(src->fd, SOL_SOCKET, SO_RCVBUF, &src->rcvbuf, &len) != 0) {
        src->rcvbuf = 0;
    }
}

/* Kernel receive time and drop counter for every datagram. */
static int stamp_options(source_t *src, const char *what)
{
    const int on = 1;
    if (setsockopt(src->fd, SOL_SOCKET, SO_TIMESTAMP, &on, sizeof on) != 0 ||
        setsockopt(src->fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on) != 0) {
        return fail_errno("setsockopt(SO_TIMESTAMP/SO_RXQ_OVFL) on ", what);
    }
    enlarge_queue(src);
    return 0;
}

static int open_can(recorder_t *r)
{
    r->can.fd = socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
    if (r->can.fd < 0) {
        return fail_errno("socket(PF_CAN) for ", r->iface);
    }
    const unsigned ifindex = if_nametoindex(r->iface);
    if (ifindex == 0u) {
        fprintf(stderr, PROG ": CAN interface '%s' does not exist (--iface; see 'ip link')\n", r->iface);
        return 2;
    }
    if (stamp_options(&r->can, r->iface) != 0) {
        return 2;
    }
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = (int)ifindex;
    if (bind(r->can.fd, (const struct sockaddr *)&addr, sizeof addr) != 0) {
        return fail_errno("bind() to CAN interface ", r->iface);
    }
    return 0;
}

static int open_lcm(recorder_t *r, const tank_record_udpm_t *url, const char *text)
{
    r->lcm.fd = socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (r->lcm.fd < 0) {
        return fail_errno("socket(AF_INET) for ", text);
    }
    /* Every LCM process of the URL binds the same port: each gets its own copy of every datagram. */
    const int on = 1;
    if (setsockopt(r->lcm.fd, SOL_SOCKET, SO_REUSEADDR, &on, sizeof on) != 0) {
        return fail_errno("setsockopt(SO_REUSEADDR) for ", text);
    }
    if (url->recv_buf_size > 0u) {
        const int want = (int)url->recv_buf_size;
        (void)setsockopt(r->lcm.fd, SOL_SOCKET, SO_RCVBUF, &want, sizeof want);
    }
    if (stamp_options(&r->lcm, text) != 0) {
        return 2;
    }
    struct sockaddr_in addr;
    memset(&addr, 0, sizeof addr);
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_ANY);
    addr.sin_port = htons(url->port);
    if (bind(r->lcm.fd, (const struct sockaddr *)&addr, sizeof addr) != 0) {
        return fail_errno("bind() for ", text);
    }
    struct ip_mreq mreq;
    mreq.imr_multiaddr.s_addr = htonl(url->group);
    mreq.imr_interface.s_addr = htonl(INADDR_ANY);
    if (setsockopt(r->lcm.fd, IPPROTO_IP, IP_ADD_MEMBERSHIP, &mreq, sizeof mreq) != 0) {
        return fail_errno("joining the multicast group (IP_ADD_MEMBERSHIP; is there a multicast route?) of ",
                          text);
    }
    return 0;
}

static void prepare_batch(source_t *src, void *buffers, size_t size)
{
    memset(src->msgs, 0, sizeof src->msgs);
    for (unsigned i = 0; i < TANK_RECORD_BATCH; i++) {
        src->iov[i].iov_base = (uint8_t *)buffers + i * size;
        src->iov[i].iov_len = size;
        src->msgs[i].msg_hdr.msg_iov = &src->iov[i];
        src->msgs[i].msg_hdr.msg_iovlen = 1;
    }
}

/* Reads one batch (the control buffers are reset first). Returns the number read, 0 when nothing is
 * queued, -1 on a failure (printed). */
static int read_batch(source_t *src, const char *what)
{
    for (unsigned i = 0; i < TANK_RECORD_BATCH; i++) {
        src->msgs[i].msg_hdr.msg_control = src->control[i].buf;
        src->msgs[i].msg_hdr.msg_controllen = sizeof src->control[i].buf;
        src->msgs[i].msg_hdr.msg_flags = 0;
    }
    int n;
    do {
        n = recvmmsg(src->fd, src->msgs, TANK_RECORD_BATCH, MSG_DONTWAIT, NULL);
    } while (n < 0 && errno == EINTR);
    if (n < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK) {
            return 0;
        }
        fprintf(stderr, PROG ": reading %s failed: %s\n", what, strerror(errno));
        return -1;
    }
    return n;
}

/* Receive time (us since the epoch) and drop counter of datagram i. */
static void read_stamp(source_t *src, unsigned i, struct timeval *tv)
{
    tv->tv_sec = 0;
    tv->tv_usec = 0;
    struct msghdr *m = &src->msgs[i].msg_hdr;
    for (struct cmsghdr *c = CMSG_FIRSTHDR(m); c != NULL; c = CMSG_NXTHDR(m, c)) {
        if (c->cmsg_level != SOL_SOCKET) {
            continue;
        }
        if (c->cmsg_type == SCM_TIMESTAMP && c->cmsg_len >= CMSG_LEN(sizeof *tv)) {
            memcpy(tv, CMSG_DATA(c), sizeof *tv);
        } else if (c->cmsg_type == SO_RXQ_OVFL && c->cmsg_len >= CMSG_LEN(sizeof(uint32_t))) {
            memcpy(&src->dropped, CMSG_DATA(c), sizeof src->dropped);
        }
    }
    if (tv->tv_sec == 0 && gettimeofday(tv, NULL) != 0) {
        tv->tv_usec = 0; /* no stamp and no clock: recorded at 0 rather than lost */
    }
}

/* Reads and writes every queued CAN frame. False on a failure (printed). */
static bool drain_can(recorder_t *r)
{
    for (;;) {
        const int n = read_batch(&r->can, r->iface);
        if (n < 0) {
            return false;
        }
        for (unsigned i = 0; i < (unsigned)n; i++) {
            if (r->can.msgs[i].msg_len != CAN_MTU) {
                continue; /* CAN FD frames (CANFD_MTU) are not on this rig's bus */
            }
            struct timeval tv;
            read_stamp(&r->can, i, &tv);
            char line[TANK_RECORD_CANDUMP_LINE_MAX];
            const size_t len = tank_record_candump_line(line, sizeof line, (int64_t)tv.tv_sec,
                                                        (int64_t)tv.tv_usec, r->iface, &r->frames[i]);
            if (len > 0u && fwrite(line, 1, len, r->can.out) != len) {
                fprintf(stderr, PROG ": writing %s failed: %s\n", r->can.path, strerror(errno));
                return false;
            }
            r->can_frames++;
        }
        if ((unsigned)n < TANK_RECORD_BATCH) {
            return true;
        }
    }
}

/* Reads and writes every queued LCM datagram. False on a failure (printed). */
static bool drain_lcm(recorder_t *r)
{
    for (;;) {
        const int n = read_batch(&r->lcm, "LCM");
        if (n < 0) {
            return false;
        }
        for (unsigned i = 0; i < (unsigned)n; i++) {
            const char *channel = NULL;
            size_t channel_len = 0;
            const uint8_t *data = NULL;
            size_t data_len = 0;
            const uint8_t *buf = r->datagrams + (size_t)i * TANK_RECORD_DATAGRAM_MAX;
            if ((r->lcm.msgs[i].msg_hdr.msg_flags & MSG_TRUNC) != 0 ||
                tank_record_lcm_datagram(buf, r->lcm.msgs[i].msg_len, &channel, &channel_len, &data,
                                         &data_len) != TANK_RECORD_OK) {
                r->lcm_unrecorded++;
                continue;
            }
            struct timeval tv;
            read_stamp(&r->lcm, i, &tv);
            uint8_t header[TANK_RECORD_EVENT_HEADER];
            tank_record_event_header(header, r->lcm_messages, (int64_t)tv.tv_sec * 1000000 + tv.tv_usec,
                                     (uint32_t)channel_len, (uint32_t)data_len);
            if (fwrite(header, 1, sizeof header, r->lcm.out) != sizeof header ||
                fwrite(channel, 1, channel_len, r->lcm.out) != channel_len ||
                fwrite(data, 1, data_len, r->lcm.out) != data_len) {
                fprintf(stderr, PROG ": writing %s failed: %s\n", r->lcm.path, strerror(errno));
                return false;
            }
            r->lcm_messages++;
        }
        if ((unsigned)n < TANK_RECORD_BATCH) {
            return true;
        }
    }
}

static bool drain_and_flush(recorder_t *r)
{
    if (!drain_can(r) || !drain_lcm(r)) {
        return false;
    }
    /* Flushed every batch: the runner follows the LCM log while it grows. */
    if (fflush(r->can.out) != 0 || fflush(r->lcm.out) != 0) {
        fprintf(stderr, PROG ": writing the logs failed: %s\n", strerror(errno));
        return false;
    }
    return true;
}

static int record(recorder_t *r, int batch_ms)
{
    if (r->can.rcvbuf < TANK_RECORD_MIN_RCVBUF || r->lcm.rcvbuf < TANK_RECORD_MIN_RCVBUF) {
        batch_ms = 0; /* a small queue could overflow while the process sleeps */
    }
    const struct timespec pause = {.tv_sec = 0, .tv_nsec = (long)batch_ms * 1000000L};
    printf("ready\n");
    if (fflush(stdout) != 0) {
        return 1;
    }
    while (!tank_cli_stop_requested()) {
        struct pollfd fds[2] = {{.fd = r->can.fd, .events = POLLIN}, {.fd = r->lcm.fd, .events = POLLIN}};
        const int n = poll(fds, 2, -1);
        if (n < 0 && errno != EINTR) {
            fprintf(stderr, PROG ": poll failed: %s\n", strerror(errno));
            return 1;
        }
        if (!drain_and_flush(r)) {
            return 1;
        }
        if (batch_ms > 0 && !tank_cli_stop_requested()) {
            (void)nanosleep(&pause, NULL); /* a signal ends it early: the final batch follows */
        }
    }
    return drain_and_flush(r) ? 0 : 1;
}

static FILE *open_log(const char *path, char *buffer)
{
    FILE *f = fopen(path, "wb");
    if (f != NULL && setvbuf(f, buffer, _IOFBF, TANK_RECORD_FILE_BUFFER) != 0) {
        (void)fclose(f);
        return NULL;
    }
    return f;
}

int main(int argc, char **argv)
{
    static const struct option options[] = {
        {"iface", required_argument, NULL, 'i'},
        {"bus-log", required_argument, NULL, 'b'},
        {"lcm-url", required_argument, NULL, 'u'},
        {"lcm-log", required_argument, NULL, 'l'},
        {"batch-ms", required_argument, NULL, 'm'},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0},
    };
    const char *iface = NULL;
    const char *bus_log = NULL;
    const char *lcm_url = NULL;
    const char *lcm_log = NULL;
    long batch_ms = TANK_RECORD_BATCH_MS;
    int opt;
    opterr = 0;
    while ((opt = getopt_long(argc, argv, ":h", options, NULL)) != -1) {
        char *end = NULL;
        switch (opt) {
        case 'i':
            iface = optarg;
            break;
        case 'b':
            bus_log = optarg;
            break;
        case 'u':
            lcm_url = optarg;
            break;
        case 'l':
            lcm_log = optarg;
            break;
        case 'm':
            batch_ms = strtol(optarg, &end, 10);
            if (end == optarg || *end != '\0' || batch_ms < 0 || batch_ms > 1000) {
                fprintf(stderr, PROG ": --batch-ms '%s': allowed 0..1000\n", optarg);
                return 2;
            }
            break;
        case 'h':
            fputs(usage_text, stdout);
            return 0;
        case ':':
            fprintf(stderr, PROG ": option '%s' needs a value; see " PROG " --help\n", argv[optind - 1]);
            return 2;
        default:
            fprintf(stderr, PROG ": unknown option '%s'; see " PROG " --help\n", argv[optind - 1]);
            return 2;
        }
    }
    if (optind < argc || iface == NULL || bus_log == NULL || lcm_url == NULL || lcm_log == NULL) {
        fprintf(stderr, PROG ": --iface, --bus-log, --lcm-url and --lcm-log are required (no other "
                             "arguments); see " PROG " --help\n");
        return 2;
    }
    if (strlen(iface) == 0u || strlen(iface) >= IFNAMSIZ) {
        fprintf(stderr, PROG ": --iface '%s': allowed 1..%d characters\n", iface, IFNAMSIZ - 1);
        return 2;
    }
    tank_error_t err;
    tank_record_udpm_t url;
    if (!tank_record_parse_udpm(lcm_url, &url, &err)) {
        fprintf(stderr, PROG ": --lcm-url: %s\n", err.message);
        return 2;
    }
    if (tank_cli_catch_stop_signals(&err) != TANK_CLI_OK) {
        fprintf(stderr, PROG ": %s\n", err.message);
        return 1;
    }
    static recorder_t r;
    static char can_buffer[TANK_RECORD_FILE_BUFFER];
    static char lcm_buffer[TANK_RECORD_FILE_BUFFER];
    r.iface = iface;
    r.can.fd = -1;
    r.lcm.fd = -1;
    r.can.path = bus_log;
    r.lcm.path = lcm_log;
    r.datagrams = malloc((size_t)TANK_RECORD_BATCH * TANK_RECORD_DATAGRAM_MAX);
    int rc = 2;
    if (r.datagrams == NULL) {
        fprintf(stderr, PROG ": out of memory\n");
    } else if ((r.can.out = open_log(bus_log, can_buffer)) == NULL) {
        fail_errno("cannot create --bus-log ", bus_log);
    } else if ((r.lcm.out = open_log(lcm_log, lcm_buffer)) == NULL) {
        fail_errno("cannot create --lcm-log ", lcm_log);
    } else if (open_can(&r) == 0 && open_lcm(&r, &url, lcm_url) == 0) {
        prepare_batch(&r.can, r.frames, sizeof r.frames[0]);
        prepare_batch(&r.lcm, r.datagrams, TANK_RECORD_DATAGRAM_MAX);
        rc = record(&r, (int)batch_ms);
        fprintf(stderr,
                PROG ": summary can_frames=%llu lcm_messages=%llu can_dropped=%lu lcm_dropped=%lu "
                     "lcm_unrecorded=%llu\n",
                (unsigned long long)r.can_frames, (unsigned long long)r.lcm_messages,
                (unsigned long)r.can.dropped, (unsigned long)r.lcm.dropped,
                (unsigned long long)r.lcm_unrecorded);
    }
    /* A log that cannot be completed is a failed write (exit 1), whatever ended the recording. */
    if (r.can.out != NULL && fclose(r.can.out) != 0 && rc == 0) {
        (void)fail_errno("closing ", bus_log);
        rc = 1;
    }
    if (r.lcm.out != NULL && fclose(r.lcm.out) != 0 && rc == 0) {
        (void)fail_errno("closing ", lcm_log);
        rc = 1;
    }
    if (r.can.fd >= 0) {
        (void)close(r.can.fd);
    }
    if (r.lcm.fd >= 0) {
        (void)close(r.lcm.fd);
    }
    free(r.datagrams);
    return rc;
}
