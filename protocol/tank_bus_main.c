/* tank-bus: look at and talk to the rig's CAN bus with the same generated code and E2E checker the nodes use.
 *
 *   tank-bus decode --iface vcan0 | --log FILE    one line per frame: time, ID, name, signals, E2E verdict
 *   tank-bus send-setpoint --iface vcan0 H2_CM    an E2E-protected SETPOINT_CMD
 *   tank-bus send-reset --iface vcan0             CTRL_CMD RESET (leave SAFE)
 *   tank-bus send-algorithm --iface vcan0 pid|fuzzy|scheduled_pid   CTRL_CMD SET_ALGORITHM
 *   tank-bus encode FRAME [KEY=VALUE ...]         a frame in cansend syntax (ID#DATA)
 *   tank-bus frames                               the frame table compiled in from tank_rig.dbc
 *   tank-bus budget [--bitrate B] [--period S]    worst-case bus load of those frames (bus_budget.h)
 *   tank-bus inject --iface vcan0 --fault KIND    bus-level faults in controller time (protocol/bus_inject.h)
 *
 * Why the injector is C here and not Python (python-can): it needs the project's E2E encoding for the
 * forged and duplicate LEVEL2 frames (rig_encode), its reaction to a genuine LEVEL2 must come within the
 * same period, and a flood of 41 frames per 10 ms period must not itself stall the one-CPU sandbox.
 */
#include <errno.h>
#include <stddef.h>
#include <getopt.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "bus_budget.h"
#include "bus_inject.h"
#include "can_bus.h"
#include "candump_log.h"
#include "rig.h"
#include "rig_rx.h"
#include "rig_text.h"

#define EXIT_RUNTIME 1
#define EXIT_USAGE 2
/* A cyclic stream counts as timed out after this many missed cycles (the controller uses its own limits). */
#define DECODE_TIMEOUT_CYCLES 3u
/* Event streams (SETPOINT_CMD, EMCY): a new sender after this much silence starts a new sequence. */
#define DECODE_EVENT_GAP_US 500000u
#define RECV_SLICE_MS 100

static volatile sig_atomic_t stop_requested = 0;

static void on_signal(int sig)
{
    (void)sig;
    stop_requested = 1;
}

static void usage(FILE *out)
{
    fprintf(
        out,
        "Usage:\n"
        "  tank-bus decode (--iface NAME | --log FILE) [--count N] [--duration S] [--timeout-ms MS]\n"
        "  tank-bus send-setpoint --iface NAME [--counter N] H2_CM\n"
        "  tank-bus send-reset --iface NAME [--counter N]\n"
        "  tank-bus send-algorithm --iface NAME [--counter N] pid|fuzzy|scheduled_pid\n"
        "  tank-bus encode FRAME [--repeat N] [KEY=VALUE ...]\n"
        "  tank-bus frames\n"
        "  tank-bus budget [--bitrate B] [--period S] [--limit PCT] [--check]\n"
        "  tank-bus inject --iface NAME --fault KIND [--at S] [--duration S] [options]\n"
        "  tank-bus COMMAND --help\n"
        "\n"
        "Decodes and sends the frames of protocol/tank_rig.dbc with the same generated code and E2E\n"
        "checker as tank-controller and tank-plant. Run bus commands inside scripts/vcan-sandbox when the\n"
        "host kernel has no SocketCAN.\n"
        "\n"
        "Exit status: 0 done; 1 a runtime failure (bus error while running, unreadable log); 2 bad usage,\n"
        "a value outside its DBC range, or an interface that cannot be opened.\n");
}

static void usage_decode(FILE *out)
{
    fprintf(
        out,
        "Usage: tank-bus decode (--iface NAME | --log FILE) [options]\n"
        "\n"
        "Prints one line per frame: kernel (or log) timestamp in s, CAN ID, DBC name, E2E alive counter,\n"
        "signals in physical units and the E2E verdict of that stream:\n"
        "  INITIAL first frame of a stream, OK, REPEATED duplicate counter, WRONG_SEQUENCE frames lost,\n"
        "  CRC_ERROR corrupted or wrong data ID, TIMEOUT no new data for %u cycle times.\n"
        "Unknown IDs and malformed frames (wrong DLC, value out of DBC range) are shown with their raw\n"
        "bytes and the reason; they never stop the tool. Error frames (bus-off, error passive, ...) are\n"
        "shown as ERROR-FRAME lines. A summary per stream goes to stderr at the end.\n"
        "\n"
        "Options:\n"
        "  --iface NAME      live SocketCAN interface (vcan0, can0); Ctrl-C stops\n"
        "  --log FILE        a `candump -l` log file ('-' for stdin); E2E timeouts use the log's time\n"
        "  --count N         stop after N frames\n"
        "  --duration S      stop after S seconds (live only)\n"
        "  --timeout-ms MS   TIMEOUT after MS ms without new data on a cyclic stream (default: %u cycle\n"
        "                    times of the DBC; raise it for sensors slower than the DBC cycle)\n"
        "  --quiet-timeouts  do not print TIMEOUT lines\n"
        "  --help            this text\n",
        DECODE_TIMEOUT_CYCLES, DECODE_TIMEOUT_CYCLES);
}

/* The --iface/--counter/--help lines shared by every send command. */
#define SEND_OPTIONS_HELP                                                                                    \
    "Options:\n"                                                                                             \
    "  --iface NAME  SocketCAN interface (vcan0, can0)\n"                                                    \
    "  --counter N   E2E alive counter 0..14 (default 0). Each invocation is a new sender starting at\n"     \
    "                counter 0; the controller treats a frame that comes more than 0.5 s after the\n"        \
    "                previous one of the same frame as a new sequence, so invocations at least 0.5 s\n"      \
    "                apart need no --counter. Faster than that, give each one a different N (1, 2, ...):\n"  \
    "                the same counter again within 0.5 s is dropped as E2E REPEATED (a duplicate).\n"        \
    "  --help        this text\n"

static void usage_send_setpoint(FILE *out)
{
    fprintf(out,
            "Usage: tank-bus send-setpoint --iface NAME [--counter N] H2_CM\n"
            "\n"
            "Sends one SETPOINT_CMD (0x%03X, E2E protected) asking the controller for level H2_CM in tank "
            "2.\n"
            "H2_CM must lie in 0..%.0f cm (the DBC range; the controller checks its own limits and\n"
            "feasibility and keeps the old setpoint if it refuses).\n"
            "\n" SEND_OPTIONS_HELP,
            (unsigned)TANK_RIG_SETPOINT_CMD_FRAME_ID, RIG_SETPOINT_MAX_CM);
}

static void usage_send_reset(FILE *out)
{
    fprintf(out,
            "Usage: tank-bus send-reset --iface NAME [--counter N]\n"
            "\n"
            "Sends one CTRL_CMD (0x%03X, E2E protected) with Command = RESET: the controller leaves SAFE\n"
            "if no trip condition persists (then WAIT_FOR_NODES -> RUN), and refuses (stays in SAFE,\n"
            "says why on its stderr) while one does. This is the command-line reset.\n"
            "\n" SEND_OPTIONS_HELP,
            (unsigned)TANK_RIG_CTRL_CMD_FRAME_ID);
}

static void usage_send_algorithm(FILE *out)
{
    fprintf(out,
            "Usage: tank-bus send-algorithm --iface NAME [--counter N] pid|fuzzy|scheduled_pid\n"
            "\n"
            "Sends one CTRL_CMD (0x%03X, E2E protected) with Command = SET_ALGORITHM: the controller\n"
            "switches to PID (pid) or the fuzzy PID (fuzzy), bumplessly while in RUN.\n"
            "\n" SEND_OPTIONS_HELP,
            (unsigned)TANK_RIG_CTRL_CMD_FRAME_ID);
}

