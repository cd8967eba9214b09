/*
 * tank-plant: the emulated rig (pump drive, two level sensors, the water between them) on a CAN bus, or
 * the model alone (`simulate`). Wiring only: options -> plant_config, SocketCAN -> plant_runner, LCM,
 * one poll loop, clean shutdown on SIGINT/SIGTERM/SIGHUP (tank_cli). Exit status: 0 done or stopped by a
 * signal, 1 runtime fault (CVODE failure, bus gone, LCM unusable), 2 bad usage, configuration, events file
 * or a CAN interface that cannot be opened.
 */
#include <errno.h>
#include <getopt.h>
#include <lcm/lcm.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "can_bus.h"
#include "plant_config.h"
#include "plant_linearize.h"
#include "plant_runner.h"
#include "plant_simulate.h"
#include "tank_channels.h"
#include "tank_cli.h"
#include "tank_clock.h"
#include "tank_config.h"
#include "tank_rig.h"
#include "tank_config_events.h"
#include "tank_config_print.h"

#define PLANT_EXIT_OK 0
#define PLANT_EXIT_RUNTIME 1
#define PLANT_EXIT_USAGE 2
/* run.die: the status a shell reports for a process killed by SIGKILL (128 + 9). */
#define PLANT_EXIT_DIED 137
#define PLANT_MAX_EVENTS 4096
/* LCM channels (docs/contracts.md). */

static const char plant_usage[] =
    "Usage: tank-plant [run] [OPTIONS]\n"
    "       tank-plant simulate --input CMDS.csv --output STATES.csv [--h1 CM] [--h2 CM] [--config FILE]\n"
    "                           [--set SECTION.KEY=VALUE]... [--events FILE] [--stats]\n"
    "       tank-plant linearize --h2 CM [--json] [--config FILE] [--set SECTION.KEY=VALUE]...\n"
    "\n"
    "Emulates the coupled-tank rig on a CAN bus: the pump drive (PUMP_CMD -> PUMP_FB, watchdog), the level\n"
    "sensors LEVEL1/LEVEL2 (noise, quantisation, offset, gain, delay, faults) and the water (CVODE).\n"
    "`simulate` runs the model alone on a command file (header t,q_cmd) and writes one row per sample "
    "period.\n"
    "\n"
    "Options (run):\n"
    "  --config FILE        INI configuration (keys: tank-plant --help-config, docs/config-plant.md)\n"
    "  --set SECTION.KEY=V  override one key (repeatable; applied after --config, in order)\n"
    "  --iface NAME         CAN interface (can.iface, default vcan0)\n"
    "  --lcm-url URL        LCM URL (lcm.url, default udpm://239.255.76.67:7667?ttl=0)\n"
    "  --time MODE          realtime | scaled | lockstep (time.mode)\n"
    "  --scale K            speed-up of the scaled mode (time.scale)\n"
    "  --period S           plant sample period in s (time.period)\n"
    "  --duration S         plant time after which to exit, 0 = until a signal (time.duration)\n"
    "  --events FILE        timed run-time changes: lines 'T_S SECTION.KEY VALUE' (docs/plant.md)\n"
    "  --model TYPE         nonlinear | linear (model.type)\n"
    "  --seed N             seed of the sensors' noise (run.seed)\n"
    "  --h1 CM, --h2 CM     initial levels (model.h1_init, model.h2_init)\n"
    "  --print-config       print the effective configuration as INI and exit\n"
    "  --help-config[=json] print the key reference (Markdown, or JSON for tools) and exit\n"
    "  --help               this text\n"
    "Options (simulate): --input FILE, --output FILE ('-' = stdout), --h1, --h2, --config, --set, --model,\n"
    "  --period, --events (model keys only); the CSV formats are described in docs/plant.md.\n"
    "  --stats              at the end print the CVODE statistics (steps, RHS/Jacobian evaluations,\n"
    "                       failures, restarts, events) as one line 'cvode key=value ...' on stderr\n"
    "Options (linearize): the nonlinear model (model.* keys) linearised at the steady state of\n"
    "  tank-2 level --h2 CM (H1 = H2 (1 + (a2/a3)^2), no disturbance flow): A, B, C, D, the transfer\n"
    "  functions q_cmd -> H2, q_cmd -> H1 (with the pump lag) and qd2 -> H2, poles and gains;\n"
    "  --json prints one JSON object instead (schema in docs/plant.md).\n"
    "\n"
    "Exit status: 0 finished or stopped by SIGINT/SIGTERM/SIGHUP, 1 runtime fault (CVODE failure, bus gone,\n"
    "LCM), 2 bad usage, configuration or events file, or a CAN interface that cannot be opened.\n";

