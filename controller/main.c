/*
 * tank-controller: wiring only. Parses the configuration (controller_config + tank_config), loads the fuzzy
 * system, opens the CAN bus (protocol/can_bus.h) and LCM, and runs one poll loop over the CAN socket, the
 * LCM socket and a timerfd that paces the periods. The control logic is in controller.c / supervisor.c.
 *
 * Exit status (contracts.md section 4): 0 after SIGINT/SIGTERM or --duration; 1 on a runtime fault that
 * stops the process (the CAN interface went away, LCM failed); 2 on bad usage or configuration, including
 * a CAN interface that cannot be opened (missing, down, not CAN, no AF_CAN): nothing starts.
 */
#include <errno.h>
#include <getopt.h>
#include <lcm/lcm.h>
#include <math.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <unistd.h>

#include "can_bus.h"
#include "controller.h"
#include "controller_config.h"
#include "fis.h"
#include "fuzzy_eval.h"
#include "rig.h"
#include "rig_telemetry.h"
#include "tank_clock.h"
#include "tank_config.h"
#include "tank_config_events.h"
#include "tank_config_print.h"
#include "tankhil_controller_command_t.h"
#include "tankhil_controller_status_t.h"

#ifndef TANK_SOURCE_DIR
#define TANK_SOURCE_DIR "."
#endif

#define PROG "tank-controller"
#define MAX_OVERRIDES 128
#define MAX_EVENTS 4096
#define STATUS_CHANNEL "TANK_CONTROLLER_STATUS"
#define COMMAND_CHANNEL "TANK_CONTROLLER_CMD"
#define BUS_STATS_CHANNEL "TANK_BUS_STATS"
#define BUS_STATS_PERIOD_US 1000000u
#define LCM_BUF_SIZE 8192
/* Silence after which a frame of an on-demand stream (SETPOINT_CMD, CTRL_CMD, EMCY) starts a new E2E
 * sequence, in controller time (docs/protocol.md). */
#define EVENT_STREAM_GAP_US 500000u

/* The level and pump status bits of rig.h and supervisor.h are the same DBC bits. */
_Static_assert(RIG_LEVEL_UNDER_RANGE == SUPERVISOR_LEVEL_UNDER_RANGE &&
                   RIG_LEVEL_OVER_RANGE == SUPERVISOR_LEVEL_OVER_RANGE &&
                   RIG_LEVEL_SENSOR_FAULT == SUPERVISOR_LEVEL_SENSOR_FAULT &&
                   RIG_LEVEL_NOT_READY == SUPERVISOR_LEVEL_NOT_READY,
               "level status bits");
/* The supervisor's EMCY codes, NMT state and states are the DBC's value tables (it does not depend on the
 * protocol library, so the link is checked here, where both meet). */
_Static_assert(RIG_EMCY_NO_ERROR == SUPERVISOR_EMCY_NO_ERROR && RIG_EMCY_GENERIC == SUPERVISOR_EMCY_GENERIC &&
                   RIG_EMCY_HARDWARE == SUPERVISOR_EMCY_HARDWARE &&
                   RIG_EMCY_SOFTWARE == SUPERVISOR_EMCY_SOFTWARE &&
                   RIG_EMCY_SENSOR == SUPERVISOR_EMCY_SENSOR &&
                   RIG_EMCY_HEARTBEAT_TIMEOUT == SUPERVISOR_EMCY_HEARTBEAT_TIMEOUT &&
                   RIG_EMCY_E2E_FAILURE == SUPERVISOR_EMCY_E2E_FAILURE &&
                   RIG_EMCY_LEVEL_HIGH_HIGH == SUPERVISOR_EMCY_LEVEL_HIGH_HIGH &&
                   RIG_SEVERITY_INFO == SUPERVISOR_EMCY_SEVERITY_INFO &&
                   RIG_SEVERITY_CRITICAL == SUPERVISOR_EMCY_SEVERITY_CRITICAL,
               "EMCY codes and severities");
_Static_assert(RIG_NMT_OPERATIONAL == SUPERVISOR_NMT_OPERATIONAL &&
                   RIG_NMT_OPERATIONAL == CONTROLLER_NMT_OPERATIONAL,
               "NMT OPERATIONAL");
_Static_assert(RIG_CTRL_INIT == (int)SUPERVISOR_INIT &&
                   RIG_CTRL_WAIT_FOR_NODES == (int)SUPERVISOR_WAIT_FOR_NODES &&
                   RIG_CTRL_RUN == (int)SUPERVISOR_RUN && RIG_CTRL_SAFE == (int)SUPERVISOR_SAFE,
               "CTRL_STATUS.State is supervisor_state_t");
_Static_assert(RIG_ALGO_PID == (int)CONTROLLER_ALGORITHM_PID &&
                   RIG_ALGO_FUZZY_PID == (int)CONTROLLER_ALGORITHM_FUZZY,
               "CTRL_CMD.Algorithm and CTRL_STATUS.Algorithm are controller_algorithm_t values");
_Static_assert(RIG_PUMP_FAULT_WATCHDOG == SUPERVISOR_PUMP_FAULT_WATCHDOG &&
                   RIG_PUMP_FAULT_DRY_RUN == SUPERVISOR_PUMP_FAULT_DRY_RUN &&
                   RIG_PUMP_FAULT == SUPERVISOR_PUMP_STATE_FAULT,
               "pump status bits");

