/*
 * tank-sil: software in the loop. The controller node and the plant runner of the HIL run, in one process,
 * connected by an in-memory bus (sil_bus) that carries the very frames SocketCAN carries, in lockstep:
 * the controller's period sends PUMP_CMD ... SYNC(n), the plant takes them in that order and answers SYNC(n)
 * with one period of plant time, LEVEL1/LEVEL2 ... PUMP_FB last, and the controller takes those before its
 * next period. Telemetry goes into an LCM event log (--lcm-log) with the messages the HIL recorder logs.
 *
 * What each HIL process would see is reproduced: the plant's instant-0 frames are lost (hil run starts the
 * controller after the plant), the controller never receives its own frames (CAN_RAW_RECV_OWN_MSGS off), a
 * period whose PUMP_FB does not come (the plant was killed) ends with a lockstep timeout, without waiting:
 * the controller's wall clock is moved on by the timeout instead.
 *
 * Exit status: 0 done (duration reached, SIGINT/SIGTERM); 1 runtime failure (plant model failure, the plant
 * reaching its own time.duration, an in-memory queue overflow, a log that cannot be written); 2 bad usage,
 * configuration, events or .fis file.
 */
#include <errno.h>
#include <getopt.h>
#include <lcm/eventlog.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "controller_config.h"
#include "controller_node.h"
#include "fis.h"
#include "plant_config.h"
#include "plant_runner.h"
#include "sil_bus.h"
#include "tank_channels.h"
#include "tank_cli.h"
#include "tank_clock.h"
#include "tank_config.h"
#include "tank_config_events.h"
#include "tank_rig.h"

#ifndef TANK_SOURCE_DIR
#define TANK_SOURCE_DIR "."
#endif

#define PROG "tank-sil"
#define EXIT_RUNTIME 1
#define EXIT_USAGE 2
#define MAX_EVENTS 4096
#define MAX_ACTIONS 256
/* Frames queued per port: a lockstep period puts about 6 on either side. */
#define QUEUE_FRAMES 64u
#define LCM_BUF_SIZE 8192
#define RECORDS_BUF_SIZE (1u << 20)
/* Largest number of virtual lockstep timeouts one period may need (one is enough; more is a bug). */
#define MAX_WAITS 4

static const char usage_text[] =
    "Usage: " PROG " [OPTIONS]\n"
    "\n"
    "Software in the loop: tank-controller's node and tank-plant's runner in one process, joined by an\n"
    "in-memory CAN bus carrying the same encoded frames (DBC, E2E) in lockstep (docs/sil.md). Takes the\n"
    "configuration inputs of both processes; each group is applied as that process applies its own\n"
    "(defaults, --*-config FILE, then the overrides in command-line order, then the cross-key checks).\n"
    "\n"
    "Controller (tank-controller's keys: tank-controller --help-config):\n"
    "  --controller-config FILE   INI file          --controller-set SECTION.KEY=V   one key (repeatable)\n"
    "  --controller-events FILE   timed changes     --algorithm A, --setpoint CM, --fis FILE  (shortcuts)\n"
    "Plant (tank-plant's keys: tank-plant --help-config):\n"
    "  --plant-config FILE        INI file          --plant-set SECTION.KEY=V        one key (repeatable)\n"
    "  --plant-events FILE        timed changes     --model TYPE, --seed N, --h1 CM, --h2 CM  (shortcuts)\n"
    "Both:\n"
    "  --period S                 time.period of both (default 0.01)\n"
    "  --time MODE                only lockstep (the default here): SIL has no wall-clock pacing\n"
    "  --duration S               controller time after which the run ends (time.duration; required > 0)\n"
    "Actions of hil run's scenario runner (at the first controller period whose time reaches T_S):\n"
    "  --kill-plant T_S           the plant stops answering (after its answer to that period's SYNC)\n"
    "  --command-setpoint T_S:CM  TANK_CONTROLLER_CMD SET_SETPOINT, as the runner sends it over LCM\n"
    "  --command-reset T_S        TANK_CONTROLLER_CMD RESET\n"
    "Outputs:\n"
    "  --lcm-log FILE             LCM event log of TANK_CONTROLLER_STATUS, TANK_PLANT_TRUTH, TANK_BUS_STATS\n"
    "                             (event time stamps are plant time in us, not wall clock)\n"
    "  --bus-log FILE             every frame in candump -L format, plant time as the time stamp\n"
    "  --status-records FILE      every TANK_CONTROLLER_STATUS, LCM-encoded (fingerprint first), back to "
    "back\n"
    "  --truth-records FILE       every TANK_PLANT_TRUTH likewise (what a study decodes: no event headers,\n"
    "                             channel names or bus statistics)\n"
    "  --quiet                    no controller log lines on stderr (the summary line stays)\n"
    "  --help                     this text\n"
    "\n"
    "Prints one line at the end: 'tank-sil: done: periods=N plant_s=T wall_s=W ratio=R ...'.\n"
    "Exit status: 0 done or stopped by SIGINT/SIGTERM; 1 runtime failure (plant model failure, the plant\n"
    "reaching its own time.duration, in-memory queue overflow, a log write failure); 2 bad usage,\n"
    "configuration, events or .fis file.\n";