typedef struct {
    bool simulate;
    bool linearize;
    bool json;      /* linearize --json */
    bool h2_given;  /* linearize needs --h2 */
    tank_cli_t cli; /* --config, --set and the shortcuts */
    const char *events_path;
    const char *input_path;
    const char *output_path;
    bool print_config;
    bool print_stats; /* simulate --stats */
} plant_args_t;

enum {
    OPT_CONFIG = 256,
    OPT_SET,
    OPT_IFACE,
    OPT_LCM_URL,
    OPT_TIME,
    OPT_SCALE,
    OPT_PERIOD,
    OPT_DURATION,
    OPT_EVENTS,
    OPT_MODEL,
    OPT_SEED,
    OPT_H1,
    OPT_H2,
    OPT_INPUT,
    OPT_OUTPUT,
    OPT_PRINT_CONFIG,
    OPT_STATS,
    OPT_HELP_CONFIG,
    OPT_HELP,
    OPT_JSON,
};

/* Two per line; clang-format would put one per line above 20 entries. */
/* clang-format off */
static const struct option plant_options[] = {
    {"config", required_argument, NULL, OPT_CONFIG}, {"set", required_argument, NULL, OPT_SET},
    {"iface", required_argument, NULL, OPT_IFACE},   {"lcm-url", required_argument, NULL, OPT_LCM_URL},
    {"time", required_argument, NULL, OPT_TIME},     {"scale", required_argument, NULL, OPT_SCALE},
    {"period", required_argument, NULL, OPT_PERIOD}, {"duration", required_argument, NULL, OPT_DURATION},
    {"events", required_argument, NULL, OPT_EVENTS}, {"model", required_argument, NULL, OPT_MODEL},
    {"seed", required_argument, NULL, OPT_SEED},     {"h1", required_argument, NULL, OPT_H1},
    {"h2", required_argument, NULL, OPT_H2},         {"input", required_argument, NULL, OPT_INPUT},
    {"output", required_argument, NULL, OPT_OUTPUT}, {"print-config", no_argument, NULL, OPT_PRINT_CONFIG},
    {"stats", no_argument, NULL, OPT_STATS},         {"help-config", optional_argument, NULL, OPT_HELP_CONFIG},
    {"help", no_argument, NULL, OPT_HELP},           {"json", no_argument, NULL, OPT_JSON},
    {NULL, 0, NULL, 0},
};
/* clang-format on */

/* Options that are shortcuts for one key. */
/* One line on stderr: "PREFIX: FILE:LINE: message" (tank_error_format). */
static void plant_report(const char *prefix, const tank_error_t *err)
{
    char text[TANK_ERROR_MESSAGE_MAX + TANK_ERROR_FILE_MAX + 16];
    fprintf(stderr, "%s: %s\n", prefix, tank_error_format(err, text, sizeof(text)));
}

static const tank_cli_shortcut_t plant_shortcuts[] = {
    {OPT_IFACE, "--iface", "can", "iface"},     {OPT_LCM_URL, "--lcm-url", "lcm", "url"},
    {OPT_TIME, "--time", "time", "mode"},       {OPT_SCALE, "--scale", "time", "scale"},
    {OPT_PERIOD, "--period", "time", "period"}, {OPT_DURATION, "--duration", "time", "duration"},
    {OPT_MODEL, "--model", "model", "type"},    {OPT_SEED, "--seed", "run", "seed"},
    {OPT_H1, "--h1", "model", "h1_init"},       {OPT_H2, "--h2", "model", "h2_init"},
};