static volatile sig_atomic_t stop_signal;

static void on_signal(int sig)
{
    stop_signal = sig;
}

typedef struct {
    const char *section;
    const char *key;
    const char *value;
    char origin[32];      /* the option, for messages */
    char assignment[320]; /* --set text, when section is NULL */
} override_t;

typedef struct {
    can_bus_t bus;
    rig_tx_state_t tx;
    rig_rx_t rx;
    bool bus_failed;
    lcm_t *lcm;
    controller_t *ctrl;
    uint64_t now_us; /* controller time given to received frames and commands */
    /* realtime/scaled: frames are stamped with the controller time at which poll() returned them, so data
     * that queued up while the process was stalled counts as fresh (it is), not as old as the stall. */
    bool stamp_wall;
    uint64_t start_wall_us;
    double scale;
    rig_telemetry_t telemetry;
    unsigned char lcm_buf[LCM_BUF_SIZE];
} app_t;

static void usage(FILE *out)
{
    fprintf(
        out,
        "Usage: " PROG " [run] [OPTIONS]\n"
        "       " PROG " fuzzy-eval --fis FILE [--resolution N]   (evaluate a .fis on stdin vectors)\n"
        "\n"
        "PLC-side level controller of the coupled-tank rig: PID or fuzzy PID on H2 over CAN, with a "
        "supervisor\n"
        "(INIT -> WAIT_FOR_NODES -> RUN -> SAFE), watchdogs and interlocks (docs/controller.md).\n"
        "\n"
        "Options (applied in this order: defaults, --config FILE, then the others in command-line order):\n"
        "  --config FILE        INI configuration (keys: --help-config, docs/config-controller.md)\n"
        "  --set SECTION.KEY=V  override one key (repeatable), e.g. --set pid.kp=60\n"
        "  --iface NAME         CAN interface (io.iface, default vcan0)\n"
        "  --lcm-url URL        LCM URL (io.lcm_url, default LCM's udpm://239.255.76.67:7667?ttl=0)\n"
        "  --time MODE          realtime | scaled | lockstep (time.mode)\n"
        "  --scale K            scaled mode: K times faster than real time (time.scale)\n"
        "  --period S           control period in s (time.period, default 0.01)\n"
        "  --duration S         stop after S s of controller time; 0 = until a signal (time.duration)\n"
        "  --events FILE        timed run-time changes: lines 'T_S KEY VALUE' (setpoint.h2,\n"
        "                       control.algorithm, supervisor.reset)\n"
        "  --algorithm A        pid | fuzzy (control.algorithm)\n"
        "  --fis FILE           fuzzy system of the fuzzy PID (fuzzy.fis)\n"
        "  --setpoint CM        H2 setpoint in cm (setpoint.h2)\n"
        "  --rt                 SCHED_FIFO priority 50 and mlockall (a warning, not a failure, without the\n"
        "                       privilege)\n"
        "  --print-config       print the effective configuration as INI and exit\n"
        "  --help-config        print the documented key table (Markdown) and exit\n"
        "  --help               this text\n"
        "\n"
        "LCM: publishes " STATUS_CHANNEL " every period and " BUS_STATS_CHANNEL
        " about every second; listens on " COMMAND_CHANNEL "\n"
        "(SET_SETPOINT, RESET, SET_ALGORITHM).\n"
        "CAN: takes SETPOINT_CMD (0x150) and CTRL_CMD (0x151: RESET, SET_ALGORITHM) from the HMI node; from "
        "the\n"
        "command line: tank-bus send-setpoint CM | send-reset | send-algorithm pid|fuzzy --iface NAME.\n"
        "SAFE is left only by such a reset (CAN, LCM or an events file), never by itself.\n"
        "Exit status: 0 after SIGINT/SIGTERM or --duration, 1 runtime fault (bus gone, LCM failure), 2 bad\n"
        "usage, configuration, events or .fis file, or a CAN interface that cannot be opened.\n");
}

/* ---- bus interface for the controller: rig_encode + can_bus_send ---- */

static int send_msg(app_t *app, const rig_msg_t *msg)
{
    struct can_frame frame;
    const rig_status_t st = rig_encode(msg, &app->tx, &frame);
    if (st != RIG_OK) {
        fprintf(stderr, PROG ": cannot encode %s frame: %s (%s)\n", rig_node_name(msg->node),
                rig_strerror(st), app->tx.bad_signal != NULL ? app->tx.bad_signal : "-");
        return -EINVAL;
    }
    const can_bus_status_t bs = can_bus_send(&app->bus, &frame);
    if (bs == CAN_BUS_DROPPED) {
        rig_tx_record_drop(&app->tx, frame.can_id);
        return -ENOBUFS;
    }
    if (bs != CAN_BUS_OK) {
        if (!app->bus_failed) {
            fprintf(stderr, PROG ": CAN send on %s failed: %s (%s)\n", app->bus.ifname, can_bus_strerror(bs),
                    strerror(errno));
        }
        app->bus_failed = true;
        return -EIO;
    }
    return 0;
}

static int bus_pump_cmd(void *user, double flow_cm3s, bool enable, bool safe_mode)
{
    rig_msg_t m = {.kind = RIG_MSG_PUMP_CMD, .node = RIG_NODE_CONTROLLER};
    m.pump_cmd.flow_cm3s = flow_cm3s;
    m.pump_cmd.enable = enable;
    m.pump_cmd.mode = safe_mode ? RIG_PUMP_MODE_SAFE : RIG_PUMP_MODE_AUTO;
    return send_msg(user, &m);
}