typedef enum { ACTION_KILL_PLANT, ACTION_SETPOINT, ACTION_RESET } action_kind_t;

typedef struct {
    double t_s;
    action_kind_t kind;
    double setpoint_cm;
} action_t;

typedef struct {
    tank_cli_t ctrl_cli;
    tank_cli_t plant_cli;
    const char *ctrl_events;
    const char *plant_events;
    const char *lcm_log;
    const char *bus_log;
    const char *status_records;
    const char *truth_records;
    bool quiet;
    action_t actions[MAX_ACTIONS];
    size_t n_actions;
} sil_args_t;

typedef struct {
    sil_bus_t bus;
    size_t ctrl_port;
    size_t plant_port;
    struct can_frame ctrl_queue[QUEUE_FRAMES];
    struct can_frame plant_queue[QUEUE_FRAMES];
    bool overflow;
    tank_error_t bus_err;
    controller_node_t *node;
    plant_runner_t *runner;
    uint64_t clock_skip_us; /* wall time skipped by virtual lockstep timeouts */
    lcm_eventlog_t *lcm_log;
    FILE *bus_log;
    FILE *status_records; /* fully buffered: one write per RECORDS_BUF_SIZE */
    FILE *truth_records;
    uint64_t log_failures;
    bool quiet;
    unsigned char lcm_buf[LCM_BUF_SIZE];
    char lcm_log_buf[RECORDS_BUF_SIZE];
    char status_buf[RECORDS_BUF_SIZE];
    char truth_buf[RECORDS_BUF_SIZE];
} sil_app_t;

/* ---- the controller's clock: monotonic, moved on by the lockstep timeouts SIL does not wait for ---- */

static uint64_t sil_clock_now_us(void *user)
{
    const sil_app_t *app = user;
    return tank_clock_monotonic_now_us(NULL) + app->clock_skip_us;
}

/* ---- the bus ---- */

static void sil_tap(void *user, size_t port, const struct can_frame *frame)
{
    sil_app_t *app = user;
    if (app->bus_log == NULL) {
        return;
    }
    /* Time stamp: the sender's time (the plant's instant, or the controller's period). */
    const uint64_t t_us = port == app->ctrl_port ? app->node->t_us : plant_runner_time_us(app->runner);
    char data[2 * CAN_MAX_DLEN + 1];
    for (size_t i = 0; i < frame->can_dlc && i < CAN_MAX_DLEN; i++) {
        (void)snprintf(data + 2 * i, 3, "%02X", frame->data[i]);
    }
    data[2u * (frame->can_dlc < CAN_MAX_DLEN ? frame->can_dlc : CAN_MAX_DLEN)] = '\0';
    if (fprintf(app->bus_log, "(%llu.%06llu) sil0 %03X#%s\n", (unsigned long long)(t_us / 1000000u),
                (unsigned long long)(t_us % 1000000u), (unsigned)(frame->can_id & CAN_SFF_MASK), data) < 0) {
        app->log_failures++;
    }
}

static bool sil_send(sil_app_t *app, size_t port, const struct can_frame *frame)
{
    tank_error_t err;
    const sil_bus_status_t st = sil_bus_send(&app->bus, port, frame, &err);
    if (st == SIL_BUS_OK) {
        return true;
    }
    if (!app->overflow) {
        app->bus_err = err;
    }
    app->overflow = true;
    return false;
}

/* The in-memory queue never makes a sender wait: a full queue is an overflow that ends the run. */
static controller_node_bus_result_t sil_ctrl_send(void *user, const struct can_frame *frame,
                                                  unsigned max_waits, unsigned *waits)
{
    sil_app_t *app = user;
    (void)max_waits;
    *waits = 0;
    return sil_send(app, app->ctrl_port, frame) ? CONTROLLER_NODE_BUS_SENT : CONTROLLER_NODE_BUS_DROPPED;
}

static plant_bus_result_t sil_plant_send(void *user, const struct can_frame *frame)
{
    sil_app_t *app = user;
    return sil_send(app, app->plant_port, frame) ? PLANT_BUS_SENT : PLANT_BUS_DROPPED;
}

static void sil_plant_counters(void *user, plant_bus_counters_t *out)
{
    const sil_app_t *app = user;
    memset(out, 0, sizeof *out);
    out->rx_overflow = sil_bus_stats(&app->bus, app->plant_port)->overflows;
}

static void sil_ctrl_counters(void *user, can_bus_stats_t *out)
{
    const sil_app_t *app = user;
    memset(out, 0, sizeof *out);
    out->rx_overflow = sil_bus_stats(&app->bus, app->ctrl_port)->overflows;
}

/* ---- telemetry: the LCM event log ---- */

/* The encoded message in lcm_buf (n bytes, n <= 0: the encoding failed) into the event log and, when
 * records is not NULL, appended to it. */