/* Returns -1 to go on, else the exit status. */
static int plant_parse_args(int argc, char **argv, plant_args_t *args)
{
    memset(args, 0, sizeof(*args));
    tank_cli_init(&args->cli);
    int first = 1;
    if (argc > 1 && strcmp(argv[1], "simulate") == 0) {
        args->simulate = true;
        first = 2;
    } else if (argc > 1 && strcmp(argv[1], "linearize") == 0) {
        args->linearize = true;
        first = 2;
    } else if (argc > 1 && strcmp(argv[1], "run") == 0) {
        first = 2;
    }
    /* getopt_long starts at optind; the subcommand word is skipped by pointing past it. */
    optind = first;
    opterr = 0;
    int opt;
    while ((opt = getopt_long(argc, argv, ":", plant_options, NULL)) != -1) {
        tank_error_t err;
        tank_cli_status_t added = TANK_CLI_OK;
        bool is_shortcut = false;
        switch (opt) {
        case OPT_CONFIG:
            args->cli.config_path = optarg;
            break;
        case OPT_EVENTS:
            args->events_path = optarg;
            break;
        case OPT_INPUT:
            args->input_path = optarg;
            break;
        case OPT_OUTPUT:
            args->output_path = optarg;
            break;
        case OPT_PRINT_CONFIG:
            args->print_config = true;
            break;
        case OPT_STATS:
            args->print_stats = true;
            break;
        case OPT_JSON:
            args->json = true;
            break;
        case OPT_HELP:
            fputs(plant_usage, stdout);
            return PLANT_EXIT_OK;
        case OPT_HELP_CONFIG:
            /* 0, 1 (write error) or 2 (unknown format): the same codes as PLANT_EXIT_*. */
            return tank_config_print_help(plant_config_schema(), optarg, stdout);
        case ':':
            fprintf(stderr, "tank-plant: option '%s' needs a value; see tank-plant --help\n",
                    argv[optind - 1]);
            return PLANT_EXIT_USAGE;
        case '?':
            fprintf(stderr, "tank-plant: unknown option '%s'; see tank-plant --help\n", argv[optind - 1]);
            return PLANT_EXIT_USAGE;
        case OPT_SET:
            added = tank_cli_add_set(&args->cli, optarg, &err);
            break;
        default:
            args->h2_given = args->h2_given || opt == OPT_H2;
            /* getopt_long returns only the options of plant_options: every other value is a shortcut. */
            added = tank_cli_add_shortcut(&args->cli, plant_shortcuts,
                                          sizeof(plant_shortcuts) / sizeof(plant_shortcuts[0]), opt, optarg,
                                          &is_shortcut, &err);
            break;
        }
        if (added != TANK_CLI_OK) {
            plant_report("tank-plant", &err);
            return PLANT_EXIT_USAGE;
        }
    }
    if (optind < argc) {
        fprintf(stderr, "tank-plant: unexpected argument '%s'; see tank-plant --help\n", argv[optind]);
        return PLANT_EXIT_USAGE;
    }
    if (args->simulate && (args->input_path == NULL || args->output_path == NULL)) {
        fprintf(stderr, "tank-plant simulate: --input CMDS.csv and --output STATES.csv are required\n");
        return PLANT_EXIT_USAGE;
    }
    if (args->linearize && !args->h2_given) {
        fprintf(stderr,
                "tank-plant linearize: --h2 CM (the tank-2 level of the operating point) is required\n");
        return PLANT_EXIT_USAGE;
    }
    if (!args->linearize && args->json) {
        fprintf(stderr, "tank-plant: --json belongs to 'tank-plant linearize'\n");
        return PLANT_EXIT_USAGE;
    }
    if (!args->simulate && (args->input_path != NULL || args->output_path != NULL || args->print_stats)) {
        fprintf(stderr, "tank-plant: --input/--output/--stats belong to 'tank-plant simulate'\n");
        return PLANT_EXIT_USAGE;
    }
    return -1;
}

/* Defaults, then the file, then the overrides in command-line order, then the cross-key checks. */
static bool plant_load_config(const plant_args_t *args, plant_config_t *cfg)
{
    const tank_config_schema_t *schema = plant_config_schema();
    tank_error_t err;
    if (plant_config_defaults(cfg, &err) != TANK_CONFIG_OK) {
        plant_report("tank-plant: internal key table error", &err);
        return false;
    }
    if (tank_cli_configure(&args->cli, schema, cfg, &err) != TANK_CONFIG_OK ||
        plant_config_check(cfg, &err) != TANK_CONFIG_OK) {
        plant_report("tank-plant", &err);
        return false;
    }
    return true;
}

/* Loads --events (if given) into freshly allocated storage. Returns false after printing the error. */
static bool plant_load_events(const char *path, tank_config_events_t *events, tank_config_event_t **storage)
{
    *storage = calloc(PLANT_MAX_EVENTS, sizeof(**storage));
    if (*storage == NULL) {
        fprintf(stderr, "tank-plant: out of memory\n");
        return false;
    }
    tank_config_events_init(events, *storage, PLANT_MAX_EVENTS);
    tank_error_t err;
    if (path != NULL &&
        tank_config_events_load_file(events, plant_config_schema(), path, &err) != TANK_CONFIG_OK) {
        plant_report("tank-plant", &err);
        return false;
    }
    return true;
}

