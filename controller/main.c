/*
 * tank-controller: wiring only. Parses the configuration (controller_config, tank_cli), loads the fuzzy
 * system, opens the CAN bus (protocol/can_bus.h) and LCM, and runs one poll loop over the CAN socket, the
 * LCM socket and a timerfd; controller_node decides what each frame, command and period does, and when the
 * next period begins (controller_node.h). Clean shutdown (pump-off) on SIGINT/SIGTERM/SIGHUP.
 *
 * LCM is telemetry and an optional command source: when it fails the control loop goes on (rate-limited
 * warnings, a reconnect at most once a second), it never ends the process.
 *
 * Exit status (contracts.md section 4): 0 after SIGINT/SIGTERM/SIGHUP or --duration; 1 on a runtime fault
 * that stops the process (the CAN interface went away); 2 on bad usage or configuration, including a CAN
 * interface that cannot be opened (missing, down, not CAN, no AF_CAN) and lockstep/scaled time on an
 * interface that is not a virtual CAN bus: nothing starts.
 */
#include <errno.h>
#include <getopt.h>
#include <lcm/lcm.h>
#include <math.h>
#include <poll.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

#include "can_bus.h"
#include "controller_config.h"
#include "controller_node.h"
#include "fis.h"
#include "fuzzy_eval.h"
#include "tank_channels.h"
#include "tank_cli.h"
#include "tank_clock.h"
#include "tank_config.h"
#include "tank_config_events.h"
#include "tank_config_print.h"
#include "tank_netif.h"

#ifndef TANK_SOURCE_DIR
#define TANK_SOURCE_DIR "."
#endif

#define PROG "tank-controller"
#define MAX_EVENTS 4096
/* LCM channels (docs/contracts.md). */
#define LCM_BUF_SIZE 8192
/* Frames read per system call (a lockstep period brings about 4). */
#define RX_BATCH 16u

typedef struct {
    can_bus_t bus;
    bool send_failed; /* reported once */
    bool bus_down;    /* the interface is down (ENETDOWN, e.g. bus-off handling): ridden through, reported */
    lcm_t *lcm;       /* NULL while LCM is down (after a receive failure, until a reconnect works) */
    const char *lcm_url;
    controller_node_t *node;
    /* time.mode = lockstep: frame times are the period's (controller_node.h), so io_recv does not read the
     * realtime clock for each frame's age (a system call per frame; slow in the User-Mode Linux sandbox). */
    bool lockstep;
    /* Frames read by one can_bus_recv_batch and not yet handed to the node (rx_next .. rx_count - 1): the
     * queue is read in one system call instead of one per frame and one more to find it empty. */
    can_bus_rx_t rx[RX_BATCH];
    size_t rx_count;
    size_t rx_next;
    bool rx_emptied; /* this drain's batch was not full: the queue was empty then, the drain ends there */
    /* Encoded into our own buffer: the generated _publish() would malloc on every call. */
    unsigned char lcm_buf[LCM_BUF_SIZE];
} app_t;