static void sil_log_event(sil_app_t *app, const char *channel, int n, uint64_t t_us, FILE *records)
{
    if (n <= 0) {
        app->log_failures++;
        return;
    }
    if (records != NULL && fwrite(app->lcm_buf, 1, (size_t)n, records) != (size_t)n) {
        app->log_failures++;
    }
    if (app->lcm_log == NULL) {
        return;
    }
    lcm_eventlog_event_t ev = {
        .timestamp = (int64_t)t_us,
        .channellen = (int32_t)strlen(channel),
        .datalen = n,
        .channel = (char *)(uintptr_t)channel, /* the writer only reads it */
        .data = app->lcm_buf,
    };
    if (lcm_eventlog_write_event(app->lcm_log, &ev) != 0) {
        app->log_failures++;
    }
}

static void sil_ctrl_status(void *user, const tankhil_controller_status_t *msg)
{
    sil_app_t *app = user;
    sil_log_event(app, TANK_CHANNEL_CONTROLLER_STATUS,
                  tankhil_controller_status_t_encode(app->lcm_buf, 0, LCM_BUF_SIZE, msg),
                  (uint64_t)msg->utime, app->status_records);
}

static void sil_ctrl_bus_stats(void *user, const tankhil_bus_stats_t *msg)
{
    sil_app_t *app = user;
    sil_log_event(app, TANK_CHANNEL_BUS_STATS, tankhil_bus_stats_t_encode(app->lcm_buf, 0, LCM_BUF_SIZE, msg),
                  app->node->now_us, NULL);
}

static void sil_ctrl_log(void *user, const char *line)
{
    const sil_app_t *app = user;
    if (!app->quiet) {
        fprintf(stderr, "tank-controller: %s\n", line);
    }
}

static void sil_plant_truth(void *user, const tankhil_plant_truth_t *msg)
{
    sil_app_t *app = user;
    sil_log_event(app, TANK_CHANNEL_PLANT_TRUTH,
                  tankhil_plant_truth_t_encode(app->lcm_buf, 0, LCM_BUF_SIZE, msg), (uint64_t)msg->utime,
                  app->truth_records);
}

static void sil_plant_bus_stats(void *user, const tankhil_bus_stats_t *msg)
{
    sil_app_t *app = user;
    sil_log_event(app, TANK_CHANNEL_BUS_STATS, tankhil_bus_stats_t_encode(app->lcm_buf, 0, LCM_BUF_SIZE, msg),
                  plant_runner_time_us(app->runner), NULL);
}

/* ---- command line ---- */

enum {
    OPT_CTRL_CONFIG = 256,
    OPT_CTRL_SET,
    OPT_CTRL_EVENTS,
    OPT_ALGORITHM,
    OPT_SETPOINT,
    OPT_FIS,
    OPT_PLANT_CONFIG,
    OPT_PLANT_SET,
    OPT_PLANT_EVENTS,
    OPT_MODEL,
    OPT_SEED,
    OPT_H1,
    OPT_H2,
    OPT_PERIOD,
    OPT_TIME,
    OPT_DURATION,
    OPT_KILL_PLANT,
    OPT_COMMAND_SETPOINT,
    OPT_COMMAND_RESET,
    OPT_LCM_LOG,
    OPT_BUS_LOG,
    OPT_STATUS_RECORDS,
    OPT_TRUTH_RECORDS,
    OPT_QUIET,
    OPT_HELP,
};

/* clang-format off */
static const struct option sil_options[] = {
    {"controller-config", required_argument, NULL, OPT_CTRL_CONFIG},
    {"controller-set", required_argument, NULL, OPT_CTRL_SET},
    {"controller-events", required_argument, NULL, OPT_CTRL_EVENTS},
    {"algorithm", required_argument, NULL, OPT_ALGORITHM},
    {"setpoint", required_argument, NULL, OPT_SETPOINT},
    {"fis", required_argument, NULL, OPT_FIS},
    {"plant-config", required_argument, NULL, OPT_PLANT_CONFIG},
    {"plant-set", required_argument, NULL, OPT_PLANT_SET},
    {"plant-events", required_argument, NULL, OPT_PLANT_EVENTS},
    {"model", required_argument, NULL, OPT_MODEL},
    {"seed", required_argument, NULL, OPT_SEED},
    {"h1", required_argument, NULL, OPT_H1},
    {"h2", required_argument, NULL, OPT_H2},
    {"period", required_argument, NULL, OPT_PERIOD},
    {"time", required_argument, NULL, OPT_TIME},
    {"duration", required_argument, NULL, OPT_DURATION},
    {"kill-plant", required_argument, NULL, OPT_KILL_PLANT},
    {"command-setpoint", required_argument, NULL, OPT_COMMAND_SETPOINT},
    {"command-reset", required_argument, NULL, OPT_COMMAND_RESET},
    {"lcm-log", required_argument, NULL, OPT_LCM_LOG},
    {"bus-log", required_argument, NULL, OPT_BUS_LOG},
    {"status-records", required_argument, NULL, OPT_STATUS_RECORDS},
    {"truth-records", required_argument, NULL, OPT_TRUTH_RECORDS},
    {"quiet", no_argument, NULL, OPT_QUIET},
    {"help", no_argument, NULL, OPT_HELP},
    {NULL, 0, NULL, 0},
};
/* clang-format on */