/* One line that scripts (bench/plant/run_bench.py) parse: "cvode key=value ...". */
static void plant_print_stats(const tank_model_stats_t *s)
{
    fprintf(stderr,
            "cvode advances=%llu steps=%llu rhs_evals=%llu jac_evals=%llu err_test_fails=%llu "
            "nonlin_iters=%llu nonlin_conv_fails=%llu root_fn_evals=%llu reinits=%llu overflow_events=%llu "
            "dry_events=%llu mode_leave_events=%llu\n",
            (unsigned long long)s->advances, (unsigned long long)s->steps, (unsigned long long)s->rhs_evals,
            (unsigned long long)s->jac_evals, (unsigned long long)s->err_test_fails,
            (unsigned long long)s->nonlin_iters, (unsigned long long)s->nonlin_conv_fails,
            (unsigned long long)s->root_fn_evals, (unsigned long long)s->reinits,
            (unsigned long long)(s->overflow_events[0] + s->overflow_events[1]),
            (unsigned long long)(s->dry_events[0] + s->dry_events[1]),
            (unsigned long long)s->mode_leave_events);
}

static int plant_simulate_file(const plant_args_t *args, const plant_config_t *cfg,
                               tank_config_events_t *events)
{
    FILE *in = fopen(args->input_path, "r");
    if (in == NULL) {
        fprintf(stderr, "tank-plant simulate: cannot open input '%s': %s\n", args->input_path,
                strerror(errno));
        return PLANT_EXIT_USAGE;
    }
    const bool to_stdout = strcmp(args->output_path, "-") == 0;
    FILE *out = to_stdout ? stdout : fopen(args->output_path, "w");
    if (out == NULL) {
        fprintf(stderr, "tank-plant simulate: cannot create output '%s': %s\n", args->output_path,
                strerror(errno));
        (void)fclose(in); /* read only: nothing to lose if it fails */
        return PLANT_EXIT_USAGE;
    }
    tank_error_t err;
    tank_model_stats_t stats;
    const plant_simulate_status_t st =
        plant_simulate_run(cfg, events, in, args->input_path, out, &stats, tank_cli_stop_flag(), &err);
    (void)fclose(in); /* read only: nothing to lose if it fails */
    if (args->print_stats) {
        plant_print_stats(&stats);
    }
    const bool closed = to_stdout || fclose(out) == 0;
    if (st != PLANT_SIMULATE_OK) {
        plant_report("tank-plant simulate", &err);
        if (st != PLANT_SIMULATE_STOPPED) {
            return st == PLANT_SIMULATE_ERR_INPUT || st == PLANT_SIMULATE_ERR_CONFIG ? PLANT_EXIT_USAGE
                                                                                     : PLANT_EXIT_RUNTIME;
        }
    }
    if (!closed) {
        fprintf(stderr, "tank-plant simulate: cannot write output '%s': %s\n", args->output_path,
                strerror(errno));
        return PLANT_EXIT_RUNTIME;
    }
    return PLANT_EXIT_OK;
}

static int plant_simulate_main(const plant_args_t *args, const plant_config_t *cfg)
{
    tank_config_events_t events;
    tank_config_event_t *storage = NULL;
    const int rc = plant_load_events(args->events_path, &events, &storage)
                       ? plant_simulate_file(args, cfg, &events)
                       : PLANT_EXIT_USAGE;
    free(storage);
    return rc;
}

/* Encoded LCM messages: plant_truth_t is about 250 bytes, bus_stats_t with 11 streams about 1.5 KiB. */
#define PLANT_LCM_BUFFER 8192
/* Frames read per system call (a lockstep period brings PUMP_CMD and SYNC). */
#define PLANT_RX_BATCH 16u

typedef struct {
    can_bus_t bus;
    lcm_t *lcm;
    uint64_t lcm_failures; /* messages LCM refused (e.g. ENOBUFS on a burst) or too big; reported at exit */
    /* The generated *_publish functions malloc a buffer per message; encoding here keeps the loop
     * allocation free. */
    uint8_t lcm_buffer[PLANT_LCM_BUFFER];
    bool bus_down; /* the interface reported ENETDOWN and no frame went out since */
    /* The queue is read in one system call (can_bus_recv_batch) instead of one per frame and one more to
     * find it empty. */
    can_bus_rx_t rx[PLANT_RX_BATCH];
} plant_io_t;