static int bus_sync(void *user, uint8_t counter)
{
    rig_msg_t m = {.kind = RIG_MSG_SYNC, .node = RIG_NODE_CONTROLLER};
    m.sync.counter = counter;
    return send_msg(user, &m);
}

static int bus_status(void *user, uint8_t state, uint8_t algorithm, double setpoint_cm, uint32_t faults)
{
    rig_msg_t m = {.kind = RIG_MSG_CTRL_STATUS, .node = RIG_NODE_CONTROLLER};
    m.ctrl_status.state = (rig_ctrl_state_t)state;
    m.ctrl_status.algorithm = (rig_algorithm_t)algorithm;
    m.ctrl_status.h2_setpoint_cm = setpoint_cm;
    m.ctrl_status.faults = faults;
    return send_msg(user, &m);
}

static int bus_emcy(void *user, uint16_t code, uint8_t severity, uint32_t info)
{
    rig_msg_t m = {.kind = RIG_MSG_EMCY, .node = RIG_NODE_CONTROLLER};
    m.emcy.code = code;
    m.emcy.severity = (rig_severity_t)severity;
    m.emcy.info = info & RIG_EMCY_INFO_MAX;
    return send_msg(user, &m);
}

static int bus_heartbeat(void *user, uint8_t nmt_state, bool fault)
{
    rig_msg_t m = {.kind = RIG_MSG_HEARTBEAT, .node = RIG_NODE_CONTROLLER};
    m.heartbeat.state = (rig_nmt_state_t)nmt_state;
    m.heartbeat.fault = fault;
    return send_msg(user, &m);
}

/* ---- configuration ---- */

static bool apply_overrides(const tank_config_schema_t *schema, controller_config_t *cfg, override_t *ov,
                            size_t n)
{
    tank_config_error_t err = {{0}};
    for (size_t i = 0; i < n; i++) {
        const tank_config_status_t st =
            ov[i].section == NULL
                ? tank_config_set(schema, cfg, ov[i].assignment, &err)
                : tank_config_set_key(schema, cfg, ov[i].origin, ov[i].section, ov[i].key, ov[i].value, &err);
        if (st != TANK_CONFIG_OK) {
            fprintf(stderr, PROG ": %s\n", err.msg);
            return false;
        }
    }
    return true;
}

/* A relative .fis path that does not exist from the working directory is tried in the source tree. */
static const char *resolve_fis(const char *path, char *buf, size_t size)
{
    if (path[0] == '/' || access(path, R_OK) == 0) {
        return path;
    }
    (void)snprintf(buf, size, "%s/%s", TANK_SOURCE_DIR, path);
    return access(buf, R_OK) == 0 ? buf : path;
}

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

/* ---- receive path ---- */

static supervisor_stream_t stream_of(canid_t id, bool *supervised)
{
    *supervised = true;
    switch (id) {
    case 0x110:
        return SUPERVISOR_STREAM_LEVEL1;
    case 0x111:
        return SUPERVISOR_STREAM_LEVEL2;
    case 0x120:
        return SUPERVISOR_STREAM_PUMP_FB;
    default:
        *supervised = false;
        return SUPERVISOR_STREAM_COUNT;
    }
}

static void handle_frame(app_t *app, const struct can_frame *frame)
{
    rig_msg_t msg;
    e2e_verdict_t verdict = E2E_NONE;
    const rig_status_t st = rig_rx_process(&app->rx, frame, app->now_us, &msg, &verdict);
    bool supervised = false;
    const supervisor_stream_t stream = stream_of(frame->can_id, &supervised);
    if (st != RIG_OK) {
        if (supervised) {
            controller_on_bad_frame(app->ctrl, stream);
        } else if (msg.kind == RIG_MSG_SETPOINT || msg.kind == RIG_MSG_CTRL_CMD) {
            /* An operator's command that is not carried out must say why. */
            fprintf(stderr, PROG ": t=%.3f s: CAN %s rejected: %s%s%s%s\n", (double)app->now_us * 1e-6,
                    rig_frame_info(frame->can_id)->name, rig_strerror(st), msg.bad_signal != NULL ? " (" : "",
                    msg.bad_signal != NULL ? msg.bad_signal : "", msg.bad_signal != NULL ? ")" : "");
        }
        return;
    }
    switch (msg.kind) {
    case RIG_MSG_LEVEL:
        controller_on_level(app->ctrl, msg.node == RIG_NODE_LEVEL1 ? 1 : 2, msg.level.level_cm,
                            msg.level.status, verdict, app->now_us);
        break;
    case RIG_MSG_PUMP_FB:
        controller_on_pump_fb(app->ctrl, msg.pump_fb.flow_cm3s, (uint8_t)msg.pump_fb.status,
                              msg.pump_fb.faults, msg.pump_fb.sync_echo, verdict, app->now_us);
        break;
    case RIG_MSG_HEARTBEAT: {
        supervisor_node_t node = SUPERVISOR_NODE_COUNT;
        if (msg.node == RIG_NODE_PUMP) {
            node = SUPERVISOR_NODE_PUMP;
        } else if (msg.node == RIG_NODE_LEVEL1) {
            node = SUPERVISOR_NODE_LEVEL1;
        } else if (msg.node == RIG_NODE_LEVEL2) {
            node = SUPERVISOR_NODE_LEVEL2;
        }
        if (node != SUPERVISOR_NODE_COUNT) {
            controller_on_heartbeat(app->ctrl, node, (uint8_t)msg.heartbeat.state, msg.heartbeat.fault,
                                    app->now_us);
        }
        break;
    }
    case RIG_MSG_SETPOINT:
    case RIG_MSG_CTRL_CMD: {
        char why[512];
        controller_command_t cmd = {.kind = CONTROLLER_CMD_SETPOINT, .setpoint_cm = msg.setpoint.h2_cm};
        if (msg.kind == RIG_MSG_CTRL_CMD) {
            cmd = (controller_command_t){.kind = msg.ctrl_cmd.command == RIG_CTRL_CMD_RESET
                                                     ? CONTROLLER_CMD_RESET
                                                     : CONTROLLER_CMD_ALGORITHM,
                                         .algorithm = (int)msg.ctrl_cmd.algorithm};
        }
        (void)controller_on_command_frame(app->ctrl, &cmd, verdict, app->now_us, why, sizeof why);
        fprintf(stderr, PROG ": t=%.3f s: CAN %s: %s\n", (double)app->now_us * 1e-6,
                rig_frame_info(frame->can_id)->name, why);
        break;
    }
    case RIG_MSG_EMCY:
        if (verdict == E2E_INITIAL || verdict == E2E_OK) {
            fprintf(stderr, PROG ": t=%.3f s: EMCY from %s: code 0x%04X severity %d info 0x%06X\n",
                    (double)app->now_us * 1e-6, rig_node_name(msg.node), (unsigned)msg.emcy.code,
                    (int)msg.emcy.severity, (unsigned)msg.emcy.info);
        }
        break;
    case RIG_MSG_NONE:
    case RIG_MSG_SYNC:
    case RIG_MSG_PUMP_CMD:
    case RIG_MSG_CTRL_STATUS:
        break;
    }
}