static void usage_encode(FILE *out)
{
    fprintf(out,
            "Usage: tank-bus encode FRAME [--repeat N] [KEY=VALUE ...]\n"
            "\n"
            "Prints the frame as ID#DATA (cansend syntax), E2E protected where the DBC says so; --repeat N\n"
            "prints N frames with advancing alive counters. Values are physical (cm, cm^3/s); unset keys\n"
            "are 0. FRAME and its keys:\n"
            "  SYNC                 counter\n"
            "  EMCY_<node>          code severity(0..3) info\n"
            "  PUMP_CMD             flow(cm^3/s) enable(0/1) mode(0 AUTO, 1 SAFE)\n"
            "  LEVEL1, LEVEL2       level(cm) status(bits: 1 under, 2 over, 4 fault, 8 not ready)\n"
            "  PUMP_FB              flow(cm^3/s) state(0..2) faults(bits) sync_echo\n"
            "  SETPOINT_CMD         h2(cm)\n"
            "  CTRL_CMD             command(1 RESET, 2 SET_ALGORITHM) algorithm(0 PID, 1 FUZZY_PID)\n"
            "  CTRL_STATUS          state(0..3) algorithm(0 PID, 1 FUZZY_PID) h2_setpoint(cm) faults\n"
            "  LEVEL_SWITCH         tank1 tank2(0 HEALTHY, 1 TRIPPED, 2 FAULT) not_ready(0/1)\n"
            "  NODE_INFO_<node>     major minor layout(32-bit layout hash, as hil commission reports it)\n"
            "  HEARTBEAT_<node>     state(0, 4, 5, 127) fault(0/1)\n"
            "<node>: CONTROLLER, PUMP, LEVEL1, LEVEL2, HMI, SWITCH.\n");
}

static bool parse_number(const char *text, double *out)
{
    errno = 0;
    char *end = NULL;
    const double v = strtod(text, &end);
    if (errno != 0 || end == text || *end != '\0' || !isfinite(v)) {
        return false;
    }
    *out = v;
    return true;
}

static bool parse_uint(const char *text, unsigned long max, unsigned long *out)
{
    errno = 0;
    char *end = NULL;
    if (text[0] == '-' || text[0] == '\0') {
        return false;
    }
    const unsigned long v = strtoul(text, &end, 0);
    if (errno != 0 || *end != '\0' || v > max) {
        return false;
    }
    *out = v;
    return true;
}

static uint64_t monotonic_us(void)
{
    struct timespec ts;
    if (clock_gettime(CLOCK_MONOTONIC, &ts) != 0) {
        return 0u;
    }
    return (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
}

static void install_signals(void)
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    (void)sigemptyset(&sa.sa_mask);
    if (sigaction(SIGINT, &sa, NULL) != 0 || sigaction(SIGTERM, &sa, NULL) != 0) {
        fprintf(stderr,
                "tank-bus: warning: cannot catch SIGINT/SIGTERM (%s); Ctrl-C ends without the summary\n",
                strerror(errno));
    }
}

/* ---- decode ---- */

typedef struct {
    rig_rx_t rx;
    bool reported_timeout[RIG_RX_MAX_STREAMS];
    uint64_t timeouts[RIG_RX_MAX_STREAMS];   /* episodes after the stream's first frame */
    uint64_t timeout_us[RIG_RX_MAX_STREAMS]; /* as configured */
    bool quiet_timeouts;
    uint64_t frames;
} decoder_t;

/* timeout_us 0: DECODE_TIMEOUT_CYCLES cycle times of each cyclic stream. */
static bool decoder_init(decoder_t *d, uint64_t timeout_us)
{
    memset(d, 0, sizeof *d);
    rig_rx_stream_config_t streams[RIG_RX_MAX_STREAMS];
    for (size_t i = 0; i < rig_frame_count(); ++i) {
        const rig_frame_info_t *info = rig_frame_at(i);
        const bool event = info->cycle_ms == 0u;
        streams[i] = (rig_rx_stream_config_t){
            .id = info->id,
            .timeout_us = event             ? DECODE_EVENT_GAP_US
                          : timeout_us > 0u ? timeout_us
                                            : (uint64_t)info->cycle_ms * 1000u * DECODE_TIMEOUT_CYCLES,
            .max_delta = 1,
            .event_driven = event,
        };
    }
    for (size_t i = 0; i < rig_frame_count(); ++i) {
        d->timeout_us[i] = streams[i].timeout_us;
    }
    const rig_rx_config_t cfg = {.streams = streams, .n_streams = rig_frame_count()};
    const rig_status_t st = rig_rx_init(&d->rx, &cfg);
    if (st != RIG_OK) {
        fprintf(stderr, "tank-bus: receiver set-up failed: %s\n", rig_strerror(st));
        return false;
    }
    return true;
}

static void decoder_frame(decoder_t *d, const struct can_frame *f, uint64_t ts_us, uint64_t now_us)
{
    rig_msg_t msg;
    e2e_verdict_t verdict = E2E_NONE;
    const rig_status_t st = rig_rx_process(&d->rx, f, now_us, &msg, &verdict);
    char line[RIG_TEXT_LINE_MAX];
    (void)rig_text_frame_line(line, sizeof line, ts_us, f, st, &msg, verdict);
    printf("%s\n", line);
    d->frames++;
}

/* Only streams seen at least once are supervised: a monitor does not know which nodes are on the bus. */
static void decoder_poll(decoder_t *d, uint64_t now_us, uint64_t ts_us)
{
    (void)rig_rx_poll_timeouts(&d->rx, now_us, NULL, 0);
    for (size_t i = 0; i < d->rx.n_streams; ++i) {
        const rig_rx_stream_t *s = &d->rx.streams[i];
        if (!e2e_checker_timed_out(&s->checker)) {
            d->reported_timeout[i] = false;
            continue;
        }
        if (s->stats.frames == 0u || d->reported_timeout[i]) {
            continue;
        }
        d->reported_timeout[i] = true;
        d->timeouts[i]++;
        if (!d->quiet_timeouts) {
            printf("%llu.%06llu 0x%03X %-20s no new data for more than %llu ms  E2E=TIMEOUT\n",
                   (unsigned long long)(ts_us / 1000000u), (unsigned long long)(ts_us % 1000000u),
                   (unsigned)s->info->id, s->info->name, (unsigned long long)(d->timeout_us[i] / 1000u));
        }
    }
}

static void decoder_summary(const decoder_t *d)
{
    fprintf(stderr, "tank-bus: %llu frames; unknown IDs: %llu\n", (unsigned long long)d->frames,
            (unsigned long long)d->rx.unknown_frames);
    fprintf(stderr, "%-5s %-20s %8s %7s %7s %8s %8s %9s %6s %7s %7s\n", "ID", "frame", "frames", "bad", "ok",
            "repeat", "wrongseq", "lost", "crc", "timeout", "decode");
    for (size_t i = 0; i < d->rx.n_streams; ++i) {
        const rig_rx_stream_t *s = &d->rx.streams[i];
        if (s->stats.frames == 0u) {
            continue;
        }
        const rig_stream_stats_t *st = &s->stats;
        fprintf(stderr, "0x%03X %-20s %8llu %7llu ", (unsigned)s->info->id, s->info->name,
                (unsigned long long)st->frames, (unsigned long long)st->drops);
        if (s->info->e2e) {
            fprintf(stderr, "%7llu %8llu %8llu %9llu %6llu ",
                    (unsigned long long)(st->e2e[E2E_OK] + st->e2e[E2E_INITIAL]),
                    (unsigned long long)st->e2e[E2E_REPEATED],
                    (unsigned long long)st->e2e[E2E_WRONG_SEQUENCE], (unsigned long long)st->lost_frames,
                    (unsigned long long)st->e2e[E2E_CRC_ERROR]);
        } else {
            fprintf(stderr, "%7s %8s %8s %9s %6s ", "-", "-", "-", "-", "-"); /* no E2E on this frame */
        }
        fprintf(stderr, "%7llu %7llu\n", (unsigned long long)d->timeouts[i],
                (unsigned long long)st->decode_errors);
    }
}