/* An interface that is down (bus-off recovery, `ip link set down`) is ridden through like a lost frame: the
 * rig's nodes stay powered on a real bus too; they resume when it is up. Reported once per outage. */
static void plant_io_bus_down(plant_io_t *io, bool down)
{
    if (down != io->bus_down) {
        fprintf(stderr,
                down ? "tank-plant: %s is down (ENETDOWN): frames are dropped until it is up again\n"
                     : "tank-plant: %s is up again\n",
                io->bus.ifname);
    }
    io->bus_down = down;
}

static plant_bus_result_t plant_io_send(void *user, const struct can_frame *frame)
{
    plant_io_t *io = user;
    tank_error_t err;
    /* A failure stops the runner, whose message names the frame. */
    const can_bus_status_t bs = can_bus_send(&io->bus, frame, &err);
    if (bs != CAN_BUS_OK && bs != CAN_BUS_DROPPED && err.sys_errno == ENETDOWN) {
        plant_io_bus_down(io, true);
        return PLANT_BUS_DROPPED;
    }
    switch (bs) {
    case CAN_BUS_OK:
        plant_io_bus_down(io, false);
        return PLANT_BUS_SENT;
    case CAN_BUS_DROPPED:
        return PLANT_BUS_DROPPED;
    case CAN_BUS_TIMEOUT:
    case CAN_BUS_EVENT:
    case CAN_BUS_ERR_ARG:
    case CAN_BUS_ERR_NO_AF_CAN:
    case CAN_BUS_ERR_NO_IFACE:
    case CAN_BUS_ERR_IFACE_DOWN:
    case CAN_BUS_ERR_NOT_CAN:
    case CAN_BUS_ERR_SYSCALL:
    case CAN_BUS_ERR_IO:
        break;
    }
    return PLANT_BUS_FAILED;
}

static void plant_io_counters(void *user, plant_bus_counters_t *out)
{
    const can_bus_stats_t *s = can_bus_stats(&((plant_io_t *)user)->bus);
    out->error_frames = s->error_frames;
    out->bus_off = s->bus_off;
    out->error_passive = s->error_passive;
    out->rx_overflow = s->rx_overflow;
}

/* Telemetry is best effort: a refused datagram is counted, not worth stopping the plant for. */
static void plant_io_publish(plant_io_t *io, const char *channel, int encoded_len)
{
    if (encoded_len <= 0 || lcm_publish(io->lcm, channel, io->lcm_buffer, (unsigned int)encoded_len) != 0) {
        ++io->lcm_failures;
    }
}

static void plant_io_truth(void *user, const tankhil_plant_truth_t *msg)
{
    plant_io_t *io = user;
    plant_io_publish(io, TANK_CHANNEL_PLANT_TRUTH,
                     tankhil_plant_truth_t_encode(io->lcm_buffer, 0, PLANT_LCM_BUFFER, msg));
}

static void plant_io_bus_stats(void *user, const tankhil_bus_stats_t *msg)
{
    plant_io_t *io = user;
    plant_io_publish(io, TANK_CHANNEL_BUS_STATS,
                     tankhil_bus_stats_t_encode(io->lcm_buffer, 0, PLANT_LCM_BUFFER, msg));
}

/* Receives every queued frame (the frames of one batch that follow a stop of the runner are not used: the
 * loop ends with it). Returns false when the bus failed (message printed). */