/* Reads every pending frame; false when the bus is gone. */
static bool drain_bus(app_t *app)
{
    for (;;) {
        struct can_frame frame;
        const can_bus_status_t st = can_bus_recv(&app->bus, &frame, NULL, 0);
        if (st == CAN_BUS_TIMEOUT) {
            return true;
        }
        if (st == CAN_BUS_OK) {
            handle_frame(app, &frame);
        } else if (st == CAN_BUS_EVENT) {
            can_bus_event_t ev;
            if (can_bus_event_from_frame(&frame, &ev)) {
                char text[128];
                can_bus_event_describe(&ev, text, sizeof text);
                fprintf(stderr, PROG ": CAN error on %s: %s\n", app->bus.ifname, text);
            }
        } else {
            fprintf(stderr, PROG ": CAN receive on %s failed: %s (%s)\n", app->bus.ifname,
                    can_bus_strerror(st), strerror(errno));
            return false;
        }
    }
}

static void on_command(const lcm_recv_buf_t *rbuf, const char *channel,
                       const tankhil_controller_command_t *msg, void *user)
{
    (void)rbuf;
    (void)channel;
    app_t *app = user;
    char why[512];
    controller_command_t cmd = {.kind = CONTROLLER_CMD_SETPOINT, .setpoint_cm = msg->setpoint_cm};
    bool known = true;
    switch (msg->command) {
    case TANKHIL_CONTROLLER_COMMAND_T_SET_SETPOINT:
        break;
    case TANKHIL_CONTROLLER_COMMAND_T_RESET:
        cmd.kind = CONTROLLER_CMD_RESET;
        break;
    case TANKHIL_CONTROLLER_COMMAND_T_SET_ALGORITHM:
        cmd = (controller_command_t){.kind = CONTROLLER_CMD_ALGORITHM, .algorithm = msg->algorithm};
        break;
    default:
        known = false;
        (void)snprintf(why, sizeof why,
                       "unknown command %d ignored; allowed: 1 SET_SETPOINT, 2 RESET, 3 SET_ALGORITHM",
                       (int)msg->command);
        break;
    }
    if (known) {
        (void)controller_command(app->ctrl, &cmd, app->now_us, why, sizeof why);
    }
    fprintf(stderr, PROG ": t=%.3f s: LCM command: %s\n", (double)app->now_us * 1e-6, why);
}

/* ---- telemetry ---- */

static void publish_status(app_t *app, int64_t wall_us, double jitter_us, double compute_us, int64_t overruns)
{
    const controller_telemetry_t *t = controller_telemetry(app->ctrl);
    tankhil_controller_status_t s = {
        .utime = (int64_t)t->t_us,
        .cycle = (int64_t)t->cycle,
        .wall_utime = wall_us,
        .setpoint_cm = t->setpoint_cm,
        .h1_cm = t->h1_cm,
        .h2_cm = t->h2_cm,
        .error_cm = t->error_cm,
        .q_cmd_cm3s = t->q_cmd_cm3s,
        .q_pump_fb_cm3s = t->q_pump_fb_cm3s,
        .kp = t->gains.kp,
        .ki = t->gains.ki,
        .kd = t->gains.kd,
        .p_term = t->terms.p,
        .i_term = t->terms.i,
        .d_term = t->terms.d,
        .state = (int8_t)t->state,
        .algorithm = (int8_t)t->algorithm,
        .pump_enable = t->pump_enable,
        .fault_bits = (int32_t)t->fault_bits,
        .safe_cause = (int32_t)t->safe_cause,
        .fuzzy_no_rule_count = (int32_t)t->fuzzy_no_rule,
        .period_jitter_us = jitter_us,
        .compute_time_us = compute_us,
        .overruns = overruns,
    };
    /* Encoded into our own buffer: the generated _publish() would malloc on every call. */
    const int n = tankhil_controller_status_t_encode(app->lcm_buf, 0, LCM_BUF_SIZE, &s);
    if (n <= 0 || lcm_publish(app->lcm, STATUS_CHANNEL, app->lcm_buf, (unsigned)n) != 0) {
        fprintf(stderr, PROG ": warning: LCM publish on " STATUS_CHANNEL " failed%s\n",
                n <= 0 ? " (encoding into the fixed buffer failed)" : "");
    }
}