static int decode_log(decoder_t *d, const char *path, unsigned long count)
{
    FILE *in = strcmp(path, "-") == 0 ? stdin : fopen(path, "r");
    if (in == NULL) {
        fprintf(stderr, "tank-bus: cannot open log '%s': %s\n", path, strerror(errno));
        return EXIT_RUNTIME;
    }
    char line[512];
    unsigned long lineno = 0;
    int rc = 0;
    while (!stop_requested && (count == 0u || d->frames < count) && fgets(line, sizeof line, in) != NULL) {
        ++lineno;
        candump_log_entry_t e;
        tank_error_t why;
        switch (candump_log_parse(line, &e, &why)) {
        case CANDUMP_LOG_OK:
            decoder_poll(d, e.ts_us, e.ts_us);
            if ((e.frame.can_id & CAN_ERR_FLAG) != 0u) {
                can_bus_event_t ev;
                char text[128];
                (void)can_bus_event_from_frame(&e.frame, &ev);
                can_bus_event_describe(&ev, text, sizeof text);
                printf("%llu.%06llu ERROR-FRAME %s\n", (unsigned long long)(e.ts_us / 1000000u),
                       (unsigned long long)(e.ts_us % 1000000u), text);
            } else {
                decoder_frame(d, &e.frame, e.ts_us, e.ts_us);
            }
            break;
        case CANDUMP_LOG_SKIP:
            break;
        case CANDUMP_LOG_CAN_FD:
            printf("%s:%lu: CAN FD frame skipped (the rig uses classic CAN)\n", path, lineno);
            break;
        case CANDUMP_LOG_BAD:
            printf("%s:%lu: not a candump -l line (%s)\n", path, lineno, why.message);
            break;
        }
    }
    if (ferror(in)) {
        fprintf(stderr, "tank-bus: reading '%s' failed\n", path);
        rc = EXIT_RUNTIME;
    }
    if (in != stdin) {
        (void)fclose(in);
    }
    return rc;
}

static int decode_live(decoder_t *d, const char *iface, unsigned long count, double duration_s)
{
    can_bus_t bus;
    tank_error_t err;
    if (can_bus_open(&bus, iface, NULL, 0, &err) != CAN_BUS_OK) {
        fprintf(stderr, "tank-bus: %s\n", err.message);
        return EXIT_USAGE; /* as tank-controller and tank-plant: an unusable --iface is a usage error */
    }
    const uint64_t start_us = monotonic_us();
    const uint64_t limit_us = duration_s > 0.0 ? (uint64_t)(duration_s * 1e6) : 0u;
    int rc = 0;
    setvbuf(stdout, NULL, _IOLBF, 0);
    while (!stop_requested && (count == 0u || d->frames < count)) {
        const uint64_t now_us = monotonic_us();
        if (limit_us > 0u && now_us - start_us >= limit_us) {
            break;
        }
        struct can_frame f;
        uint64_t ts_us = 0;
        const can_bus_status_t st = can_bus_recv(&bus, &f, &ts_us, RECV_SLICE_MS, &err);
        if (st == CAN_BUS_OK) {
            decoder_frame(d, &f, ts_us, monotonic_us());
        } else if (st == CAN_BUS_EVENT) {
            can_bus_event_t ev;
            char text[128];
            (void)can_bus_event_from_frame(&f, &ev);
            can_bus_event_describe(&ev, text, sizeof text);
            printf("%llu.%06llu ERROR-FRAME %s (tx errors %u, rx errors %u)\n",
                   (unsigned long long)(ts_us / 1000000u), (unsigned long long)(ts_us % 1000000u), text,
                   (unsigned)ev.tx_errors, (unsigned)ev.rx_errors);
        } else if (st != CAN_BUS_TIMEOUT) {
            fprintf(stderr, "tank-bus: receiving on '%s' failed: %s (%s)\n", iface, can_bus_strerror(st),
                    strerror(err.sys_errno));
            rc = EXIT_RUNTIME;
            break;
        }
        struct timespec rt;
        const uint64_t wall_us = clock_gettime(CLOCK_REALTIME, &rt) == 0
                                     ? (uint64_t)rt.tv_sec * 1000000u + (uint64_t)rt.tv_nsec / 1000u
                                     : 0u;
        decoder_poll(d, monotonic_us(), wall_us);
    }
    if (can_bus_stats(&bus)->rx_overflow > 0u) {
        fprintf(stderr, "tank-bus: the kernel dropped %llu frames (receive queue overflow)\n",
                (unsigned long long)can_bus_stats(&bus)->rx_overflow);
    }
    can_bus_close(&bus);
    return rc;
}

static int cmd_decode(int argc, char **argv)
{
    static const struct option opts[] = {
        {"iface", required_argument, NULL, 'i'},    {"log", required_argument, NULL, 'l'},
        {"count", required_argument, NULL, 'c'},    {"duration", required_argument, NULL, 'd'},
        {"quiet-timeouts", no_argument, NULL, 'q'}, {"timeout-ms", required_argument, NULL, 't'},
        {"help", no_argument, NULL, 'h'},           {NULL, 0, NULL, 0},
    };
    const char *iface = NULL;
    const char *log = NULL;
    unsigned long count = 0;
    double duration_s = 0.0;
    bool quiet = false;
    unsigned long timeout_ms = 0;
    int c;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (c) {
        case 'i':
            iface = optarg;
            break;
        case 'l':
            log = optarg;
            break;
        case 'c':
            if (!parse_uint(optarg, 1000000000ul, &count)) {
                fprintf(stderr, "tank-bus decode: --count '%s': expected a whole number >= 0\n", optarg);
                return EXIT_USAGE;
            }
            break;
        case 'd':
            if (!parse_number(optarg, &duration_s) || duration_s <= 0.0) {
                fprintf(stderr, "tank-bus decode: --duration '%s': expected seconds > 0\n", optarg);
                return EXIT_USAGE;
            }
            break;
        case 'q':
            quiet = true;
            break;
        case 't':
            if (!parse_uint(optarg, 3600000ul, &timeout_ms) || timeout_ms == 0u) {
                fprintf(stderr, "tank-bus decode: --timeout-ms '%s': expected 1..3600000\n", optarg);
                return EXIT_USAGE;
            }
            break;
        case 'h':
            usage_decode(stdout);
            return 0;
        default:
            usage_decode(stderr);
            return EXIT_USAGE;
        }
    }
    if ((iface == NULL) == (log == NULL) || optind != argc) {
        fprintf(stderr, "tank-bus decode: give exactly one of --iface NAME or --log FILE\n");
        usage_decode(stderr);
        return EXIT_USAGE;
    }
    static decoder_t d;
    if (!decoder_init(&d, (uint64_t)timeout_ms * 1000u)) {
        return EXIT_RUNTIME;
    }
    d.quiet_timeouts = quiet;
    install_signals();
    const int rc = log != NULL ? decode_log(&d, log, count) : decode_live(&d, iface, count, duration_s);
    (void)fflush(stdout);
    decoder_summary(&d);
    return rc;
}

/* ---- encode / send ---- */

static bool frame_by_name(const char *name, rig_msg_t *msg)
{
    for (size_t i = 0; i < rig_frame_count(); ++i) {
        const rig_frame_info_t *info = rig_frame_at(i);
        if (strcasecmp(info->name, name) == 0) {
            memset(msg, 0, sizeof *msg);
            msg->kind = info->kind;
            msg->node = info->node;
            return true;
        }
    }
    return false;
}

