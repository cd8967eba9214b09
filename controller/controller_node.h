/*
 * controller_node: tank-controller on the bus, without sockets, LCM or clock calls of its own.
 *
 * It ties the control period (controller.h) to the CAN protocol, the time modes and the telemetry:
 * frames go out through rig_encode and a controller_node_bus_t, received frames come in through
 * controller_node_on_frame() (rig_rx: decode and E2E verdict of every stream the controller subscribes to,
 * then the supervisor), LCM commands through controller_node_lcm_command(), and every status, bus-stats
 * and log message leaves through a controller_node_telemetry_t. main.c only moves bytes: it opens the
 * socket and LCM, polls, and publishes what the callbacks hand it; tests pass fakes.
 *
 * One period (controller_node_period) at controller time t: events due at t, controller_step(t) (PUMP_CMD,
 * EMCY, CTRL_STATUS, HEARTBEAT, SYNC), TANK_CONTROLLER_STATUS, TANK_BUS_STATS once a second, then one log
 * line per state change and per change of the trip conditions. Then the process waits
 * (controller_node_wait) until the next period may begin:
 *   lockstep  until PUMP_FB echoes the SYNC just sent, or time.lockstep_timeout of wall clock after the
 *             step (a lockstep timeout: the period advances without data, CTRL_FAULT_LOCKSTEP_TIMEOUT).
 *             t = n * time.period exactly; frames answering the SYNC get the next period's time.
 *   realtime  until the tank_timebase deadline; scaled: the same, time.scale times faster. t is the
 *             controller time of the deadline reached; a late tick skips the missed periods (an overrun)
 *             instead of running them back to back. Frames are stamped with the controller time at which
 *             the process woke (controller_node_woke), so data that queued during a stall counts as fresh.
 *
 * Receive streams (controller_node_rx_ids, the socket filter): LEVEL1, LEVEL2, PUMP_FB (cyclic, counter
 * step <= 2), SETPOINT_CMD, CTRL_CMD and the EMCY of PUMP, LEVEL1, LEVEL2, HMI (on demand: after
 * CONTROLLER_NODE_EVENT_GAP_US of silence a frame starts a new E2E sequence), the heartbeats of PUMP,
 * LEVEL1, LEVEL2.
 *
 * Memory: the node embeds the controller (~130 kB): allocate it once before the loop; it must not move
 * after init (the controller's bus points back at it). Nothing allocates after init. Not thread safe.
 */
#ifndef TANK_CONTROLLER_NODE_H
#define TANK_CONTROLLER_NODE_H

#include <linux/can.h>
#include <net/if.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "can_bus.h"
#include "controller.h"
#include "controller_config.h"
#include "fuzzy.h"
#include "rig.h"
#include "rig_telemetry.h"
#include "tank_clock.h"
#include "tank_config.h"
#include "tank_error.h"
#include "tank_timebase.h"
#include "tankhil_bus_stats_t.h"
#include "tankhil_controller_command_t.h"
#include "tankhil_controller_status_t.h"

/* TANK_BUS_STATS period, controller time. */
#define CONTROLLER_NODE_BUS_STATS_PERIOD_US 1000000u
/* Silence after which a frame of an on-demand stream (SETPOINT_CMD, CTRL_CMD, EMCY) starts a new E2E
 * sequence, controller time (docs/protocol.md): each `tank-bus send-*` is a new sender starting at 0. */
#define CONTROLLER_NODE_EVENT_GAP_US 500000u
/* Number of receive streams (controller_node_rx_ids). */
#define CONTROLLER_NODE_RX_STREAMS 15u
/* Longest log line handed to controller_node_telemetry_t.log, including the NUL. */
#define CONTROLLER_NODE_LOG_MAX 640u

/* Result of sending one frame through controller_node_bus_t.send. */
typedef enum {
    CONTROLLER_NODE_BUS_SENT = 0,
    CONTROLLER_NODE_BUS_DROPPED = 1, /* the TX queue stayed full: counted, the run goes on */
    CONTROLLER_NODE_BUS_FAILED = 2,  /* the bus is gone: the period ends with CONTROLLER_NODE_ERR_BUS */
} controller_node_bus_result_t;

/* The bus as the node sees it. main.c wraps can_bus (and reports a failure's errno itself, once); tests
 * pass a fake that records the frames. */
typedef struct {
    controller_node_bus_result_t (*send)(void *user, const struct can_frame *frame);
    void (*counters)(void *user, can_bus_stats_t *out); /* for TANK_BUS_STATS; may be NULL (all zero) */
    void *user;
} controller_node_bus_t;

/* Where messages go; called synchronously, the message is valid only during the call. Any may be NULL. */
typedef struct {
    void (*status)(void *user, const tankhil_controller_status_t *msg); /* every period */
    void (*bus_stats)(void *user, const tankhil_bus_stats_t *msg);      /* about every second */
    void (*log)(void *user, const char *line); /* one line, no program name, no newline */
    void *user;
} controller_node_telemetry_t;