static void publish_bus_stats(app_t *app)
{
    rig_telemetry_fill(&app->telemetry, (int64_t)app->now_us, "CONTROLLER", app->bus.ifname,
                       can_bus_stats(&app->bus), &app->rx, &app->tx);
    const int n = tankhil_bus_stats_t_encode(app->lcm_buf, 0, LCM_BUF_SIZE, &app->telemetry.msg);
    if (n <= 0 || lcm_publish(app->lcm, BUS_STATS_CHANNEL, app->lcm_buf, (unsigned)n) != 0) {
        fprintf(stderr, PROG ": warning: LCM publish on " BUS_STATS_CHANNEL " failed%s\n",
                n <= 0 ? " (encoding into the fixed buffer failed)" : "");
    }
}

/* Logs state changes and fault changes once. */
static void log_changes(const controller_t *ctrl, supervisor_state_t *last_state, uint32_t *last_trips)
{
    const controller_telemetry_t *t = controller_telemetry(ctrl);
    /* The conditions present now (in SAFE, fault_bits also keeps the cause after it went away). */
    const uint32_t trips = supervisor_conditions(&ctrl->sup, t->t_us) & CTRL_FAULT_TRIP_MASK;
    char names[256];
    if (t->state != *last_state) {
        fprintf(stderr, PROG ": t=%.3f s: %s -> %s", (double)t->t_us * 1e-6,
                supervisor_state_name(*last_state), supervisor_state_name(t->state));
        if (t->state == SUPERVISOR_SAFE) {
            fprintf(stderr, " (cause %s; pump off, EMCY sent)",
                    supervisor_fault_names(t->safe_cause, names, sizeof names));
        }
        fputc('\n', stderr);
        *last_state = t->state;
    }
    if (trips != *last_trips) {
        fprintf(stderr, PROG ": t=%.3f s: faults now: %s\n", (double)t->t_us * 1e-6,
                trips != 0 ? supervisor_fault_names(trips, names, sizeof names) : "none");
        *last_trips = trips;
    }
}

static void apply_events(app_t *app, tank_config_events_t *events, uint64_t t_us)
{
    const tank_config_event_t *ev;
    while ((ev = tank_config_events_due(events, t_us)) != NULL) {
        char why[512];
        (void)controller_apply_event(app->ctrl, ev, t_us, why, sizeof why);
        fprintf(stderr, PROG ": t=%.3f s: event line %u (%s.%s %s): %s\n", (double)t_us * 1e-6, ev->line,
                ev->key->section, ev->key->key, ev->text, why);
    }
}

/* Polls CAN and LCM for at most timeout_ms (-1: forever), plus the timer fd if >= 0. Returns false when
 * the bus or LCM failed. *timer_fired tells whether the timer became readable. */
static bool poll_once(app_t *app, int timer_fd, int timeout_ms, bool *timer_fired)
{
    struct pollfd fds[3] = {
        {.fd = can_bus_fd(&app->bus), .events = POLLIN},
        {.fd = lcm_get_fileno(app->lcm), .events = POLLIN},
        {.fd = timer_fd, .events = POLLIN},
    };
    *timer_fired = false;
    const int n = poll(fds, timer_fd >= 0 ? 3 : 2, timeout_ms);
    if (app->stamp_wall) {
        app->now_us =
            (uint64_t)llround((double)(tank_clock_monotonic_now_us(NULL) - app->start_wall_us) * app->scale);
    }
    if (n < 0) {
        if (errno == EINTR) {
            return true;
        }
        fprintf(stderr, PROG ": poll failed: %s\n", strerror(errno));
        return false;
    }
    if ((fds[0].revents & (POLLERR | POLLHUP | POLLNVAL)) != 0 && (fds[0].revents & POLLIN) == 0) {
        fprintf(stderr, PROG ": CAN socket on %s failed (interface gone?)\n", app->bus.ifname);
        return false;
    }
    if ((fds[0].revents & POLLIN) != 0 && !drain_bus(app)) {
        return false;
    }
    if ((fds[1].revents & POLLIN) != 0 && lcm_handle_timeout(app->lcm, 0) < 0) {
        fprintf(stderr, PROG ": LCM receive failed\n");
        return false;
    }
    *timer_fired = timer_fd >= 0 && (fds[2].revents & POLLIN) != 0;
    return true;
}