/* One KEY=VALUE of `tank-bus encode`: the field of rig_msg_t it sets. Storage limits are checked here, DBC
 * ranges by rig_encode. */
typedef enum {
    KEY_NUMBER, /* a double, any finite number */
    KEY_WHOLE,  /* an unsigned integer or enum of `size` bytes, 0..max */
    KEY_FLAG,   /* a bool, 0 or 1 */
} key_type_t;

typedef struct {
    rig_msg_kind_t kind;
    const char *key;
    key_type_t type;
    unsigned long max; /* KEY_WHOLE, KEY_FLAG: largest value accepted */
    size_t offset;     /* of the field in rig_msg_t */
    size_t size;       /* of the field */
} key_row_t;

#define KEY_FIELD(member) offsetof(rig_msg_t, member), sizeof(((rig_msg_t *)NULL)->member)
#define KEY_NUM(kind, key, member)                                                                           \
    {                                                                                                        \
        kind, key, KEY_NUMBER, 0u, KEY_FIELD(member)                                                         \
    }
#define KEY_UINT(kind, key, max, member)                                                                     \
    {                                                                                                        \
        kind, key, KEY_WHOLE, max, KEY_FIELD(member)                                                         \
    }
#define KEY_BOOL(kind, key, member)                                                                          \
    {                                                                                                        \
        kind, key, KEY_FLAG, 1u, KEY_FIELD(member)                                                           \
    }

static const key_row_t ENCODE_KEYS[] = {
    KEY_UINT(RIG_MSG_SYNC, "counter", 255u, sync.counter),
    KEY_UINT(RIG_MSG_EMCY, "code", 0xFFFFu, emcy.code),
    KEY_UINT(RIG_MSG_EMCY, "severity", 255u, emcy.severity),
    KEY_UINT(RIG_MSG_EMCY, "info", 0xFFFFFFFFul, emcy.info),
    KEY_NUM(RIG_MSG_PUMP_CMD, "flow", pump_cmd.flow_cm3s),
    KEY_BOOL(RIG_MSG_PUMP_CMD, "enable", pump_cmd.enable),
    KEY_UINT(RIG_MSG_PUMP_CMD, "mode", 255u, pump_cmd.mode),
    KEY_NUM(RIG_MSG_LEVEL, "level", level.level_cm),
    KEY_UINT(RIG_MSG_LEVEL, "status", 255u, level.status),
    KEY_NUM(RIG_MSG_PUMP_FB, "flow", pump_fb.flow_cm3s),
    KEY_UINT(RIG_MSG_PUMP_FB, "state", 255u, pump_fb.status),
    KEY_UINT(RIG_MSG_PUMP_FB, "faults", 255u, pump_fb.faults),
    KEY_UINT(RIG_MSG_PUMP_FB, "sync_echo", 255u, pump_fb.sync_echo),
    KEY_NUM(RIG_MSG_SETPOINT, "h2", setpoint.h2_cm),
    KEY_UINT(RIG_MSG_CTRL_CMD, "command", 255u, ctrl_cmd.command),
    KEY_UINT(RIG_MSG_CTRL_CMD, "algorithm", 255u, ctrl_cmd.algorithm),
    KEY_UINT(RIG_MSG_CTRL_STATUS, "state", 255u, ctrl_status.state),
    KEY_UINT(RIG_MSG_CTRL_STATUS, "algorithm", 255u, ctrl_status.algorithm),
    KEY_NUM(RIG_MSG_CTRL_STATUS, "h2_setpoint", ctrl_status.h2_setpoint_cm),
    KEY_UINT(RIG_MSG_CTRL_STATUS, "faults", 0xFFFFFFFFul, ctrl_status.faults),
    KEY_UINT(RIG_MSG_HEARTBEAT, "state", 255u, heartbeat.state),
    KEY_BOOL(RIG_MSG_HEARTBEAT, "fault", heartbeat.fault),
    KEY_UINT(RIG_MSG_LEVEL_SWITCH, "tank1", 255u, level_switch.tank[0]),
    KEY_UINT(RIG_MSG_LEVEL_SWITCH, "tank2", 255u, level_switch.tank[1]),
    KEY_BOOL(RIG_MSG_LEVEL_SWITCH, "not_ready", level_switch.not_ready),
    KEY_UINT(RIG_MSG_NODE_INFO, "major", 255u, node_info.protocol_major),
    KEY_UINT(RIG_MSG_NODE_INFO, "minor", 255u, node_info.protocol_minor),
    KEY_UINT(RIG_MSG_NODE_INFO, "layout", 0xFFFFFFFFul, node_info.layout_hash),
};

/* The enums of rig_msg_t are stored as the unsigned integer of their size (all their values are >= 0). */
_Static_assert(sizeof(rig_pump_mode_t) == sizeof(uint32_t) && sizeof(rig_nmt_state_t) == sizeof(uint32_t),
               "enum fields are 32-bit");

/* Writes the whole number u into a field of `size` bytes. */
static bool store_whole(void *field, size_t size, unsigned long u)
{
    if (size == sizeof(uint8_t)) {
        const uint8_t v = (uint8_t)u;
        memcpy(field, &v, sizeof v);
    } else if (size == sizeof(uint16_t)) {
        const uint16_t v = (uint16_t)u;
        memcpy(field, &v, sizeof v);
    } else if (size == sizeof(uint32_t)) {
        const uint32_t v = (uint32_t)u;
        memcpy(field, &v, sizeof v);
    } else {
        return false;
    }
    return true;
}

/* Sets one KEY=VALUE of msg. */
static bool set_field(rig_msg_t *msg, const char *key, const char *value)
{
    const key_row_t *row = NULL;
    for (size_t i = 0; i < sizeof ENCODE_KEYS / sizeof ENCODE_KEYS[0] && row == NULL; ++i) {
        if (ENCODE_KEYS[i].kind == msg->kind && strcmp(ENCODE_KEYS[i].key, key) == 0) {
            row = &ENCODE_KEYS[i];
        }
    }
    if (row == NULL) {
        fprintf(stderr, "tank-bus encode: no key '%s' in %s (see tank-bus encode --help)\n", key,
                rig_frame_info(rig_can_id(msg->kind, msg->node))->name);
        return false;
    }
    unsigned char *field = (unsigned char *)msg + row->offset;
    if (row->type == KEY_NUMBER) {
        double v;
        if (!parse_number(value, &v)) {
            fprintf(stderr, "tank-bus encode: %s=%s: expected a number\n", key, value);
            return false;
        }
        memcpy(field, &v, sizeof v);
        return true;
    }
    unsigned long u = 0;
    if (!parse_uint(value, 0xFFFFFFFFul, &u) || u > row->max) {
        fprintf(stderr, "tank-bus encode: %s=%s: expected a whole number 0..%lu\n", key, value, row->max);
        return false;
    }
    if (row->type == KEY_FLAG) {
        const bool flag = u != 0u;
        memcpy(field, &flag, sizeof flag);
        return true;
    }
    if (!store_whole(field, row->size, u)) {
        fprintf(stderr, "tank-bus encode: internal error: key '%s' is %zu bytes wide\n", key, row->size);
        return false;
    }
    return true;
}

static void print_cansend(const struct can_frame *f)
{
    printf("%03X#", (unsigned)f->can_id);
    for (unsigned i = 0; i < f->can_dlc; ++i) {
        printf("%02X", (unsigned)f->data[i]);
    }
    printf("\n");
}

static void report_encode_error(const char *tool, rig_status_t st, const tank_error_t *err, const char *frame)
{
    if (st == RIG_ERR_RANGE) {
        /* The message names FRAME.Signal, the value and what the DBC allows. */
        fprintf(stderr, "%s: %s (see tank-bus encode --help or docs/protocol.md)\n", tool, err->message);
    } else {
        fprintf(stderr, "%s: %s: %s\n", tool, frame, err->message);
    }
}