/* The shortcuts of each process, with the process's own option names. */
static const tank_cli_shortcut_t ctrl_shortcuts[] = {
    {OPT_ALGORITHM, "--algorithm", "control", "algorithm"},
    {OPT_SETPOINT, "--setpoint", "setpoint", "h2"},
    {OPT_FIS, "--fis", "fuzzy", "fis"},
    {OPT_PERIOD, "--period", "time", "period"},
    {OPT_TIME, "--time", "time", "mode"},
    {OPT_DURATION, "--duration", "time", "duration"},
};
static const tank_cli_shortcut_t plant_shortcuts[] = {
    {OPT_MODEL, "--model", "model", "type"},    {OPT_SEED, "--seed", "run", "seed"},
    {OPT_H1, "--h1", "model", "h1_init"},       {OPT_H2, "--h2", "model", "h2_init"},
    {OPT_PERIOD, "--period", "time", "period"}, {OPT_TIME, "--time", "time", "mode"},
};

/* "T_S" (>= 0, finite) into *t_s; with value_cm != NULL "T_S:CM". */
static bool sil_parse_action(const char *opt, const char *text, double *t_s, double *value_cm)
{
    char *end = NULL;
    errno = 0;
    *t_s = strtod(text, &end);
    bool ok = end != text && errno == 0 && isfinite(*t_s) && *t_s >= 0.0;
    if (ok && value_cm != NULL) {
        ok = *end == ':';
        if (ok) {
            const char *v = end + 1;
            *value_cm = strtod(v, &end);
            ok = end != v && errno == 0 && isfinite(*value_cm);
        }
    }
    ok = ok && *end == '\0';
    if (!ok) {
        fprintf(stderr, PROG ": %s '%s': expected %s\n", opt, text,
                value_cm != NULL ? "T_S:CM (controller time >= 0 s, a setpoint in cm), e.g. 20:9.5"
                                 : "T_S (controller time, s, >= 0)");
    }
    return ok;
}

static bool sil_add_action(sil_args_t *a, const char *opt, const char *text, action_kind_t kind)
{
    if (a->n_actions >= MAX_ACTIONS) {
        fprintf(stderr, PROG ": %s: more than %d actions\n", opt, MAX_ACTIONS);
        return false;
    }
    action_t *x = &a->actions[a->n_actions];
    x->kind = kind;
    x->setpoint_cm = 0.0;
    if (!sil_parse_action(opt, text, &x->t_s, kind == ACTION_SETPOINT ? &x->setpoint_cm : NULL)) {
        return false;
    }
    a->n_actions++;
    return true;
}

static bool sil_add_shortcut(tank_cli_t *cli, const tank_cli_shortcut_t *table, size_t n, int opt,
                             const char *value, bool *matched)
{
    bool is_shortcut = false;
    tank_error_t err;
    if (tank_cli_add_shortcut(cli, table, n, opt, value, &is_shortcut, &err) != TANK_CLI_OK) {
        fprintf(stderr, PROG ": %s\n", err.message);
        return false;
    }
    *matched = *matched || is_shortcut;
    return true;
}