static int run(app_t *app, const controller_config_t *cfg, tank_config_events_t *events)
{
    const uint64_t period_us = (uint64_t)llround(cfg->time.period_s * 1e6);
    const bool lockstep = cfg->time.mode == CONTROLLER_TIME_LOCKSTEP;
    const double scale = cfg->time.mode == CONTROLLER_TIME_SCALED ? cfg->time.scale : 1.0;
    const uint64_t wall_period_us = (uint64_t)llround((double)period_us / scale);
    const uint64_t duration_us = (uint64_t)llround(cfg->time.duration_s * 1e6);
    const uint64_t lockstep_timeout_us = (uint64_t)llround(cfg->time.lockstep_timeout_s * 1e6);
    const tank_clock_t wall = tank_clock_monotonic();
    tank_clock_pacer_t pacer;
    int timer_fd = -1;
    const uint64_t start_wall = tank_clock_now_us(&wall);
    if (!tank_clock_pacer_init(&pacer, wall_period_us > 0 ? wall_period_us : 1u, start_wall)) {
        fprintf(stderr, PROG ": internal error: pacer rejected the wall-clock period of %llu us\n",
                (unsigned long long)wall_period_us);
        return 2;
    }
    app->stamp_wall = !lockstep;
    app->start_wall_us = start_wall;
    app->scale = scale;
    if (!lockstep) {
        timer_fd = tank_clock_timerfd_open();
        if (timer_fd < 0) {
            fprintf(stderr, PROG ": timerfd_create failed: %s\n", strerror(-timer_fd));
            return 1;
        }
    }
    supervisor_state_t last_state = SUPERVISOR_INIT;
    uint32_t last_trips = 0;
    uint64_t next_stats_us = 0;
    uint64_t cycle = 0;
    uint64_t t_us = 0;
    double jitter_us = 0.0;
    int rc = 0;
    while (stop_signal == 0) {
        if (duration_us > 0 && t_us >= duration_us) {
            break;
        }
        /* One period at controller time t_us. */
        app->now_us = t_us;
        apply_events(app, events, t_us);
        const uint64_t w0 = tank_clock_now_us(&wall);
        controller_step(app->ctrl, t_us);
        const uint64_t w1 = tank_clock_now_us(&wall);
        publish_status(app, (int64_t)w0, jitter_us, (double)(w1 - w0), (int64_t)pacer.overruns);
        if (t_us >= next_stats_us) {
            publish_bus_stats(app);
            next_stats_us += BUS_STATS_PERIOD_US;
        }
        log_changes(app->ctrl, &last_state, &last_trips);
        if (app->bus_failed) {
            rc = 1;
            break;
        }
        cycle++;
        bool fired = false;
        if (lockstep) {
            /* Frames answering this SYNC describe the plant at the end of the period. */
            app->now_us = cycle * period_us;
            const uint64_t deadline = w1 + lockstep_timeout_us;
            while (stop_signal == 0 && !controller_lockstep_done(app->ctrl)) {
                const uint64_t now = tank_clock_now_us(&wall);
                if (now >= deadline) {
                    controller_note_lockstep_timeout(app->ctrl);
                    break;
                }
                const int wait_ms = (int)((deadline - now + 999u) / 1000u);
                if (!poll_once(app, -1, wait_ms, &fired)) {
                    rc = 1;
                    break;
                }
            }
            t_us = cycle * period_us;
        } else {
            tank_clock_tick_t tick = {0};
            bool ticked = false;
            while (stop_signal == 0 && !ticked) {
                const int arm = tank_clock_timerfd_arm(timer_fd, tank_clock_pacer_next_us(&pacer));
                if (arm != 0) {
                    fprintf(stderr, PROG ": timerfd_settime failed: %s\n", strerror(-arm));
                    rc = 1;
                    break;
                }
                if (!poll_once(app, timer_fd, -1, &fired)) {
                    rc = 1;
                    break;
                }
                const int64_t acked = fired ? tank_clock_timerfd_ack(timer_fd) : 0;
                if (acked < 0) {
                    fprintf(stderr, PROG ": reading the period timer failed: %s\n", strerror((int)-acked));
                    rc = 1;
                    break;
                }
                ticked = tank_clock_pacer_tick(&pacer, tank_clock_now_us(&wall), &tick);
            }
            if (!ticked) {
                break;
            }
            jitter_us = (double)tick.late_us;
            const uint64_t reached = tick.deadline_us + tick.missed * wall_period_us;
            t_us = (uint64_t)llround((double)(reached - start_wall) * scale);
        }
        if (rc != 0) {
            break;
        }
    }
    if (controller_shutdown(app->ctrl) != 0) {
        fprintf(stderr, PROG ": warning: the final PUMP_CMD (flow 0, enable off) could not be sent\n");
    }
    if (timer_fd >= 0) {
        (void)close(timer_fd);
    }
    const controller_t *c = app->ctrl;
    fprintf(stderr,
            PROG ": stopped at t=%.3f s after %llu periods (%s); overruns %llu, worst lateness %llu us, "
                 "setpoints accepted %llu rejected %llu, tx errors %llu, lockstep timeouts %llu\n",
            (double)t_us * 1e-6, (unsigned long long)cycle,
            stop_signal != 0 ? "signal" : (rc != 0 ? "fault" : "duration reached"),
            (unsigned long long)pacer.overruns, (unsigned long long)pacer.max_late_us,
            (unsigned long long)c->stats.setpoints_accepted, (unsigned long long)c->stats.setpoints_rejected,
            (unsigned long long)c->stats.tx_errors, (unsigned long long)c->stats.lockstep_timeouts);
    static const struct {
        canid_t id;
        const char *name;
    } supervised[] = {{0x110, "LEVEL1"}, {0x111, "LEVEL2"}, {0x120, "PUMP_FB"}};
    for (size_t i = 0; i < sizeof supervised / sizeof supervised[0]; i++) {
        const rig_stream_stats_t *st = rig_rx_stats(&app->rx, supervised[i].id);
        if (st != NULL) {
            fprintf(
                stderr,
                PROG
                ": %s received %llu: E2E initial %llu ok %llu repeated %llu wrong-sequence %llu crc %llu, "
                "lost %llu, decode errors %llu\n",
                supervised[i].name, (unsigned long long)st->frames, (unsigned long long)st->e2e[E2E_INITIAL],
                (unsigned long long)st->e2e[E2E_OK], (unsigned long long)st->e2e[E2E_REPEATED],
                (unsigned long long)st->e2e[E2E_WRONG_SEQUENCE], (unsigned long long)st->e2e[E2E_CRC_ERROR],
                (unsigned long long)st->lost_frames, (unsigned long long)st->decode_errors);
        }
    }
    return rc;
}