static int cmd_encode(int argc, char **argv)
{
    unsigned long repeat = 1;
    if (argc < 2 || strcmp(argv[1], "--help") == 0) {
        usage_encode(argc < 2 ? stderr : stdout);
        return argc < 2 ? EXIT_USAGE : 0;
    }
    rig_msg_t msg;
    if (!frame_by_name(argv[1], &msg)) {
        fprintf(stderr, "tank-bus encode: unknown frame '%s' (tank-bus frames lists them)\n", argv[1]);
        return EXIT_USAGE;
    }
    for (int i = 2; i < argc; ++i) {
        if (strcmp(argv[i], "--repeat") == 0 && i + 1 < argc) {
            if (!parse_uint(argv[i + 1], 1000u, &repeat) || repeat == 0u) {
                fprintf(stderr, "tank-bus encode: --repeat '%s': expected 1..1000\n", argv[i + 1]);
                return EXIT_USAGE;
            }
            ++i;
            continue;
        }
        char key[32];
        const char *eq = strchr(argv[i], '=');
        if (eq == NULL || eq == argv[i] || (size_t)(eq - argv[i]) >= sizeof key) {
            fprintf(stderr, "tank-bus encode: '%s': expected KEY=VALUE\n", argv[i]);
            return EXIT_USAGE;
        }
        memcpy(key, argv[i], (size_t)(eq - argv[i]));
        key[eq - argv[i]] = '\0';
        if (!set_field(&msg, key, eq + 1)) {
            return EXIT_USAGE;
        }
    }
    static rig_tx_state_t tx;
    rig_tx_init(&tx);
    for (unsigned long n = 0; n < repeat; ++n) {
        struct can_frame f;
        tank_error_t err;
        const rig_status_t st = rig_encode(&msg, &tx, &f, &err);
        if (st != RIG_OK) {
            report_encode_error("tank-bus encode", st, &err, argv[1]);
            return EXIT_USAGE;
        }
        print_cansend(&f);
    }
    return 0;
}

/* Builds the message of a send command from its positional value (NULL when it takes none). Returns -1
 * when msg is ready, else the exit status (after a message on stderr). */
typedef int (*send_build_fn)(const char *tool, const char *value, rig_msg_t *msg);

/* What distinguishes the send commands; the option parsing and the sending are shared. */
typedef struct {
    const char *command;        /* "send-setpoint" */
    const char *tool;           /* "tank-bus send-setpoint", for messages */
    void (*usage)(FILE *out);   /* the command's --help */
    bool takes_value;           /* one positional argument (setpoint, algorithm name) */
    bool value_may_be_negative; /* a "-1" is the value (and gets the range error), not an option */
    const char *need;           /* what the command needs, for the usage error */
    send_build_fn build;
} send_spec_t;

/* Parses --iface, --counter, --help and the positional value. Returns -1 to go on, else the exit status. */
static int parse_send_args(const send_spec_t *spec, int argc, char **argv, const char **iface,
                           unsigned long *counter, const char **value)
{
    static const struct option opts[] = {
        {"iface", required_argument, NULL, 'i'},
        {"counter", required_argument, NULL, 'c'},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0},
    };
    *iface = NULL;
    *counter = 0;
    *value = NULL;
    /* A negative setpoint ("-1") would look like an option to getopt; take it out first so that the user gets
     * the range error, not "unrecognized option". */
    const char *negative = NULL;
    char *args[64];
    int nargs = 0;
    for (int i = 0; i < argc && nargs < (int)(sizeof args / sizeof args[0]); ++i) {
        double v;
        const bool option_value =
            i > 0 && (strcmp(argv[i - 1], "--counter") == 0 || strcmp(argv[i - 1], "--iface") == 0);
        if (spec->value_may_be_negative && i > 0 && !option_value && argv[i][0] == '-' && negative == NULL &&
            parse_number(argv[i], &v)) {
            negative = argv[i];
        } else {
            args[nargs++] = argv[i];
        }
    }
    int c;
    optind = 1;
    while ((c = getopt_long(nargs, args, "", opts, NULL)) != -1) {
        switch (c) {
        case 'i':
            *iface = optarg;
            break;
        case 'c':
            if (!parse_uint(optarg, E2E_COUNTER_MAX, counter)) {
                fprintf(stderr, "%s: --counter '%s': allowed 0..%u\n", spec->tool, optarg, E2E_COUNTER_MAX);
                return EXIT_USAGE;
            }
            break;
        case 'h':
            spec->usage(stdout);
            return 0;
        default:
            spec->usage(stderr);
            return EXIT_USAGE;
        }
    }
    const int positional = nargs - optind + (negative != NULL ? 1 : 0);
    *value = negative != NULL ? negative : (optind < nargs ? args[optind] : NULL);
    if (*iface == NULL || positional != (spec->takes_value ? 1 : 0)) {
        fprintf(stderr, "%s: need %s\n", spec->tool, spec->need);
        spec->usage(stderr);
        return EXIT_USAGE;
    }
    return -1;
}

/* Encodes msg with alive counter `counter` and sends it once on iface (a send-only socket). */
static int send_frame(const send_spec_t *spec, const char *iface, unsigned long counter, const rig_msg_t *msg)
{
    static rig_tx_state_t tx;
    rig_tx_init(&tx);
    const rig_frame_info_t *info = rig_frame_info(rig_can_id(msg->kind, msg->node));
    if (info == NULL || !rig_tx_set_counter(&tx, info->id, (uint8_t)counter)) {
        fprintf(stderr, "%s: internal error: no E2E frame for this command\n", spec->tool);
        return EXIT_RUNTIME;
    }
    struct can_frame f;
    tank_error_t err;
    const rig_status_t st = rig_encode(msg, &tx, &f, &err);
    if (st != RIG_OK) {
        report_encode_error(spec->tool, st, &err, info->name);
        return st == RIG_ERR_RANGE ? EXIT_USAGE : EXIT_RUNTIME;
    }
    can_bus_t bus;
    static const canid_t none[1] = {0};
    if (can_bus_open(&bus, iface, none, 0, &err) != CAN_BUS_OK) {
        fprintf(stderr, "%s: %s\n", spec->tool, err.message);
        return EXIT_USAGE;
    }
    const can_bus_status_t sst = can_bus_send(&bus, &f, &err);
    can_bus_close(&bus);
    if (sst != CAN_BUS_OK) {
        fprintf(stderr, "%s: sending on '%s' failed: %s\n", spec->tool, iface, can_bus_strerror(sst));
        return EXIT_RUNTIME;
    }
    rig_msg_t sent;
    char signals[160];
    if (rig_decode(&f, &sent) != RIG_OK) {
        fprintf(stderr, "%s: internal error: the frame sent does not decode\n", spec->tool);
        return EXIT_RUNTIME;
    }
    (void)rig_text_signals(&sent, signals, sizeof signals);
    printf("sent %s %s (E2E counter %lu) on %s: ", info->name, signals, counter, iface);
    print_cansend(&f);
    return 0;
}

static int build_setpoint(const char *tool, const char *value, rig_msg_t *msg)
{
    double h2_cm;
    if (!parse_number(value, &h2_cm)) {
        fprintf(stderr, "%s: '%s' is not a number (setpoint in cm, 0..%.0f)\n", tool, value,
                RIG_SETPOINT_MAX_CM);
        return EXIT_USAGE;
    }
    if (!(h2_cm >= 0.0 && h2_cm <= RIG_SETPOINT_MAX_CM)) {
        fprintf(
            stderr,
            "%s: setpoint %g cm is outside 0..%.0f cm (SETPOINT_CMD.H2Setpoint in protocol/tank_rig.dbc); "
            "nothing sent\n",
            tool, h2_cm, RIG_SETPOINT_MAX_CM);
        return EXIT_USAGE;
    }
    *msg = (rig_msg_t){.kind = RIG_MSG_SETPOINT, .node = RIG_NODE_HMI, .setpoint = {.h2_cm = h2_cm}};
    return -1;
}