static bool plant_drain_bus(plant_io_t *io, plant_runner_t *runner, plant_runner_status_t *st,
                            tank_error_t *run_err)
{
    for (;;) {
        size_t n = 0;
        tank_error_t err;
        const can_bus_status_t rs = can_bus_recv_batch(&io->bus, io->rx, PLANT_RX_BATCH, &n, &err);
        if (rs == CAN_BUS_TIMEOUT) {
            return true;
        }
        if (rs != CAN_BUS_OK && err.sys_errno == ENETDOWN) {
            plant_io_bus_down(io, true); /* the socket's notice that the interface went down */
            return true;
        }
        if (rs != CAN_BUS_OK) {
            fprintf(stderr, "tank-plant: receiving on %s failed: %s\n", io->bus.ifname, can_bus_strerror(rs));
            return false;
        }
        for (size_t i = 0; i < n; ++i) {
            if (io->rx[i].status == CAN_BUS_EVENT) {
                continue; /* counted by can_bus, published in TANK_BUS_STATS */
            }
            if (io->rx[i].status != CAN_BUS_OK) {
                fprintf(stderr, "tank-plant: receiving on %s failed: %s\n", io->bus.ifname,
                        can_bus_strerror(io->rx[i].status));
                return false;
            }
            *st = plant_runner_on_frame(runner, &io->rx[i].frame, run_err);
            if (*st != PLANT_RUNNER_OK || plant_runner_done(runner)) {
                return true;
            }
        }
        if (n < PLANT_RX_BATCH) {
            return true; /* the queue was empty: a frame that came since wakes the next poll at once */
        }
    }
}

static int plant_loop(plant_io_t *io, plant_runner_t *runner, bool lockstep)
{
    int timer_fd = -1;
    tank_error_t clock_err;
    if (!lockstep && tank_clock_timerfd_open(&timer_fd, &clock_err) != TANK_CLOCK_OK) {
        fprintf(stderr, "tank-plant: %s\n", clock_err.message);
        return PLANT_EXIT_RUNTIME;
    }
    int exit_code = PLANT_EXIT_OK;
    plant_runner_status_t st = PLANT_RUNNER_OK;
    tank_error_t run_err;
    while (!tank_cli_stop_requested() && st == PLANT_RUNNER_OK && !plant_runner_done(runner)) {
        if (timer_fd >= 0) {
            if (tank_clock_timerfd_arm(timer_fd, plant_runner_next_deadline_us(runner), &clock_err) !=
                TANK_CLOCK_OK) {
                fprintf(stderr, "tank-plant: %s\n", clock_err.message);
                exit_code = PLANT_EXIT_RUNTIME;
                break;
            }
        }
        struct pollfd fds[2] = {{.fd = can_bus_fd(&io->bus), .events = POLLIN},
                                {.fd = timer_fd, .events = POLLIN}};
        /* The timeout only bounds how long a signal that arrives just before poll waits to be seen. */
        const int n = poll(fds, timer_fd >= 0 ? 2u : 1u, 200);
        if (n < 0) {
            if (errno == EINTR) {
                continue;
            }
            fprintf(stderr, "tank-plant: poll failed: %s\n", strerror(errno));
            exit_code = PLANT_EXIT_RUNTIME;
            break;
        }
        /* A pending socket error: reading it tells an interface that went down (ridden through) from one
         * that is gone. */
        if ((fds[0].revents & (POLLERR | POLLHUP | POLLNVAL)) != 0 && (fds[0].revents & POLLIN) == 0 &&
            ((fds[0].revents & POLLNVAL) != 0 || !plant_drain_bus(io, runner, &st, &run_err) ||
             !io->bus_down)) {
            fprintf(stderr, "tank-plant: CAN socket on %s reported an error (interface gone?)\n",
                    io->bus.ifname);
            exit_code = PLANT_EXIT_RUNTIME;
            break;
        }
        if ((fds[0].revents & POLLIN) && !plant_drain_bus(io, runner, &st, &run_err)) {
            exit_code = PLANT_EXIT_RUNTIME;
            break;
        }
        if (st == PLANT_RUNNER_OK && timer_fd >= 0 && (fds[1].revents & POLLIN)) {
            uint64_t expirations = 0;
            if (tank_clock_timerfd_ack(timer_fd, &expirations, &clock_err) != TANK_CLOCK_OK) {
                fprintf(stderr, "tank-plant: %s\n", clock_err.message);
                exit_code = PLANT_EXIT_RUNTIME;
                break;
            }
            st = plant_runner_poll(runner, &run_err);
        }
    }
    if (st == PLANT_RUNNER_DIED) {
        /* An emulated SIGKILL: no pump-off, no summary, no LCM flush, nothing closed; stderr is unbuffered,
         * so this one line still reaches plant.log. */
        fprintf(stderr, "tank-plant: %s: dying at once as if killed (exit status %d)\n", run_err.message,
                PLANT_EXIT_DIED);
        _exit(PLANT_EXIT_DIED);
    }
    if (st != PLANT_RUNNER_OK) {
        fprintf(stderr, "tank-plant: %s\n", run_err.message);
        exit_code = PLANT_EXIT_RUNTIME;
    }
    if (timer_fd >= 0) {
        close(timer_fd);
    }
    return exit_code;
}