static void usage(FILE *out)
{
    fprintf(
        out,
        "Usage: " PROG " [run] [OPTIONS]\n"
        "       " PROG
        " fuzzy-eval --fis FILE [--resolution N] [--exact] [--digits N] (evaluate a .fis on stdin)\n"
        "\n"
        "PLC-side level controller of the coupled-tank rig: PID or fuzzy PID on H2 over CAN, with a "
        "supervisor\n"
        "(INIT -> WAIT_FOR_NODES -> RUN -> SAFE), watchdogs and interlocks (docs/controller.md).\n"
        "\n"
        "Options (applied in this order: defaults, --config FILE, then the others in command-line order):\n"
        "  --config FILE        INI configuration (keys: --help-config, docs/config-controller.md)\n"
        "  --set SECTION.KEY=V  override one key (repeatable), e.g. --set pid.kp=60\n"
        "  --iface NAME         CAN interface (can.iface, default vcan0)\n"
        "  --lcm-url URL        LCM URL (lcm.url, default LCM's udpm://239.255.76.67:7667?ttl=0)\n"
        "  --time MODE          realtime | scaled | lockstep (time.mode)\n"
        "  --scale K            scaled mode: K times faster than real time (time.scale)\n"
        "  --period S           control period in s (time.period, default 0.01)\n"
        "  --duration S         stop after S s of controller time; 0 = until a signal (time.duration)\n"
        "  --events FILE        timed run-time changes: lines 'T_S KEY VALUE' (setpoint.h2,\n"
        "                       control.algorithm, supervisor.reset)\n"
        "  --algorithm A        pid | fuzzy | scheduled_pid (control.algorithm)\n"
        "  --fis FILE           fuzzy system of the fuzzy PID (fuzzy.fis)\n"
        "  --setpoint CM        H2 setpoint in cm (setpoint.h2)\n"
        "  --rt                 SCHED_FIFO priority 50 and mlockall (a warning, not a failure, without the\n"
        "                       privilege)\n"
        "  --print-config       print the effective configuration as INI and exit\n"
        "  --help-config[=json] print the documented key table (Markdown, or JSON for tools) and exit\n"
        "  --help               this text\n"
        "\n"
        "LCM: publishes " TANK_CHANNEL_CONTROLLER_STATUS " every period and " TANK_CHANNEL_BUS_STATS
        " about every second; listens on " TANK_CHANNEL_CONTROLLER_CMD "\n"
        "(SET_SETPOINT, RESET, SET_ALGORITHM).\n"
        "CAN: takes SETPOINT_CMD and CTRL_CMD (RESET, SET_ALGORITHM) from the HMI node; from the\n"
        "command line: tank-bus send-setpoint CM | send-reset | send-algorithm pid|fuzzy|scheduled_pid "
        "--iface NAME.\n"
        "SAFE is left only by such a reset (CAN, LCM or an events file), never by itself. LCM and "
        "events-file\n"
        "commands are refused unless remote.lcm_commands / remote.events_commands allow them (default auto: "
        "on\n"
        "only on a virtual CAN interface, vcan/vxcan). On a real interface --time lockstep|scaled is "
        "refused\n"
        "unless time.allow_simulated_on_real_bus = true. A failing LCM never stops the control loop.\n"
        "Exit status: 0 after SIGINT/SIGTERM/SIGHUP or --duration, 1 runtime fault (bus gone), 2 bad usage,\n"
        "configuration, events or .fis file, a CAN interface that cannot be opened, or simulated time on a\n"
        "real bus.\n");
}

/* ---- the node's bus, telemetry and log: can_bus and LCM ---- */

/* A CAN interface that goes down (bus-off recovery, `ip link set down`) is not a reason to stop controlling:
 * frames are dropped (counted, TX_ERROR), the watchdogs see the silence and go SAFE, and the pump-off goes
 * out as soon as the interface is up again. The drive's own command watchdog stops the pump meanwhile. */
static void io_bus_down(app_t *app)
{
    if (!app->bus_down) {
        fprintf(stderr, PROG ": %s is down (ENETDOWN): frames are dropped until it is up again\n",
                app->bus.ifname);
    }
    app->bus_down = true;
}

static controller_node_bus_result_t io_send(void *user, const struct can_frame *frame, unsigned max_waits,
                                            unsigned *waits)
{
    app_t *app = user;
    tank_error_t err;
    const can_bus_status_t bs = can_bus_send_wait(&app->bus, frame, max_waits, waits, &err);
    if (bs == CAN_BUS_OK) {
        if (app->bus_down) {
            app->bus_down = false;
            fprintf(stderr, PROG ": %s is up again: frames go out\n", app->bus.ifname);
        }
        return CONTROLLER_NODE_BUS_SENT;
    }
    if (bs == CAN_BUS_DROPPED) {
        return CONTROLLER_NODE_BUS_DROPPED;
    }
    if (err.sys_errno == ENETDOWN) {
        io_bus_down(app);
        return CONTROLLER_NODE_BUS_DROPPED;
    }
    if (!app->send_failed) {
        fprintf(stderr, PROG ": CAN send on %s failed: %s (%s)\n", app->bus.ifname, can_bus_strerror(bs),
                strerror(err.sys_errno));
    }
    app->send_failed = true;
    return CONTROLLER_NODE_BUS_FAILED;
}

static void io_counters(void *user, can_bus_stats_t *out)
{
    *out = *can_bus_stats(&((app_t *)user)->bus);
}

/* While LCM is down nothing is published (the outage was reported once by the node). */
static void io_publish(app_t *app, const char *channel, int n)
{
    if (app->lcm == NULL) {
        return;
    }
    if (n <= 0) {
        char what[96];
        (void)snprintf(what, sizeof what, "encoding on %s failed (fixed buffer)", channel);
        controller_node_lcm_failed(app->node, what);
    } else if (lcm_publish(app->lcm, channel, app->lcm_buf, (unsigned)n) != 0) {
        char what[96];
        (void)snprintf(what, sizeof what, "publish on %s failed", channel);
        controller_node_lcm_failed(app->node, what);
    }
}