static int build_reset(const char *tool, const char *value, rig_msg_t *msg)
{
    (void)tool;
    (void)value;
    *msg = (rig_msg_t){.kind = RIG_MSG_CTRL_CMD,
                       .node = RIG_NODE_HMI,
                       .ctrl_cmd = {.command = RIG_CTRL_CMD_RESET, .algorithm = RIG_ALGO_PID}};
    return -1;
}

static int build_algorithm(const char *tool, const char *value, rig_msg_t *msg)
{
    rig_algorithm_t algorithm;
    if (strcasecmp(value, "pid") == 0) {
        algorithm = RIG_ALGO_PID;
    } else if (strcasecmp(value, "fuzzy") == 0 || strcasecmp(value, "fuzzy_pid") == 0) {
        algorithm = RIG_ALGO_FUZZY_PID;
    } else if (strcasecmp(value, "scheduled_pid") == 0) {
        algorithm = RIG_ALGO_SCHEDULED_PID;
    } else {
        fprintf(stderr, "%s: unknown algorithm '%s'; allowed: pid, fuzzy, scheduled_pid\n", tool, value);
        return EXIT_USAGE;
    }
    *msg = (rig_msg_t){.kind = RIG_MSG_CTRL_CMD,
                       .node = RIG_NODE_HMI,
                       .ctrl_cmd = {.command = RIG_CTRL_CMD_SET_ALGORITHM, .algorithm = algorithm}};
    return -1;
}

static const send_spec_t SEND_COMMANDS[] = {
    {"send-setpoint", "tank-bus send-setpoint", usage_send_setpoint, true, true,
     "--iface NAME and one setpoint H2_CM", build_setpoint},
    {"send-reset", "tank-bus send-reset", usage_send_reset, false, false,
     "--iface NAME and no other argument", build_reset},
    {"send-algorithm", "tank-bus send-algorithm", usage_send_algorithm, true, false,
     "--iface NAME and one algorithm (pid or fuzzy)", build_algorithm},
};

static int cmd_send(const send_spec_t *spec, int argc, char **argv)
{
    const char *iface;
    const char *value;
    unsigned long counter;
    int rc = parse_send_args(spec, argc, argv, &iface, &counter, &value);
    if (rc >= 0) {
        return rc;
    }
    rig_msg_t msg;
    rc = spec->build(spec->tool, value, &msg);
    if (rc >= 0) {
        return rc;
    }
    return send_frame(spec, iface, counter, &msg);
}

static int cmd_frames(void)
{
    printf("%-5s %-20s %-10s %3s %-4s %s\n", "ID", "name", "sender", "DLC", "E2E", "cycle_ms");
    for (size_t i = 0; i < rig_frame_count(); ++i) {
        const rig_frame_info_t *info = rig_frame_at(i);
        printf("0x%03X %-20s %-10s %3u %-4s %u\n", (unsigned)info->id, info->name, rig_node_name(info->node),
               (unsigned)info->dlc, info->e2e ? "yes" : "no", (unsigned)info->cycle_ms);
    }
    return 0;
}

/* Defaults of tank-bus budget: the bus of docs/controller.md and the limit of docs/real-rig.md. */
#define BUDGET_DEFAULT_BITRATE 500000.0
#define BUDGET_DEFAULT_PERIOD_S 0.01
#define BUDGET_DEFAULT_LIMIT_PCT 10.0
/* The other common CAN bit rate, for the line on what it allows. */
#define BUDGET_SLOW_BITRATE 250000.0

static void usage_budget(FILE *out)
{
    fprintf(
        out,
        "Usage: tank-bus budget [--bitrate B] [--period S] [--limit PCT] [--check]\n"
        "\n"
        "Worst-case load of the frames of protocol/tank_rig.dbc (as compiled in) on a classic CAN bus\n"
        "with 11-bit IDs: per frame 47 + 8 DLC bits (intermission included) plus the worst-case stuff\n"
        "bits floor((34 + 8 DLC - 1) / 4). The frames whose DBC cycle is SYNC's (%u ms: sent once per\n"
        "control period) scale with --period; the others keep their GenMsgCycleTime; event frames\n"
        "(EMCY, SETPOINT_CMD, CTRL_CMD) are listed but not in the cyclic load. Prints one row per frame,\n"
        "the total, and the shortest control period that keeps the worst case within the limit at this\n"
        "bit rate and at 250 kbit/s.\n"
        "\n"
        "Options:\n"
        "  --bitrate B   bus bit rate in bit/s (default %.0f)\n"
        "  --period S    control period in s (default %.3g)\n"
        "  --limit PCT   load limit in percent of the bit rate, (0, 100] (default %.3g)\n"
        "  --check       exit 1 when the worst-case load is above the limit\n"
        "  --help        this text\n",
        (unsigned)TANK_RIG_SYNC_CYCLE_TIME_MS, BUDGET_DEFAULT_BITRATE, BUDGET_DEFAULT_PERIOD_S,
        BUDGET_DEFAULT_LIMIT_PCT);
}

/* The compiled-in frame table as budget input: frames on SYNC's cycle are sent once per control period. */
static void budget_frames(bus_budget_frame_t *frames)
{
    for (size_t i = 0; i < rig_frame_count(); ++i) {
        const rig_frame_info_t *info = rig_frame_at(i);
        frames[i] = (bus_budget_frame_t){.name = info->name,
                                         .dlc = info->dlc,
                                         .cycle_ms = info->cycle_ms,
                                         .per_period = info->cycle_ms == TANK_RIG_SYNC_CYCLE_TIME_MS};
    }
}

static void budget_print_min_period(const bus_budget_frame_t *frames, size_t n, double bitrate, double limit)
{
    double min_s = 0.0;
    tank_error_t err;
    if (bus_budget_min_period(frames, n, bitrate, limit, &min_s, &err) == BUS_BUDGET_OK) {
        printf("at %.0f kbit/s: worst case <= %.3g %% for a period of %.2f ms or more\n", bitrate / 1000.0,
               100.0 * limit, 1000.0 * min_s);
    } else {
        printf("at %.0f kbit/s: %s\n", bitrate / 1000.0, err.message);
    }
}