/* Returns -1 to go on, else the exit status. */
static int sil_parse_args(int argc, char **argv, sil_args_t *a)
{
    memset(a, 0, sizeof *a);
    tank_cli_init(&a->ctrl_cli);
    tank_cli_init(&a->plant_cli);
    /* SIL is lockstep: the mode of a config file is replaced; asking for another one is refused later. */
    tank_error_t err;
    if (tank_cli_add_set(&a->ctrl_cli, "time.mode=lockstep", &err) != TANK_CLI_OK ||
        tank_cli_add_set(&a->plant_cli, "time.mode=lockstep", &err) != TANK_CLI_OK ||
        tank_cli_add_set(&a->plant_cli, "time.duration=0", &err) != TANK_CLI_OK) {
        fprintf(stderr, PROG ": %s\n", err.message);
        return EXIT_USAGE;
    }
    opterr = 0;
    int opt;
    while ((opt = getopt_long(argc, argv, ":", sil_options, NULL)) != -1) {
        tank_cli_status_t added = TANK_CLI_OK;
        switch (opt) {
        case OPT_CTRL_CONFIG:
            a->ctrl_cli.config_path = optarg;
            continue;
        case OPT_PLANT_CONFIG:
            a->plant_cli.config_path = optarg;
            continue;
        case OPT_CTRL_EVENTS:
            a->ctrl_events = optarg;
            continue;
        case OPT_PLANT_EVENTS:
            a->plant_events = optarg;
            continue;
        case OPT_CTRL_SET:
            added = tank_cli_add_set(&a->ctrl_cli, optarg, &err);
            break;
        case OPT_PLANT_SET:
            added = tank_cli_add_set(&a->plant_cli, optarg, &err);
            break;
        case OPT_KILL_PLANT:
            if (!sil_add_action(a, "--kill-plant", optarg, ACTION_KILL_PLANT)) {
                return EXIT_USAGE;
            }
            continue;
        case OPT_COMMAND_SETPOINT:
            if (!sil_add_action(a, "--command-setpoint", optarg, ACTION_SETPOINT)) {
                return EXIT_USAGE;
            }
            continue;
        case OPT_COMMAND_RESET:
            if (!sil_add_action(a, "--command-reset", optarg, ACTION_RESET)) {
                return EXIT_USAGE;
            }
            continue;
        case OPT_LCM_LOG:
            a->lcm_log = optarg;
            continue;
        case OPT_BUS_LOG:
            a->bus_log = optarg;
            continue;
        case OPT_STATUS_RECORDS:
            a->status_records = optarg;
            continue;
        case OPT_TRUTH_RECORDS:
            a->truth_records = optarg;
            continue;
        case OPT_QUIET:
            a->quiet = true;
            continue;
        case OPT_HELP:
            fputs(usage_text, stdout);
            return 0;
        case ':':
            fprintf(stderr, PROG ": option '%s' needs a value; see " PROG " --help\n", argv[optind - 1]);
            return EXIT_USAGE;
        case '?':
            fprintf(stderr, PROG ": unknown option '%s'; see " PROG " --help\n", argv[optind - 1]);
            return EXIT_USAGE;
        default: {
            bool matched = false;
            if (!sil_add_shortcut(&a->ctrl_cli, ctrl_shortcuts,
                                  sizeof ctrl_shortcuts / sizeof ctrl_shortcuts[0], opt, optarg, &matched) ||
                !sil_add_shortcut(&a->plant_cli, plant_shortcuts,
                                  sizeof plant_shortcuts / sizeof plant_shortcuts[0], opt, optarg,
                                  &matched)) {
                return EXIT_USAGE;
            }
            if (!matched) {
                fprintf(stderr, PROG ": internal error: option %d has no handler\n", opt);
                return EXIT_USAGE;
            }
            continue;
        }
        }
        if (added != TANK_CLI_OK) {
            fprintf(stderr, PROG ": %s\n", err.message);
            return EXIT_USAGE;
        }
    }
    if (optind < argc) {
        fprintf(stderr, PROG ": unexpected argument '%s'; see " PROG " --help\n", argv[optind]);
        return EXIT_USAGE;
    }
    /* In time order; actions at the same time keep their command-line order (insertion sort is stable). */
    for (size_t i = 1; i < a->n_actions; i++) {
        const action_t x = a->actions[i];
        size_t j = i;
        while (j > 0 && a->actions[j - 1].t_s > x.t_s) {
            a->actions[j] = a->actions[j - 1];
            j--;
        }
        a->actions[j] = x;
    }
    return -1;
}

/* ---- configuration ---- */

static void sil_report(const char *who, const tank_error_t *err)
{
    char text[TANK_ERROR_MESSAGE_MAX + TANK_ERROR_FILE_MAX + 16];
    fprintf(stderr, PROG ": %s: %s\n", who, tank_error_format(err, text, sizeof text));
}

static bool sil_configure(const sil_args_t *a, controller_config_t *ccfg, plant_config_t *pcfg)
{
    tank_error_t err;
    if (controller_config_defaults(ccfg, &err) != TANK_CONFIG_OK ||
        tank_cli_configure(&a->ctrl_cli, controller_config_schema(), ccfg, &err) != TANK_CONFIG_OK ||
        controller_config_check(ccfg, &err) != CONTROLLER_CONFIG_OK) {
        sil_report("controller", &err);
        return false;
    }
    if (plant_config_defaults(pcfg, &err) != TANK_CONFIG_OK ||
        tank_cli_configure(&a->plant_cli, plant_config_schema(), pcfg, &err) != TANK_CONFIG_OK ||
        plant_config_check(pcfg, &err) != TANK_CONFIG_OK) {
        sil_report("plant", &err);
        return false;
    }
    if (ccfg->time.mode != CONTROLLER_TIME_LOCKSTEP || pcfg->time.mode != PLANT_TIME_LOCKSTEP) {
        fprintf(stderr,
                PROG ": time.mode of the %s is not lockstep: SIL runs in lockstep only (realtime and scaled "
                     "need the wall clock of two processes: use hil run without --sil)\n",
                ccfg->time.mode != CONTROLLER_TIME_LOCKSTEP ? "controller" : "plant");
        return false;
    }
    if (!(ccfg->time.duration_s > 0.0)) {
        fprintf(stderr,
                PROG ": time.duration of the controller is 0 (until a signal): give --duration S > 0\n");
        return false;
    }
    return true;
}

static bool sil_load_events(const char *path, const tank_config_schema_t *schema,
                            tank_config_events_t *events, tank_config_event_t *storage, const char *who)
{
    tank_config_events_init(events, storage, MAX_EVENTS);
    tank_error_t err;
    if (path != NULL && tank_config_events_load_file(events, schema, path, &err) != TANK_CONFIG_OK) {
        sil_report(who, &err);
        return false;
    }
    return true;
}

/* ---- the lockstep loop ---- */