static void io_status(void *user, const tankhil_controller_status_t *msg)
{
    app_t *app = user;
    io_publish(app, TANK_CHANNEL_CONTROLLER_STATUS,
               tankhil_controller_status_t_encode(app->lcm_buf, 0, LCM_BUF_SIZE, msg));
}

static void io_bus_stats(void *user, const tankhil_bus_stats_t *msg)
{
    app_t *app = user;
    io_publish(app, TANK_CHANNEL_BUS_STATS, tankhil_bus_stats_t_encode(app->lcm_buf, 0, LCM_BUF_SIZE, msg));
}

static void io_log(void *user, const char *line)
{
    (void)user;
    fprintf(stderr, PROG ": %s\n", line);
}

static void on_command(const lcm_recv_buf_t *rbuf, const char *channel,
                       const tankhil_controller_command_t *msg, void *user)
{
    (void)rbuf;
    (void)channel;
    controller_node_lcm_command(((app_t *)user)->node, msg);
}

/* Creates LCM and subscribes to the command channel; false (nothing left open) if either fails. */
static bool lcm_connect(app_t *app)
{
    app->lcm = lcm_create(app->lcm_url[0] != '\0' ? app->lcm_url : NULL);
    if (app->lcm == NULL) {
        return false;
    }
    if (tankhil_controller_command_t_subscribe(app->lcm, TANK_CHANNEL_CONTROLLER_CMD, on_command, app) ==
        NULL) {
        lcm_destroy(app->lcm);
        app->lcm = NULL;
        return false;
    }
    return true;
}

/* LCM stopped receiving: drop it (its socket may stay readable and spin the loop) and go on without it. */
static void lcm_lost(app_t *app)
{
    controller_node_lcm_failed(app->node, "receive failed");
    lcm_destroy(app->lcm);
    app->lcm = NULL;
}

/* While LCM is down: a reconnect at most once a second (the node paces it). */
static void lcm_maybe_reconnect(app_t *app)
{
    if (app->lcm != NULL || !controller_node_lcm_retry_due(app->node)) {
        return;
    }
    if (lcm_connect(app)) {
        controller_node_lcm_restored(app->node);
    } else {
        controller_node_lcm_failed(app->node, "reconnect failed");
    }
}

/* ---- the poll loop ---- */

/* Frames read and not yet handed to the node (they count as queued: the loop polls without waiting). */
static bool io_buffered(const app_t *app)
{
    return app->rx_next < app->rx_count;
}

static controller_node_rx_result_t io_recv(void *user, struct can_frame *frame, uint64_t *age_us)
{
    app_t *app = user;
    tank_error_t err;
    can_bus_status_t st;
    if (!io_buffered(app)) {
        if (app->rx_emptied) {
            /* This drain's batch found the queue empty: it is done; a frame that came since wakes the next
             * poll at once. */
            return CONTROLLER_NODE_RX_EMPTY;
        }
        size_t n = 0;
        st = can_bus_recv_batch(&app->bus, app->rx, RX_BATCH, &n, &err);
        app->rx_count = n;
        app->rx_next = 0;
        app->rx_emptied = st == CAN_BUS_OK && n < RX_BATCH;
        if (st == CAN_BUS_TIMEOUT) {
            return CONTROLLER_NODE_RX_EMPTY;
        }
    } else {
        st = CAN_BUS_OK;
    }
    if (st == CAN_BUS_OK) {
        const can_bus_rx_t *rx = &app->rx[app->rx_next++];
        *frame = rx->frame;
        st = rx->status;
        if (st == CAN_BUS_OK) {
            *age_us = app->lockstep ? 0u : can_bus_age_us(rx->kernel_ts_us);
            return CONTROLLER_NODE_RX_FRAME;
        }
        if (st == CAN_BUS_ERR_IO) {
            fprintf(stderr, PROG ": CAN receive on %s failed: a read of another size than a CAN frame\n",
                    app->bus.ifname);
            return CONTROLLER_NODE_RX_FAILED;
        }
    }
    if (st == CAN_BUS_EVENT) {
        can_bus_event_t ev;
        if (can_bus_event_from_frame(frame, &ev)) {
            controller_node_on_bus_error(app->node, &ev); /* BUS_ERROR warning and a log line */
        }
        return CONTROLLER_NODE_RX_OTHER;
    }
    if (err.sys_errno == ENETDOWN) { /* the socket's notice that the interface went down: nothing to read */
        io_bus_down(app);
        return CONTROLLER_NODE_RX_EMPTY;
    }
    fprintf(stderr, PROG ": CAN receive on %s failed: %s (%s)\n", app->bus.ifname, can_bus_strerror(st),
            strerror(err.sys_errno));
    return CONTROLLER_NODE_RX_FAILED;
}