static int plant_run_main(const plant_args_t *args, const plant_config_t *cfg)
{
    tank_config_events_t events;
    tank_config_event_t *event_storage = NULL;
    if (!plant_load_events(args->events_path, &events, &event_storage)) {
        free(event_storage);
        return PLANT_EXIT_USAGE;
    }
    plant_io_t io;
    memset(&io, 0, sizeof(io));
    int exit_code = PLANT_EXIT_RUNTIME;
    plant_runner_t *runner = calloc(1, sizeof(*runner));
    io.lcm = lcm_create(cfg->lcm.url);
    canid_t rx_ids[PLANT_RUNNER_RX_IDS_MAX];
    const size_t n_rx = plant_runner_rx_ids(cfg, rx_ids, PLANT_RUNNER_RX_IDS_MAX);
    tank_error_t bus_err;
    if (runner == NULL) {
        fprintf(stderr, "tank-plant: out of memory\n");
    } else if (io.lcm == NULL) {
        fprintf(stderr, "tank-plant: cannot open LCM with URL '%s' (lcm.url)\n", cfg->lcm.url);
    } else if (can_bus_open(&io.bus, cfg->can.iface, rx_ids, n_rx, &bus_err) != CAN_BUS_OK) {
        /* A missing or down interface is a wrong --iface (or a host without CAN): bad usage, like
         * tank-controller. */
        fprintf(stderr, "tank-plant: %s\n", bus_err.message);
        exit_code = PLANT_EXIT_USAGE;
    } else {
        const plant_runner_config_t rc = {
            .config = cfg,
            .bus = {.send = plant_io_send, .counters = plant_io_counters, .user = &io},
            .telemetry = {.truth = plant_io_truth, .bus_stats = plant_io_bus_stats, .user = &io},
            .clock = tank_clock_monotonic(),
            .events = &events,
        };
        tank_error_t run_err;
        if (plant_runner_init(runner, &rc, &run_err) != PLANT_RUNNER_OK) {
            fprintf(stderr, "tank-plant: %s\n", run_err.message);
            exit_code = PLANT_EXIT_USAGE;
        } else if (plant_runner_start(runner, &run_err) != PLANT_RUNNER_OK) {
            fprintf(stderr, "tank-plant: %s\n", run_err.message);
        } else {
            exit_code = plant_loop(&io, runner, cfg->time.mode == PLANT_TIME_LOCKSTEP);
        }
        plant_runner_destroy(runner);
        can_bus_close(&io.bus);
    }
    if (io.lcm_failures > 0) {
        fprintf(stderr, "tank-plant: %llu LCM messages could not be published\n",
                (unsigned long long)io.lcm_failures);
    }
    if (io.lcm != NULL) {
        lcm_destroy(io.lcm);
    }
    free(runner);
    free(event_storage);
    return exit_code;
}

int main(int argc, char **argv)
{
    plant_args_t args;
    const int parsed = plant_parse_args(argc, argv, &args);
    if (parsed >= 0) {
        return parsed;
    }
    plant_config_t cfg;
    if (!plant_load_config(&args, &cfg)) {
        return PLANT_EXIT_USAGE;
    }
    if (args.print_config) {
        return tank_config_print_values(plant_config_schema(), &cfg, stdout) == 0 ? PLANT_EXIT_OK
                                                                                  : PLANT_EXIT_RUNTIME;
    }
    tank_error_t err;
    if (args.linearize) {
        /* --h2 is the model.h2_init shortcut: the operating point is the level the plant would start at. */
        const plant_linearize_status_t st =
            plant_linearize_report(&cfg, cfg.model.h2_init_cm, args.json, stdout, &err);
        if (st != PLANT_LINEARIZE_OK) {
            plant_report("tank-plant linearize", &err);
        }
        return st == PLANT_LINEARIZE_OK
                   ? PLANT_EXIT_OK
                   : (st == PLANT_LINEARIZE_ERR_IO ? PLANT_EXIT_RUNTIME : PLANT_EXIT_USAGE);
    }
    if (tank_cli_catch_stop_signals(&err) != TANK_CLI_OK) {
        plant_report("tank-plant", &err);
        return PLANT_EXIT_RUNTIME;
    }
    return args.simulate ? plant_simulate_main(&args, &cfg) : plant_run_main(&args, &cfg);
}