static int cmd_budget(int argc, char **argv)
{
    static const struct option opts[] = {
        {"bitrate", required_argument, NULL, 'b'}, {"period", required_argument, NULL, 'p'},
        {"limit", required_argument, NULL, 'l'},   {"check", no_argument, NULL, 'c'},
        {"help", no_argument, NULL, 'h'},          {NULL, 0, NULL, 0}};
    double bitrate = BUDGET_DEFAULT_BITRATE;
    double period_s = BUDGET_DEFAULT_PERIOD_S;
    double limit_pct = BUDGET_DEFAULT_LIMIT_PCT;
    bool check = false;
    optind = 1;
    opterr = 0;
    for (;;) {
        const int c = getopt_long(argc, argv, "", opts, NULL);
        if (c == -1) {
            break;
        }
        switch (c) {
        case 'b':
            if (!parse_number(optarg, &bitrate) || !(bitrate >= 1000.0 && bitrate <= 1000000.0)) {
                fprintf(stderr, "tank-bus budget: --bitrate '%s': allowed: 1000 .. 1000000 bit/s\n", optarg);
                return EXIT_USAGE;
            }
            break;
        case 'p':
            if (!parse_number(optarg, &period_s) || !(period_s >= 0.0001 && period_s <= 10.0)) {
                fprintf(stderr, "tank-bus budget: --period '%s': allowed: 0.0001 .. 10 s\n", optarg);
                return EXIT_USAGE;
            }
            break;
        case 'l':
            if (!parse_number(optarg, &limit_pct) || !(limit_pct > 0.0 && limit_pct <= 100.0)) {
                fprintf(stderr, "tank-bus budget: --limit '%s': allowed: a percentage in (0, 100]\n", optarg);
                return EXIT_USAGE;
            }
            break;
        case 'c':
            check = true;
            break;
        case 'h':
            usage_budget(stdout);
            return 0;
        default:
            fprintf(stderr, "tank-bus budget: unknown or incomplete option '%s'\n", argv[optind - 1]);
            usage_budget(stderr);
            return EXIT_USAGE;
        }
    }
    if (optind < argc) {
        fprintf(stderr, "tank-bus budget: unexpected argument '%s'\n", argv[optind]);
        return EXIT_USAGE;
    }
    bus_budget_frame_t frames[RIG_NUM_FRAMES];
    bus_budget_row_t rows[RIG_NUM_FRAMES];
    budget_frames(frames);
    bus_budget_total_t total;
    tank_error_t err;
    if (bus_budget_compute(frames, RIG_NUM_FRAMES, period_s, bitrate, rows, &total, &err) != BUS_BUDGET_OK) {
        fprintf(stderr, "tank-bus budget: %s\n", err.message);
        return EXIT_USAGE;
    }
    printf("%-5s %-20s %3s %-9s %8s %9s %11s %9s\n", "ID", "name", "DLC", "cycle", "frames/s", "bits",
           "bit/s worst", "% worst");
    for (size_t i = 0; i < RIG_NUM_FRAMES; ++i) {
        const rig_frame_info_t *info = rig_frame_at(i);
        char cycle[16];
        if (frames[i].per_period) {
            (void)snprintf(cycle, sizeof cycle, "period");
        } else if (info->cycle_ms == 0u) {
            (void)snprintf(cycle, sizeof cycle, "event");
        } else {
            (void)snprintf(cycle, sizeof cycle, "%u ms", (unsigned)info->cycle_ms);
        }
        char bits[16];
        (void)snprintf(bits, sizeof bits, "%u..%u", rows[i].bits_nominal, rows[i].bits_worst);
        printf("0x%03X %-20s %3u %-9s %8.1f %9s %11.0f %8.2f%%\n", (unsigned)info->id, info->name,
               (unsigned)info->dlc, cycle, rows[i].rate_hz, bits, rows[i].bps_worst,
               100.0 * rows[i].bps_worst / bitrate);
    }
    const double limit = limit_pct / 100.0;
    const bool within = total.load_worst <= limit;
    printf("total at %.0f kbit/s, period %.4g ms: %.0f bit/s nominal (%.2f %%), %.0f bit/s worst case (%.2f "
           "%%): "
           "%s the %.3g %% limit\n",
           bitrate / 1000.0, 1000.0 * period_s, total.bps_nominal, 100.0 * total.load_nominal,
           total.bps_worst, 100.0 * total.load_worst, within ? "within" : "ABOVE", limit_pct);
    budget_print_min_period(frames, RIG_NUM_FRAMES, bitrate, limit);
    if (bitrate > BUDGET_SLOW_BITRATE || bitrate < BUDGET_SLOW_BITRATE) {
        budget_print_min_period(frames, RIG_NUM_FRAMES, BUDGET_SLOW_BITRATE, limit);
    }
    return check && !within ? EXIT_RUNTIME : 0;
}

static void usage_inject(FILE *out)
{
    fprintf(out,
            "Usage: tank-bus inject --iface NAME --fault KIND [options]\n"
            "\n"
            "A bus-level fault for the fault campaign, timed in controller time: the injector counts the\n"
            "controller's SYNC frames (SYNC n = controller time n * --period) and is active from --at for\n"
            "--duration seconds. Start it before the controller. KIND:\n"
            "  flood         a babbling node: --rate frames/s (default %.0f, 90 %% of 500 kbit/s in 8-byte\n"
            "                frames) on --id (default 0x%03X, below the level frames)\n"
            "  garbage       --rate (default 200) random frames/s: protected IDs with a wrong DLC or CRC,\n"
            "                random IDs with random data (never a valid protected frame, never SYNC)\n"
            "  duplicate     a second LEVEL2 sender with its own alive counter after each genuine LEVEL2\n"
            "                (--value CM, default: the genuine reading)\n"
            "  forge         LEVEL2 = --value CM (default 0) with the next counter and a correct CRC after\n"
            "                each genuine LEVEL2\n"
            "  error_frames  --rate (default 100) CAN error frames/s (protocol violation, bit error)\n"
            "  bus_off       a CAN_ERR_BUSOFF error frame, then `ip link set NAME down` for --duration\n"
            "                WALL seconds, then up and a CAN_ERR_RESTARTED error frame (needs root)\n"
            "\n"
            "Options: --at S (default 10), --duration S (default 10), --period S (controller period,\n"
            "default 0.01), --rate HZ, --id ID, --value CM, --seed N, --help.\n"
            "Prints one line when the fault starts and a summary at the end. Exit status: 0 done (window\n"
            "passed or SIGINT/SIGTERM), 1 bus failure, 2 bad usage or an interface that cannot be opened.\n",
            BUS_INJECT_FLOOD_RATE_HZ, BUS_INJECT_FLOOD_ID);
}

/* `ip link set dev IFACE up|down`; false (message printed) when it cannot be run or fails. */
static bool inject_link(const char *iface, const char *state)
{
    const pid_t pid = fork();
    if (pid < 0) {
        fprintf(stderr, "tank-bus inject: fork failed: %s\n", strerror(errno));
        return false;
    }
    if (pid == 0) {
        execlp("ip", "ip", "link", "set", "dev", iface, state, (char *)NULL);
        _exit(127);
    }
    int status = 0;
    while (waitpid(pid, &status, 0) < 0) {
        if (errno != EINTR) {
            fprintf(stderr, "tank-bus inject: waitpid failed: %s\n", strerror(errno));
            return false;
        }
    }
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        fprintf(stderr, "tank-bus inject: 'ip link set dev %s %s' failed (status %d; root needed)\n", iface,
                state, WIFEXITED(status) ? WEXITSTATUS(status) : -1);
        return false;
    }
    return true;
}

/* Sleeps wall seconds (a signal ends it early). */
static void inject_sleep(double seconds)
{
    struct timespec left = {.tv_sec = (time_t)seconds, .tv_nsec = (long)((seconds - floor(seconds)) * 1e9)};
    while (!stop_requested && nanosleep(&left, &left) != 0 && errno == EINTR) {
    }
}