/* Polls CAN (unless skip_bus: the node's receive budget for this period is spent) and LCM (if up) for at most
 * timeout_ms (-1: forever), plus the timer fd if >= 0, and hands what came to the node. Returns false when
 * the bus or the timer failed; an LCM failure only drops LCM. */
static bool poll_once(app_t *app, int timer_fd, int timeout_ms, bool skip_bus)
{
    lcm_maybe_reconnect(app);
    /* A negative fd is ignored by poll: the bus skipped, LCM down, or no timer. */
    struct pollfd fds[3] = {
        {.fd = skip_bus ? -1 : can_bus_fd(&app->bus), .events = POLLIN},
        {.fd = timer_fd, .events = POLLIN},
        {.fd = app->lcm != NULL ? lcm_get_fileno(app->lcm) : -1, .events = POLLIN},
    };
    /* While LCM is down, wake at least once a second to retry it. */
    const int wait_ms = app->lcm == NULL && (timeout_ms < 0 || timeout_ms > 1000) ? 1000 : timeout_ms;
    /* Frames already read wait for the node: poll only for what else is ready, without waiting. */
    const bool buffered = !skip_bus && io_buffered(app);
    const int n = poll(fds, 3, buffered ? 0 : wait_ms);
    controller_node_woke(app->node);
    app->rx_emptied = false; /* each drain below reads the queue at least once */
    if (n < 0) {
        if (errno == EINTR) {
            return true;
        }
        fprintf(stderr, PROG ": poll failed: %s\n", strerror(errno));
        return false;
    }
    if ((fds[0].revents & (POLLERR | POLLHUP | POLLNVAL)) != 0 && (fds[0].revents & POLLIN) == 0) {
        /* A pending socket error: reading it tells a bus that went down (ridden through, io_recv) from one
         * that is gone (the run ends). */
        if ((fds[0].revents & POLLNVAL) != 0 || controller_node_drain(app->node) != CONTROLLER_NODE_OK) {
            fprintf(stderr, PROG ": CAN socket on %s failed (interface gone?)\n", app->bus.ifname);
            return false;
        }
    }
    if (((fds[0].revents & POLLIN) != 0 || buffered) &&
        controller_node_drain(app->node) != CONTROLLER_NODE_OK) {
        return false;
    }
    if (app->lcm != NULL && (fds[2].revents & (POLLIN | POLLERR | POLLHUP | POLLNVAL)) != 0 &&
        lcm_handle_timeout(app->lcm, 0) < 0) {
        lcm_lost(app);
    }
    if (timer_fd >= 0 && (fds[1].revents & POLLIN) != 0) {
        uint64_t expirations = 0;
        tank_error_t err;
        if (tank_clock_timerfd_ack(timer_fd, &expirations, &err) != TANK_CLOCK_OK) {
            fprintf(stderr, PROG ": reading the period timer failed: %s\n", strerror(err.sys_errno));
            return false;
        }
    }
    return true;
}

/* inject.stall: the whole process stops for stall_s of wall clock, as SIGSTOP/SIGCONT would stop it, but
 * at an exact controller time. A stop signal ends the stall early. */
static void stall(double stall_s)
{
    struct timespec left = {.tv_sec = (time_t)stall_s, .tv_nsec = (long)((stall_s - floor(stall_s)) * 1e9)};
    while (!tank_cli_stop_requested() && nanosleep(&left, &left) != 0 && errno == EINTR) {
    }
}