typedef struct {
    bool plant_alive;
    bool plant_failed; /* model failure or plant time.duration: the run stops (exit 1) */
    size_t next_action;
    uint64_t periods;
    uint64_t virtual_timeouts;
} sil_run_t;

/* The plant takes what the controller sent; false when it stopped (message printed). */
static bool sil_plant_drain(sil_app_t *app, sil_run_t *run)
{
    struct can_frame frame;
    while (sil_bus_recv(&app->bus, app->plant_port, &frame)) {
        if (!run->plant_alive) {
            continue;
        }
        tank_error_t err;
        const plant_runner_status_t st = plant_runner_on_frame(app->runner, &frame, &err);
        if (st == PLANT_RUNNER_DIED) {
            /* run.die: as tank-plant _exits with 137, the plant just stops; the controller finds out. */
            fprintf(stderr, "tank-plant: %s\n", err.message);
            run->plant_alive = false;
            continue;
        }
        if (st != PLANT_RUNNER_OK) {
            fprintf(stderr, "tank-plant: %s\n", err.message);
            run->plant_alive = false;
            run->plant_failed = true;
            return false;
        }
        if (plant_runner_done(app->runner)) {
            /* As tank-plant exits at its time.duration: hil run calls that an unexpected stop. */
            fprintf(stderr, PROG ": the plant reached its time.duration at plant time %.3f s and stopped\n",
                    (double)plant_runner_time_us(app->runner) / 1e6);
            run->plant_alive = false;
            run->plant_failed = true;
            return false;
        }
    }
    return true;
}

static void sil_ctrl_drain(sil_app_t *app)
{
    struct can_frame frame;
    while (sil_bus_recv(&app->bus, app->ctrl_port, &frame)) {
        controller_node_on_frame(app->node, &frame);
    }
}

/* The runner's actions due at the period of controller time t_us (hil run: at the first status reaching
 * them). Kills act at once; commands go in *due for after the plant's answer. */
static size_t sil_due_actions(const sil_args_t *a, sil_run_t *run, uint64_t t_us, const action_t **due,
                              size_t cap)
{
    size_t n = 0;
    while (run->next_action < a->n_actions && a->actions[run->next_action].t_s <= (double)t_us / 1e6 + 1e-9) {
        const action_t *x = &a->actions[run->next_action++];
        if (x->kind == ACTION_KILL_PLANT) {
            if (run->plant_alive) {
                fprintf(stderr, PROG ": plant killed by the scenario at controller time %.2f s\n",
                        (double)t_us / 1e6);
            }
            run->plant_alive = false;
        } else if (n < cap) {
            due[n++] = x;
        }
    }
    return n;
}

static void sil_command(sil_app_t *app, const action_t *x, uint64_t t_us)
{
    tankhil_controller_command_t msg;
    memset(&msg, 0, sizeof msg);
    msg.utime = (int64_t)t_us;
    msg.command = x->kind == ACTION_SETPOINT ? TANKHIL_CONTROLLER_COMMAND_T_SET_SETPOINT
                                             : TANKHIL_CONTROLLER_COMMAND_T_RESET;
    msg.setpoint_cm = x->setpoint_cm;
    controller_node_lcm_command(app->node, &msg);
}

/* Returns the exit status. */
static int sil_loop(sil_app_t *app, const sil_args_t *a, sil_run_t *run)
{
    int rc = 0;
    while (!tank_cli_stop_requested() && !controller_node_done(app->node)) {
        const uint64_t t_us = app->node->t_us;
        if (controller_node_period(app->node) != CONTROLLER_NODE_OK || app->overflow) {
            rc = EXIT_RUNTIME;
            break;
        }
        run->periods++;
        if (!sil_plant_drain(app, run) || app->overflow) {
            rc = EXIT_RUNTIME;
            break;
        }
        const action_t *due[MAX_ACTIONS];
        const size_t n_due = sil_due_actions(a, run, t_us, due, MAX_ACTIONS);
        sil_ctrl_drain(app);
        for (size_t i = 0; i < n_due; i++) {
            sil_command(app, due[i], app->node->now_us);
        }
        for (int k = 0;; k++) {
            controller_node_wait_t w;
            controller_node_wait(app->node, &w);
            if (w.ready) {
                break;
            }
            if (k >= MAX_WAITS) {
                fprintf(stderr, PROG ": internal error: the controller's period never completes\n");
                return EXIT_RUNTIME;
            }
            /* No PUMP_FB will come: jump to the end of the lockstep timeout instead of waiting for it. */
            app->clock_skip_us += (uint64_t)w.timeout_ms * 1000u;
            run->virtual_timeouts++;
        }
    }
    const char *why = tank_cli_stop_requested() ? "signal" : (rc != 0 ? "fault" : "duration reached");
    controller_node_shutdown(app->node, why);
    /* tank-plant receives the final PUMP_CMD too (and answers nothing). */
    if (rc == 0 && !sil_plant_drain(app, run)) {
        rc = EXIT_RUNTIME;
    }
    if (app->overflow) {
        fprintf(stderr, PROG ": %s\n", app->bus_err.message);
        rc = EXIT_RUNTIME;
    }
    return rc;
}