static int inject_parse(int argc, char **argv, const char **iface, bus_inject_config_t *cfg)
{
    static const struct option opts[] = {
        {"iface", required_argument, NULL, 'i'},
        {"fault", required_argument, NULL, 'f'},
        {"at", required_argument, NULL, 'a'},
        {"duration", required_argument, NULL, 'd'},
        {"period", required_argument, NULL, 'p'},
        {"rate", required_argument, NULL, 'r'},
        {"id", required_argument, NULL, 'I'},
        {"value", required_argument, NULL, 'v'},
        {"seed", required_argument, NULL, 's'},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0},
    };
    /* The fault first: its defaults come before the other options. */
    const char *kind_name = NULL;
    for (int i = 1; i + 1 < argc; ++i) {
        if (strcmp(argv[i], "--fault") == 0) {
            kind_name = argv[i + 1];
        }
    }
    bus_inject_kind_t kind = BUS_INJECT_FLOOD;
    if (kind_name != NULL && !bus_inject_kind_from_name(kind_name, &kind)) {
        fprintf(stderr, "tank-bus inject: --fault '%s': %s\n", kind_name,
                bus_inject_strerror(BUS_INJECT_ERR_KIND));
        return EXIT_USAGE;
    }
    bus_inject_default_config(kind, cfg);
    *iface = NULL;
    optind = 1;
    int c;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        double v = 0.0;
        unsigned long u = 0;
        bool ok = true;
        switch (c) {
        case 'i':
            *iface = optarg;
            break;
        case 'f':
            break;
        case 'a':
            ok = parse_number(optarg, &cfg->at_s);
            break;
        case 'd':
            ok = parse_number(optarg, &cfg->duration_s);
            break;
        case 'p':
            ok = parse_number(optarg, &cfg->period_s);
            break;
        case 'r':
            ok = parse_number(optarg, &cfg->rate_hz);
            break;
        case 'I':
            ok = parse_uint(optarg, CAN_SFF_MASK, &u);
            cfg->flood_id = (canid_t)u;
            break;
        case 'v':
            ok = parse_number(optarg, &v);
            cfg->value_cm = v;
            break;
        case 's':
            ok = parse_uint(optarg, 0xFFFFFFFFul, &u);
            cfg->seed = u;
            break;
        case 'h':
            usage_inject(stdout);
            return 0;
        default:
            usage_inject(stderr);
            return EXIT_USAGE;
        }
        if (!ok) {
            fprintf(stderr, "tank-bus inject: '%s' is not a valid value for that option (--help)\n", optarg);
            return EXIT_USAGE;
        }
    }
    if (*iface == NULL || kind_name == NULL || optind < argc) {
        fprintf(stderr, "tank-bus inject: need --iface NAME and --fault KIND (and no other arguments)\n");
        usage_inject(stderr);
        return EXIT_USAGE;
    }
    return -1;
}

static int cmd_inject(int argc, char **argv)
{
    const char *iface = NULL;
    bus_inject_config_t cfg;
    const int parsed = inject_parse(argc, argv, &iface, &cfg);
    if (parsed >= 0) {
        return parsed;
    }
    static bus_inject_t inj;
    const bus_inject_status_t ist = bus_inject_init(&inj, &cfg);
    if (ist != BUS_INJECT_OK) {
        fprintf(stderr, "tank-bus inject: %s\n", bus_inject_strerror(ist));
        return EXIT_USAGE;
    }
    can_bus_t bus;
    tank_error_t err;
    const canid_t rx[] = {TANK_RIG_SYNC_FRAME_ID, TANK_RIG_LEVEL2_FRAME_ID};
    if (can_bus_open(&bus, iface, rx, sizeof rx / sizeof rx[0], &err) != CAN_BUS_OK) {
        fprintf(stderr, "tank-bus inject: %s\n", err.message);
        return EXIT_USAGE;
    }
    install_signals();
    fprintf(stderr, "tank-bus inject: %s on %s from t = %.3f s for %.3f s (controller period %.4g s)\n",
            bus_inject_kind_name(cfg.kind), iface, cfg.at_s, cfg.duration_s, cfg.period_s);
    static struct can_frame out[BUS_INJECT_MAX_OUT];
    uint64_t sent = 0, dropped = 0;
    bool announced = false;
    int rc = 0;
    while (!stop_requested && !bus_inject_finished(&inj)) {
        struct can_frame in;
        const can_bus_status_t rs = can_bus_recv(&bus, &in, NULL, RECV_SLICE_MS, &err);
        if (rs == CAN_BUS_TIMEOUT || rs == CAN_BUS_EVENT) {
            continue;
        }
        if (rs != CAN_BUS_OK) {
            fprintf(stderr, "tank-bus inject: receiving on %s failed: %s\n", iface, err.message);
            rc = EXIT_RUNTIME;
            break;
        }
        bus_inject_link_t link;
        const size_t n = bus_inject_on_frame(&inj, &in, out, BUS_INJECT_MAX_OUT, &link);
        if (n > 0 && !announced) {
            announced = true;
            fprintf(stderr, "tank-bus inject: first injected frame at controller time %.3f s\n",
                    bus_inject_time_s(&inj));
        }
        for (size_t i = 0; i < n; ++i) {
            const can_bus_status_t ss = can_bus_send(&bus, &out[i], &err);
            if (ss == CAN_BUS_OK) {
                ++sent;
            } else if (ss == CAN_BUS_DROPPED) {
                ++dropped;
            } else {
                fprintf(stderr, "tank-bus inject: sending on %s failed: %s\n", iface, err.message);
                rc = EXIT_RUNTIME;
                break;
            }
        }
        if (rc == 0 && link == BUS_INJECT_LINK_DOWN) {
            fprintf(stderr, "tank-bus inject: %s down for %.3f s of wall clock\n", iface, cfg.duration_s);
            if (!inject_link(iface, "down")) {
                rc = EXIT_RUNTIME;
                break;
            }
            inject_sleep(cfg.duration_s);
            if (!inject_link(iface, "up")) {
                rc = EXIT_RUNTIME;
                break;
            }
            /* The old socket saw the interface go down; a fresh one announces the restart. */
            can_bus_close(&bus);
            if (can_bus_open(&bus, iface, rx, sizeof rx / sizeof rx[0], &err) != CAN_BUS_OK) {
                fprintf(stderr, "tank-bus inject: %s\n", err.message);
                return EXIT_RUNTIME;
            }
            struct can_frame restarted;
            bus_inject_restarted_frame(&restarted);
            if (can_bus_send(&bus, &restarted, &err) == CAN_BUS_OK) {
                ++sent;
            }
            fprintf(stderr, "tank-bus inject: %s up again\n", iface);
        }
        if (rc != 0) {
            break;
        }
    }
    can_bus_close(&bus);
    fprintf(stderr, "tank-bus inject: %s: %llu frames sent, %llu dropped, ended at controller time %.3f s\n",
            bus_inject_kind_name(cfg.kind), (unsigned long long)sent, (unsigned long long)dropped,
            bus_inject_time_s(&inj));
    return rc;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        usage(stderr);
        return EXIT_USAGE;
    }
    const char *cmd = argv[1];
    if (strcmp(cmd, "--help") == 0 || strcmp(cmd, "-h") == 0 || strcmp(cmd, "help") == 0) {
        usage(stdout);
        return 0;
    }
    if (strcmp(cmd, "decode") == 0) {
        return cmd_decode(argc - 1, argv + 1);
    }
    for (size_t i = 0; i < sizeof SEND_COMMANDS / sizeof SEND_COMMANDS[0]; ++i) {
        if (strcmp(cmd, SEND_COMMANDS[i].command) == 0) {
            return cmd_send(&SEND_COMMANDS[i], argc - 1, argv + 1);
        }
    }
    if (strcmp(cmd, "encode") == 0) {
        return cmd_encode(argc - 1, argv + 1);
    }
    if (strcmp(cmd, "inject") == 0) {
        return cmd_inject(argc - 1, argv + 1);
    }
    if (strcmp(cmd, "budget") == 0) {
        return cmd_budget(argc - 1, argv + 1);
    }
    if (strcmp(cmd, "frames") == 0) {
        if (argc > 2) {
            const bool help = strcmp(argv[2], "--help") == 0;
            fprintf(
                help ? stdout : stderr,
                "Usage: tank-bus frames\n\nLists the frames of protocol/tank_rig.dbc as compiled into the C "
                "library: ID, name,\nsender, DLC, E2E protection, cycle time in ms (0: sent on events).\n");
            return help ? 0 : EXIT_USAGE;
        }
        return cmd_frames();
    }
    fprintf(stderr, "tank-bus: unknown command '%s'\n", cmd);
    usage(stderr);
    return EXIT_USAGE;
}