static int run(app_t *app, bool lockstep)
{
    int timer_fd = -1;
    controller_node_start(app->node);
    tank_error_t clock_err;
    if (!lockstep && tank_clock_timerfd_open(&timer_fd, &clock_err) != TANK_CLOCK_OK) {
        fprintf(stderr, PROG ": %s\n", clock_err.message);
        return 1;
    }
    int rc = 0;
    bool ready = true;
    while (!tank_cli_stop_requested() && ready && !controller_node_done(app->node)) {
        if (controller_node_period(app->node) != CONTROLLER_NODE_OK) {
            rc = 1;
            break;
        }
        const double stall_s = controller_node_take_stall(app->node);
        if (stall_s > 0.0) {
            stall(stall_s);
        }
        ready = false;
        while (!tank_cli_stop_requested() && rc == 0) {
            controller_node_wait_t w;
            controller_node_wait(app->node, &w);
            if (w.ready) {
                ready = true;
                break;
            }
            if (w.timer) {
                if (tank_clock_timerfd_arm(timer_fd, w.deadline_us, &clock_err) != TANK_CLOCK_OK) {
                    fprintf(stderr, PROG ": %s\n", clock_err.message);
                    rc = 1;
                    break;
                }
            }
            if (!poll_once(app, w.timer ? timer_fd : -1, w.timer ? -1 : w.timeout_ms, w.skip_bus)) {
                rc = 1;
            }
        }
        if (rc != 0) {
            break;
        }
    }
    if (timer_fd >= 0) {
        (void)close(timer_fd);
    }
    controller_node_shutdown(app->node,
                             tank_cli_stop_requested() ? "signal" : (rc != 0 ? "fault" : "duration reached"));
    return rc;
}

/* ---- start-up ---- */

static void set_rt(void)
{
    struct sched_param sp = {.sched_priority = 50};
    if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0) {
        fprintf(stderr, PROG ": warning: --rt: SCHED_FIFO not granted (%s); running with normal scheduling\n",
                strerror(errno));
    }
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
        fprintf(stderr, PROG ": warning: --rt: mlockall failed (%s); memory may be paged\n", strerror(errno));
    }
}

/* Everything after the command line: events, .fis, node, bus, LCM, then the loop. Memory is the caller's
 * (freed there on every path); the bus and LCM are closed here. */