/* Opens the outputs, wires the bus, initialises both nodes and runs. Memory is the caller's. */
static int sil_start(sil_app_t *app, const sil_args_t *a, const controller_config_t *ccfg,
                     const plant_config_t *pcfg, const fuzzy_config_t *fis, tank_config_events_t *cev,
                     tank_config_events_t *pev)
{
    tank_error_t err;
    sil_bus_init(&app->bus, a->bus_log != NULL ? sil_tap : NULL, app);
    canid_t ctrl_ids[CONTROLLER_NODE_RX_STREAMS];
    const size_t n_ctrl = controller_node_rx_ids(ctrl_ids, CONTROLLER_NODE_RX_STREAMS);
    static const canid_t plant_ids[] = {TANK_RIG_SYNC_FRAME_ID, TANK_RIG_PUMP_CMD_FRAME_ID};
    if (sil_bus_attach(&app->bus, "controller", app->ctrl_queue, QUEUE_FRAMES, ctrl_ids, n_ctrl,
                       &app->ctrl_port, &err) != SIL_BUS_OK ||
        sil_bus_attach(&app->bus, "plant", app->plant_queue, QUEUE_FRAMES, plant_ids,
                       sizeof plant_ids / sizeof plant_ids[0], &app->plant_port, &err) != SIL_BUS_OK) {
        fprintf(stderr, PROG ": %s\n", err.message);
        return EXIT_RUNTIME;
    }
    const bool logging = app->lcm_log != NULL;
    const plant_runner_config_t prc = {
        .config = pcfg,
        .bus = {.send = sil_plant_send, .counters = sil_plant_counters, .user = app},
        .telemetry = {.truth = logging || app->truth_records != NULL ? sil_plant_truth : NULL,
                      .bus_stats = logging ? sil_plant_bus_stats : NULL,
                      .user = app},
        .clock = {.now_us = sil_clock_now_us, .user = app},
        .events = pev,
    };
    if (plant_runner_init(app->runner, &prc, &err) != PLANT_RUNNER_OK) {
        sil_report("plant", &err);
        return EXIT_USAGE;
    }
    const controller_node_config_t ncfg = {
        .config = ccfg,
        .fis = fis,
        .bus = {.send = sil_ctrl_send, .counters = sil_ctrl_counters, .user = app},
        .telemetry = {.status = logging || app->status_records != NULL ? sil_ctrl_status : NULL,
                      .bus_stats = logging ? sil_ctrl_bus_stats : NULL,
                      .log = sil_ctrl_log,
                      .user = app},
        .clock = {.now_us = sil_clock_now_us, .user = app},
        .events = cev,
        .iface = "sil0",
        /* The in-memory bus is a virtual one: simulated time is what SIL is, and remote commands (the
         * runner's timed setpoints and resets) follow remote.* = auto as on vcan. */
        .virtual_bus = true,
    };
    if (controller_node_init(app->node, &ncfg, &err) != CONTROLLER_NODE_OK) {
        sil_report("controller", &err);
        return EXIT_USAGE;
    }
    sil_run_t run = {.plant_alive = true};
    if (plant_runner_start(app->runner, &err) != PLANT_RUNNER_OK) {
        sil_report("plant", &err);
        return EXIT_RUNTIME;
    }
    /* hil run starts the controller after the plant: its socket does not exist at the plant's instant 0. */
    (void)sil_bus_discard(&app->bus, app->ctrl_port);
    controller_node_start(app->node);
    const uint64_t w0 = tank_clock_monotonic_now_us(NULL);
    int rc = sil_loop(app, a, &run);
    const double wall_s = (double)(tank_clock_monotonic_now_us(NULL) - w0) / 1e6;
    const double plant_s = (double)plant_runner_time_us(app->runner) / 1e6;
    const sil_bus_port_stats_t *cs = sil_bus_stats(&app->bus, app->ctrl_port);
    const sil_bus_port_stats_t *ps = sil_bus_stats(&app->bus, app->plant_port);
    fprintf(stderr,
            PROG ": done: periods=%llu plant_s=%.3f wall_s=%.6f ratio=%.1f frames_to_plant=%llu "
                 "frames_to_controller=%llu lockstep_timeouts=%llu\n",
            (unsigned long long)run.periods, plant_s, wall_s, wall_s > 0.0 ? plant_s / wall_s : 0.0,
            (unsigned long long)ps->queued, (unsigned long long)cs->queued,
            (unsigned long long)run.virtual_timeouts);
    if (app->log_failures > 0) {
        fprintf(stderr, PROG ": %llu log records could not be encoded or written\n",
                (unsigned long long)app->log_failures);
        rc = EXIT_RUNTIME;
    }
    return rc != 0 ? rc : (run.plant_failed ? EXIT_RUNTIME : 0);
}