/* Everything after the command line: events, .fis, controller, bus, LCM, then the loop. Memory is the
 * caller's (freed there on every path); the bus and LCM are closed here. */
static int start(const controller_config_t *cfg, const char *events_path, bool rt, app_t *app,
                 controller_t *ctrl, fuzzy_config_t *fis, tank_config_event_t *event_storage)
{
    const tank_config_schema_t *schema = controller_config_schema();
    tank_config_error_t err = {{0}};
    struct sigaction sa; /* before the bus opens: a signal always finds the pump-off path */
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    (void)sigemptyset(&sa.sa_mask);
    if (sigaction(SIGINT, &sa, NULL) != 0 || sigaction(SIGTERM, &sa, NULL) != 0) {
        fprintf(stderr, PROG ": sigaction failed: %s\n", strerror(errno));
        return 1;
    }
    tank_config_events_t events;
    tank_config_events_init(&events, event_storage, MAX_EVENTS);
    if (events_path != NULL &&
        tank_config_events_load_file(&events, schema, events_path, &err) != TANK_CONFIG_OK) {
        fprintf(stderr, PROG ": %s\n", err.msg);
        return 2;
    }
    char fis_buf[512];
    const char *fis_path = resolve_fis(cfg->fuzzy.fis, fis_buf, sizeof fis_buf);
    fis_error_t fis_err;
    if (fis_load_file(fis_path, fis, &fis_err) != FIS_OK) {
        fprintf(stderr, PROG ": fuzzy.fis = '%s': line %d: %s\n", fis_path, fis_err.line, fis_err.message);
        return 2;
    }
    const controller_bus_t bus = {
        .send_pump_cmd = bus_pump_cmd,
        .send_sync = bus_sync,
        .send_status = bus_status,
        .send_emcy = bus_emcy,
        .send_heartbeat = bus_heartbeat,
        .user = app,
    };
    char why[512];
    if (!controller_init(ctrl, cfg, fis, &bus, why, sizeof why)) {
        fprintf(stderr, PROG ": %s\n", why);
        return 2;
    }
    app->ctrl = ctrl;

    static const rig_rx_stream_config_t streams[] = {
        {.id = 0x110, .max_delta = 2},
        {.id = 0x111, .max_delta = 2},
        {.id = 0x120, .max_delta = 2},
        /* On-demand streams: each `tank-bus send-*` is a new sender starting at counter 0, so after
         * EVENT_STREAM_GAP_US of silence a frame starts a new sequence (INITIAL) instead of being REPEATED.
         */
        {.id = 0x150, .timeout_us = EVENT_STREAM_GAP_US, .max_delta = 14, .event_driven = true},
        {.id = 0x151, .timeout_us = EVENT_STREAM_GAP_US, .max_delta = 14, .event_driven = true},
        {.id = 0x082, .timeout_us = EVENT_STREAM_GAP_US, .max_delta = 14, .event_driven = true},
        {.id = 0x083, .timeout_us = EVENT_STREAM_GAP_US, .max_delta = 14, .event_driven = true},
        {.id = 0x084, .timeout_us = EVENT_STREAM_GAP_US, .max_delta = 14, .event_driven = true},
        {.id = 0x085, .timeout_us = EVENT_STREAM_GAP_US, .max_delta = 14, .event_driven = true},
        {.id = 0x702},
        {.id = 0x703},
        {.id = 0x704},
    };
    const rig_rx_config_t rx_cfg = {.streams = streams, .n_streams = sizeof streams / sizeof streams[0]};
    if (rig_rx_init(&app->rx, &rx_cfg) != RIG_OK) {
        fprintf(stderr, PROG ": internal error: receiver configuration rejected\n");
        return 2;
    }
    rig_tx_init(&app->tx);
    can_bus_error_t bus_err;
    /* The socket's filter passes exactly the streams the receiver supervises. */
    canid_t rx_ids[sizeof streams / sizeof streams[0]];
    for (size_t i = 0; i < rx_cfg.n_streams; i++) {
        rx_ids[i] = streams[i].id;
    }
    if (can_bus_open(&app->bus, cfg->io.iface, rx_ids, rx_cfg.n_streams, &bus_err) != CAN_BUS_OK) {
        fprintf(stderr, PROG ": %s\n", bus_err.message);
        return 2;
    }
    app->lcm = lcm_create(cfg->io.lcm_url[0] != '\0' ? cfg->io.lcm_url : NULL);
    if (app->lcm == NULL) {
        fprintf(stderr, PROG ": cannot create LCM with io.lcm_url = '%s' (bad URL or no network)\n",
                cfg->io.lcm_url);
        can_bus_close(&app->bus);
        return 2;
    }
    tankhil_controller_command_t_subscription_t *sub =
        tankhil_controller_command_t_subscribe(app->lcm, COMMAND_CHANNEL, on_command, app);
    if (sub == NULL) {
        fprintf(stderr, PROG ": cannot subscribe to " COMMAND_CHANNEL "\n");
        lcm_destroy(app->lcm);
        can_bus_close(&app->bus);
        return 1;
    }
    if (rt) {
        set_rt();
    }
    static const char *const mode_names[] = {"realtime", "scaled", "lockstep"};
    fprintf(stderr, PROG ": %s on %s, period %.4g s, algorithm %s, setpoint %.4g cm, %zu events\n",
            mode_names[cfg->time.mode], cfg->io.iface, cfg->time.period_s,
            cfg->control.algorithm == CONTROLLER_ALGORITHM_FUZZY ? "fuzzy" : "pid", cfg->setpoint.h2_cm,
            events.count);
    const int rc = run(app, cfg, &events);
    if (tankhil_controller_command_t_unsubscribe(app->lcm, sub) != 0) {
        fprintf(stderr, PROG ": warning: LCM unsubscribe failed\n");
    }
    lcm_destroy(app->lcm);
    can_bus_close(&app->bus);
    return rc;
}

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
        {"help-config", no_argument, NULL, OPT_HELP_CONFIG},
        {"print-config", no_argument, NULL, OPT_PRINT_CONFIG},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0},
    };
    static override_t overrides[MAX_OVERRIDES];
    size_t n_ov = 0;
    const char *config_path = NULL;
    const char *events_path = NULL;
    bool rt = false;
    bool print_config = false;
    const tank_config_schema_t *schema = controller_config_schema();
    int opt;
    while ((opt = getopt_long(argc, argv, "h", options, NULL)) != -1) {
        const char *section = NULL;
        const char *key = NULL;
        switch (opt) {
        case OPT_CONFIG:
            config_path = optarg;
            continue;
        case OPT_EVENTS:
            events_path = optarg;
            continue;
        case OPT_RT:
            rt = true;
            continue;
        case OPT_HELP_CONFIG:
            return tank_config_print_markdown(schema, stdout) == 0 ? 0 : 1;
        case OPT_PRINT_CONFIG:
            print_config = true;
            continue;
        case 'h':
            usage(stdout);
            return 0;
        case OPT_SET:
            break;
        case OPT_IFACE:
            section = "io", key = "iface";
            break;
        case OPT_LCM:
            section = "io", key = "lcm_url";
            break;
        case OPT_TIME:
            section = "time", key = "mode";
            break;
        case OPT_SCALE:
            section = "time", key = "scale";
            break;
        case OPT_PERIOD:
            section = "time", key = "period";
            break;
        case OPT_DURATION:
            section = "time", key = "duration";
            break;
        case OPT_ALGORITHM:
            section = "control", key = "algorithm";
            break;
        case OPT_FIS:
            section = "fuzzy", key = "fis";
            break;
        case OPT_SETPOINT:
            section = "setpoint", key = "h2";
            break;
        default:
            fprintf(stderr, "Try '" PROG " --help'.\n");
            return 2;
        }
        if (n_ov >= MAX_OVERRIDES) {
            fprintf(stderr, PROG ": more than %d --set/option overrides\n", MAX_OVERRIDES);
            return 2;
        }
        override_t *o = &overrides[n_ov++];
        o->section = section;
        o->key = key;
        o->value = optarg;
        (void)snprintf(o->origin, sizeof o->origin, "--%s", options[opt - OPT_CONFIG].name);
        (void)snprintf(o->assignment, sizeof o->assignment, "%s", optarg);
    }
    if (optind < argc) {
        fprintf(stderr, PROG ": unexpected argument '%s'; allowed: 'run', 'fuzzy-eval' or options (--help)\n",
                argv[optind]);
        return 2;
    }

    static controller_config_t cfg;
    tank_config_error_t err = {{0}};
    if (!controller_config_defaults(&cfg, &err)) {
        fprintf(stderr, PROG ": internal error: %s\n", err.msg);
        return 2;
    }
    if (config_path != NULL && tank_config_load_file(schema, &cfg, config_path, &err) != TANK_CONFIG_OK) {
        fprintf(stderr, PROG ": %s\n", err.msg);
        return 2;
    }
    if (!apply_overrides(schema, &cfg, overrides, n_ov)) {
        return 2;
    }
    if (!controller_config_check(&cfg, &err)) {
        fprintf(stderr, PROG ": %s\n", err.msg);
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
    controller_t *ctrl = calloc(1, sizeof *ctrl);
    int rc = 1;
    if (event_storage == NULL || fis == NULL || app == NULL || ctrl == NULL) {
        fprintf(stderr, PROG ": out of memory at start-up\n");
    } else {
        rc = start(&cfg, events_path, rt, app, ctrl, fis, event_storage);
    }
    free(ctrl);
    free(app);
    free(fis);
    free(event_storage);
    return rc;
}