static int start(const controller_config_t *cfg, const char *events_path, bool rt, app_t *app,
                 controller_node_t *node, fuzzy_config_t *fis, tank_config_event_t *event_storage)
{
    const tank_config_schema_t *schema = controller_config_schema();
    tank_error_t err;
    char err_text[TANK_ERROR_MESSAGE_MAX + TANK_ERROR_FILE_MAX + 16];
    /* Before the bus opens: a signal always finds the pump-off path. */
    if (tank_cli_catch_stop_signals(&err) != TANK_CLI_OK) {
        fprintf(stderr, PROG ": %s\n", tank_error_format(&err, err_text, sizeof err_text));
        return 1;
    }
    tank_config_events_t events;
    tank_config_events_init(&events, event_storage, MAX_EVENTS);
    if (events_path != NULL &&
        tank_config_events_load_file(&events, schema, events_path, &err) != TANK_CONFIG_OK) {
        fprintf(stderr, PROG ": %s\n", tank_error_format(&err, err_text, sizeof err_text));
        return 2;
    }
    if (controller_config_load_fis(cfg, TANK_SOURCE_DIR, fis, &err) != FIS_OK) {
        fprintf(stderr, PROG ": %s\n", err.message);
        return 2;
    }
    /* A virtual CAN bus (vcan/vxcan) is a bench: simulated time and remote commands are allowed there
     * (controller_config_check_bus, remote.* = auto). A missing interface is left to can_bus_open to report;
     * an interface whose kind cannot be read counts as real. */
    char kind[TANK_NETIF_KIND_MAX];
    tank_error_t if_err;
    const tank_netif_status_t ist = tank_netif_kind(cfg->can.iface, kind, sizeof kind, &if_err);
    if (ist == TANK_NETIF_ERR_SYS) {
        fprintf(stderr, PROG ": warning: %s; treating can.iface = %s as a real CAN interface\n",
                if_err.message, cfg->can.iface);
    }
    const bool virtual_bus =
        ist == TANK_NETIF_OK ? tank_netif_kind_is_virtual_can(kind) : ist == TANK_NETIF_ERR_NO_SUCH;
    const controller_node_config_t node_cfg = {
        .config = cfg,
        .fis = fis,
        .bus = {.send = io_send, .recv = io_recv, .counters = io_counters, .user = app},
        .telemetry = {.status = io_status, .bus_stats = io_bus_stats, .log = io_log, .user = app},
        .clock = tank_clock_monotonic(),
        .events = &events,
        .iface = cfg->can.iface,
        .virtual_bus = virtual_bus,
    };
    tank_error_t node_err;
    if (controller_node_init(node, &node_cfg, &node_err) != CONTROLLER_NODE_OK) {
        fprintf(stderr, PROG ": %s\n", node_err.message);
        return 2;
    }
    app->node = node;
    app->lockstep = cfg->time.mode == CONTROLLER_TIME_LOCKSTEP;
    /* The socket's filter passes exactly the streams the node receives. */
    canid_t rx_ids[CONTROLLER_NODE_RX_IDS_MAX];
    const size_t n_rx = controller_node_rx_ids_for(cfg, rx_ids, CONTROLLER_NODE_RX_IDS_MAX);
    tank_error_t bus_err;
    if (can_bus_open(&app->bus, cfg->can.iface, rx_ids, n_rx, &bus_err) != CAN_BUS_OK) {
        fprintf(stderr, PROG ": %s\n", bus_err.message);
        return 2;
    }
    app->lcm_url = cfg->lcm.url;
    /* A URL LCM refuses is a configuration error; a network that fails later is only an outage. */
    if (!lcm_connect(app)) {
        fprintf(stderr, PROG ": cannot create LCM with lcm.url = '%s' (bad URL or no network)\n",
                cfg->lcm.url);
        can_bus_close(&app->bus);
        return 2;
    }
    if (events.count > 0 && !node->events_commands) {
        fprintf(stderr,
                PROG
                ": warning: remote.events_commands = %s on can.iface = %s: the %zu lines of the events file "
                "will be refused\n",
                controller_config_remote_name(cfg->remote.events_commands), cfg->can.iface, events.count);
    }
    if (rt) {
        set_rt();
    }
    static const char *const mode_names[] = {"realtime", "scaled", "lockstep"};
    char alg_name[32];
    fprintf(stderr, PROG ": %s on %s, period %.4g s, algorithm %s, setpoint %.4g cm, %zu events\n",
            mode_names[cfg->time.mode], cfg->can.iface, cfg->time.period_s,
            tank_config_format_value(tank_config_find(schema, "control", "algorithm"), cfg, alg_name,
                                     sizeof alg_name),
            cfg->setpoint.h2_cm, events.count);
    const int rc = run(app, cfg->time.mode == CONTROLLER_TIME_LOCKSTEP);
    /* lcm_destroy also removes the subscription. */
    if (app->lcm != NULL) {
        lcm_destroy(app->lcm);
    }
    can_bus_close(&app->bus);
    return rc;
}

enum {
    OPT_CONFIG = 256,
    OPT_SET,
    OPT_IFACE,
    OPT_LCM,
    OPT_TIME,
    OPT_SCALE,
    OPT_PERIOD,
    OPT_DURATION,
    OPT_EVENTS,
    OPT_ALGORITHM,
    OPT_FIS,
    OPT_SETPOINT,
    OPT_RT,
    OPT_HELP_CONFIG,
    OPT_PRINT_CONFIG
};

static const struct option options[] = {
    {"config", required_argument, NULL, OPT_CONFIG},
    {"set", required_argument, NULL, OPT_SET},
    {"iface", required_argument, NULL, OPT_IFACE},
    {"lcm-url", required_argument, NULL, OPT_LCM},
    {"time", required_argument, NULL, OPT_TIME},
    {"scale", required_argument, NULL, OPT_SCALE},
    {"period", required_argument, NULL, OPT_PERIOD},
    {"duration", required_argument, NULL, OPT_DURATION},
    {"events", required_argument, NULL, OPT_EVENTS},
    {"algorithm", required_argument, NULL, OPT_ALGORITHM},
    {"fis", required_argument, NULL, OPT_FIS},
    {"setpoint", required_argument, NULL, OPT_SETPOINT},
    {"rt", no_argument, NULL, OPT_RT},
    {"help-config", optional_argument, NULL, OPT_HELP_CONFIG},
    {"print-config", no_argument, NULL, OPT_PRINT_CONFIG},
    {"help", no_argument, NULL, 'h'},
    {NULL, 0, NULL, 0},
};