/* Opens a records file (path NULL: none) with buf as its stdio buffer; false with a message if it cannot. */
static bool sil_open_records(const char *opt, const char *path, FILE **out, char *buf)
{
    *out = NULL;
    if (path == NULL) {
        return true;
    }
    if ((*out = fopen(path, "wb")) == NULL) {
        fprintf(stderr, PROG ": %s '%s': cannot create: %s\n", opt, path, strerror(errno));
        return false;
    }
    if (setvbuf(*out, buf, _IOFBF, RECORDS_BUF_SIZE) != 0) {
        fprintf(stderr, PROG ": %s '%s': cannot set its buffer\n", opt, path);
        return false;
    }
    return true;
}

static bool sil_close_records(const char *opt, const char *path, FILE **f)
{
    const bool ok = *f == NULL || fclose(*f) == 0;
    if (!ok) {
        fprintf(stderr, PROG ": %s '%s': write failed: %s\n", opt, path, strerror(errno));
    }
    *f = NULL;
    return ok;
}

static int sil_main(const sil_args_t *a, const controller_config_t *ccfg, const plant_config_t *pcfg,
                    sil_app_t *app, fuzzy_config_t *fis, tank_config_event_t *cstore,
                    tank_config_event_t *pstore)
{
    tank_error_t err;
    tank_config_events_t cev;
    tank_config_events_t pev;
    if (!sil_load_events(a->ctrl_events, controller_config_schema(), &cev, cstore, "controller") ||
        !sil_load_events(a->plant_events, plant_config_schema(), &pev, pstore, "plant")) {
        return EXIT_USAGE;
    }
    if (controller_config_load_fis(ccfg, TANK_SOURCE_DIR, fis, &err) != FIS_OK) {
        fprintf(stderr, PROG ": controller: %s\n", err.message);
        return EXIT_USAGE;
    }
    if (tank_cli_catch_stop_signals(&err) != TANK_CLI_OK) {
        fprintf(stderr, PROG ": %s\n", err.message);
        return EXIT_RUNTIME;
    }
    if (a->lcm_log != NULL && (app->lcm_log = lcm_eventlog_create(a->lcm_log, "w")) == NULL) {
        fprintf(stderr, PROG ": --lcm-log '%s': cannot create: %s\n", a->lcm_log, strerror(errno));
        return EXIT_USAGE;
    }
    /* The event log's stream (a public member): a large buffer, few writes (nothing is written yet). */
    if (app->lcm_log != NULL && setvbuf(app->lcm_log->f, app->lcm_log_buf, _IOFBF, RECORDS_BUF_SIZE) != 0) {
        fprintf(stderr, PROG ": --lcm-log '%s': cannot set its buffer\n", a->lcm_log);
        return EXIT_USAGE;
    }
    if (a->bus_log != NULL && (app->bus_log = fopen(a->bus_log, "w")) == NULL) {
        fprintf(stderr, PROG ": --bus-log '%s': cannot create: %s\n", a->bus_log, strerror(errno));
        return EXIT_USAGE;
    }
    if (!sil_open_records("--status-records", a->status_records, &app->status_records, app->status_buf) ||
        !sil_open_records("--truth-records", a->truth_records, &app->truth_records, app->truth_buf)) {
        return EXIT_USAGE;
    }
    int rc = sil_start(app, a, ccfg, pcfg, fis, &cev, &pev);
    plant_runner_destroy(app->runner);
    if (app->bus_log != NULL && fclose(app->bus_log) != 0) {
        fprintf(stderr, PROG ": --bus-log '%s': write failed: %s\n", a->bus_log, strerror(errno));
        rc = EXIT_RUNTIME;
    }
    app->bus_log = NULL;
    if (!sil_close_records("--status-records", a->status_records, &app->status_records) ||
        !sil_close_records("--truth-records", a->truth_records, &app->truth_records)) {
        rc = EXIT_RUNTIME;
    }
    return rc;
}

int main(int argc, char **argv)
{
    static sil_args_t args;
    const int parsed = sil_parse_args(argc, argv, &args);
    if (parsed >= 0) {
        return parsed;
    }
    static controller_config_t ccfg;
    static plant_config_t pcfg;
    if (!sil_configure(&args, &ccfg, &pcfg)) {
        return EXIT_USAGE;
    }
    sil_app_t *app = calloc(1, sizeof *app);
    fuzzy_config_t *fis = calloc(1, sizeof *fis);
    tank_config_event_t *cstore = calloc(MAX_EVENTS, sizeof *cstore);
    tank_config_event_t *pstore = calloc(MAX_EVENTS, sizeof *pstore);
    int rc = EXIT_RUNTIME;
    if (app == NULL || fis == NULL || cstore == NULL || pstore == NULL ||
        (app->node = calloc(1, sizeof *app->node)) == NULL ||
        (app->runner = calloc(1, sizeof *app->runner)) == NULL) {
        fprintf(stderr, PROG ": out of memory\n");
    } else {
        app->quiet = args.quiet;
        rc = sil_main(&args, &ccfg, &pcfg, app, fis, cstore, pstore);
    }
    if (app != NULL) {
        if (app->lcm_log != NULL) {
            lcm_eventlog_destroy(app->lcm_log);
        }
        free(app->node);
        free(app->runner);
    }
    free(app);
    free(fis);
    free(cstore);
    free(pstore);
    return rc;
}