typedef struct {
    const controller_config_t *config; /* checked and copied by init */
    const fuzzy_config_t *fis;         /* loaded fuzzy system, copied by init */
    controller_node_bus_t bus;
    controller_node_telemetry_t telemetry;
    tank_clock_t clock;           /* wall clock (pacing, lockstep timeout, compute time); every mode */
    tank_config_events_t *events; /* run-time events (may be NULL); the node advances it */
    const char *iface;            /* interface name for TANK_BUS_STATS (may be NULL: "") */
} controller_node_config_t;

typedef enum {
    CONTROLLER_NODE_OK = 0,
    /* a send failed for good during the period: the process should stop (exit 1) */
    CONTROLLER_NODE_ERR_BUS,
    /* controller_node_init: a configuration the node, the controller or the time base refuses (exit 2) */
    CONTROLLER_NODE_ERR_CONFIG,
} controller_node_status_t;

/* Fixed text of a status. Never NULL. */
const char *controller_node_strerror(controller_node_status_t status);

/* What the loop waits for before the next period (controller_node_wait). */
typedef struct {
    bool ready;           /* the next period may run now */
    bool timer;           /* realtime/scaled: wait until the wall-clock time deadline_us (a timerfd) */
    uint64_t deadline_us; /* clock base of controller_node_config_t.clock */
    int timeout_ms;       /* lockstep: wait at most this long for frames (>= 1) */
} controller_node_wait_t;

typedef struct {
    controller_t ctrl;
    controller_node_bus_t bus;
    controller_node_telemetry_t telemetry;
    tank_clock_t clock;
    tank_config_events_t *events;
    tank_timebase_t timebase;
    rig_tx_state_t tx;
    rig_rx_t rx;
    rig_telemetry_t bus_telemetry;
    can_bus_stats_t bus_counters;
    char iface[IFNAMSIZ];
    uint64_t now_us;               /* controller time given to received frames and commands */
    uint64_t t_us;                 /* controller time of the current (or next) period */
    uint64_t duration_us;          /* 0: no end */
    uint64_t lockstep_timeout_us;  /* wall clock */
    uint64_t lockstep_deadline_us; /* wall clock: end of this period's wait for PUMP_FB */
    uint64_t next_stats_us;
    double jitter_us; /* lateness of the tick that started this period (realtime/scaled) */
    bool woke;        /* realtime/scaled: the process woke since the last period (a tick may be taken) */
    supervisor_state_t last_state; /* for the change log */
    uint32_t last_trips;
    uint32_t last_tune_ends; /* relay tests whose end was logged */
} controller_node_t;

/* Checks and copies the configuration, initialises the controller and the receiver. On
 * CONTROLLER_NODE_ERR_CONFIG err (may be NULL) names the problem: a missing bus function or clock, or the
 * message of controller_init or of the time base. */
controller_node_status_t controller_node_init(controller_node_t *self, const controller_node_config_t *cfg,
                                              tank_error_t *err);

/* The CAN IDs the node receives (the socket's filter): writes up to cap IDs and returns their number
 * (CONTROLLER_NODE_RX_STREAMS). */
size_t controller_node_rx_ids(canid_t *ids, size_t cap);

/* Period 0 begins: realtime/scaled read the clock once for the first deadline. */
void controller_node_start(controller_node_t *self);

/* True once time.duration (> 0) of controller time is reached: the loop ends instead of the next period. */
bool controller_node_done(const controller_node_t *self);

/* Runs one period (see the file comment). CONTROLLER_NODE_ERR_BUS when the bus failed during it. */
controller_node_status_t controller_node_period(controller_node_t *self);

/* Decides whether the next period may begin (lockstep: PUMP_FB echoed the SYNC, or the lockstep timeout
 * passed, which is counted; realtime/scaled: a deadline passed since the process woke) and, if not, what
 * to wait for. Call it after each period and after each wake until it says ready. */
void controller_node_wait(controller_node_t *self, controller_node_wait_t *out);

/* The process woke from its wait (poll returned, whatever for). Realtime/scaled: frames and commands until
 * the next wake get the controller time of now. */
void controller_node_woke(controller_node_t *self);

/* One received frame: decoded and checked by rig_rx at the node's time, then handed to the supervisor
 * (levels, pump feedback, heartbeats, bad frames of supervised streams) or carried out (SETPOINT_CMD,
 * CTRL_CMD: logged with the outcome; EMCY: logged when its verdict is INITIAL or OK). */
void controller_node_on_frame(controller_node_t *self, const struct can_frame *frame);

/* One TANK_CONTROLLER_CMD message (SET_SETPOINT, RESET, SET_ALGORITHM; others are refused), logged. */
void controller_node_lcm_command(controller_node_t *self, const tankhil_controller_command_t *msg);

/* Sends the final PUMP_CMD (flow 0, enable off, SAFE) and logs the run's summary; reason says why the run
 * ended ("signal", "fault", "duration reached"). */
void controller_node_shutdown(controller_node_t *self, const char *reason);

/* Controller time given to frames and commands now, us. */
static inline uint64_t controller_node_time_us(const controller_node_t *self)
{
    return self->now_us;
}

static inline const controller_t *controller_node_controller(const controller_node_t *self)
{
    return &self->ctrl;
}

#endif