/* Options that are shortcuts for one key. */
static const tank_cli_shortcut_t shortcuts[] = {
    {OPT_IFACE, "--iface", "can", "iface"},
    {OPT_LCM, "--lcm-url", "lcm", "url"},
    {OPT_TIME, "--time", "time", "mode"},
    {OPT_SCALE, "--scale", "time", "scale"},
    {OPT_PERIOD, "--period", "time", "period"},
    {OPT_DURATION, "--duration", "time", "duration"},
    {OPT_ALGORITHM, "--algorithm", "control", "algorithm"},
    {OPT_FIS, "--fis", "fuzzy", "fis"},
    {OPT_SETPOINT, "--setpoint", "setpoint", "h2"},
};

int main(int argc, char **argv)
{
    if (argc > 1 && strcmp(argv[1], "fuzzy-eval") == 0) {
        return fuzzy_eval_main(argc - 1, argv + 1, stdin, stdout, stderr);
    }
    if (argc > 1 && strcmp(argv[1], "run") == 0) {
        argv[1] = argv[0];
        argv++;
        argc--;
    }
    static tank_cli_t cli;
    tank_cli_init(&cli);
    const char *events_path = NULL;
    bool rt = false;
    bool print_config = false;
    const tank_config_schema_t *schema = controller_config_schema();
    tank_error_t err;
    char err_text[TANK_ERROR_MESSAGE_MAX + TANK_ERROR_FILE_MAX + 16];
    int opt;
    while ((opt = getopt_long(argc, argv, "h", options, NULL)) != -1) {
        tank_cli_status_t added = TANK_CLI_OK;
        switch (opt) {
        case OPT_CONFIG:
            cli.config_path = optarg;
            break;
        case OPT_EVENTS:
            events_path = optarg;
            break;
        case OPT_RT:
            rt = true;
            break;
        case OPT_HELP_CONFIG:
            return tank_config_print_help(schema, optarg, stdout);
        case OPT_PRINT_CONFIG:
            print_config = true;
            break;
        case 'h':
            usage(stdout);
            return 0;
        case OPT_SET:
            added = tank_cli_add_set(&cli, optarg, &err);
            break;
        default: {
            bool is_shortcut = false;
            added = tank_cli_add_shortcut(&cli, shortcuts, sizeof shortcuts / sizeof shortcuts[0], opt,
                                          optarg, &is_shortcut, &err);
            if (!is_shortcut) {
                fprintf(stderr, "Try '" PROG " --help'.\n");
                return 2;
            }
            break;
        }
        }
        if (added != TANK_CLI_OK) {
            fprintf(stderr, PROG ": %s\n", tank_error_format(&err, err_text, sizeof err_text));
            return 2;
        }
    }
    if (optind < argc) {
        fprintf(stderr, PROG ": unexpected argument '%s'; allowed: 'run', 'fuzzy-eval' or options (--help)\n",
                argv[optind]);
        return 2;
    }

    static controller_config_t cfg;
    if (controller_config_defaults(&cfg, &err) != TANK_CONFIG_OK) {
        fprintf(stderr, PROG ": internal error: %s\n", tank_error_format(&err, err_text, sizeof err_text));
        return 2;
    }
    if (tank_cli_configure(&cli, schema, &cfg, &err) != TANK_CONFIG_OK ||
        controller_config_check(&cfg, &err) != CONTROLLER_CONFIG_OK) {
        fprintf(stderr, PROG ": %s\n", tank_error_format(&err, err_text, sizeof err_text));
        return 2;
    }
    if (cfg.time.mode != CONTROLLER_TIME_SCALED && fabs(cfg.time.scale - 1.0) > 1e-12) {
        fprintf(stderr,
                PROG ": warning: time.scale = %g has no effect unless time.mode = scaled (--time scaled)\n",
                cfg.time.scale);
    }
    if (print_config) {
        return tank_config_print_values(schema, &cfg, stdout) == 0 ? 0 : 1;
    }
    tank_config_event_t *event_storage = calloc(MAX_EVENTS, sizeof *event_storage);
    fuzzy_config_t *fis = calloc(1, sizeof *fis);
    app_t *app = calloc(1, sizeof *app);
    controller_node_t *node = calloc(1, sizeof *node);
    int rc = 1;
    if (event_storage == NULL || fis == NULL || app == NULL || node == NULL) {
        fprintf(stderr, PROG ": out of memory at start-up\n");
    } else {
        rc = start(&cfg, events_path, rt, app, node, fis, event_storage);
    }
    free(node);
    free(app);
    free(fis);
    free(event_storage);
    return rc;
}
