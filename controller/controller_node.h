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
 *             instead of running them back to back. A frame read from the bus (controller_node_drain)
 *             gets the controller time of its kernel receive time (the bus gives its age; the wall-clock
 *             instant now - age is mapped through the time base), so data that queued while the process
 *             did not run is as old as it really is. More than time.stall_timeout of controller time
 *             between the starts of two periods is a stall: the STALL trip in that very period, so SAFE,
 *             pump off and no control output computed from the data of before the gap.
 *   lockstep  controller time is simulated and the plant advances only on SYNC, so a stalled controller
 *             stalls the simulated rig with it: there is no STALL check, and a frame's time is the time
 *             of the period whose SYNC it answers (it is fresh if it arrived during this period's wait);
 *             kernel times are not used.
 *
 * Receive budget (bounded loops): at most CONTROLLER_NODE_RX_PER_PERIOD frames are read per period; the
 * rest stays in the socket (the kernel drops what does not fit, counted in rx_overflow) and the loop stops
 * polling the bus until the next period (controller_node_wait_t.skip_bus), so a flood on a subscribed ID
 * cannot starve the control step. Periods that hit the budget are counted (stats) and logged.
 *
 * Send priority: PUMP_CMD goes first and may wait for room in a full TX queue (CAN_BUS_SEND_RETRIES waits
 * of CAN_BUS_SEND_WAIT_MS); the other frames share what is left of CONTROLLER_NODE_TX_WAITS_PER_PERIOD
 * waits, and once the queue was full in a period the telemetry frames (CTRL_STATUS, HEARTBEAT) are not
 * tried (counted as dropped), so one period blocks at most CONTROLLER_NODE_TX_WAITS_PER_PERIOD waits. A
 * dropped pump-off is sent again first in the next period (every period sends PUMP_CMD); the final one
 * at shutdown may wait CONTROLLER_NODE_SHUTDOWN_WAITS.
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
#include "canopen_master.h"
#include "vendor_io.h"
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
#define CONTROLLER_NODE_RX_STREAMS 20u
/* Controller time after its NODE_INFO request (its own NODE_INFO, sent in the first period) from which a
 * node that sent heartbeats but no NODE_INFO is logged once as unchecked: the answers come within a period
 * or two, the slowest heartbeat after 0.5 s. */
#define CONTROLLER_NODE_INFO_WAIT_US 1000000u
/* Most CAN IDs controller_node_rx_ids_for gives, whatever rig.profile. */
#define CONTROLLER_NODE_RX_IDS_MAX CONTROLLER_NODE_RX_STREAMS
/* REMOTE_REFUSED is shown this long after the last refused remote command, controller time. */
#define CONTROLLER_NODE_REMOTE_REFUSED_HOLD_US 1000000u
/* Refused LCM commands are logged at most this often (with the number refused since), controller time. */
#define CONTROLLER_NODE_REMOTE_LOG_US 1000000u
/* LCM failures are logged at most this often (with the number since the last warning), wall clock. */
#define CONTROLLER_NODE_LCM_WARN_US 5000000u
/* A lost LCM connection is re-created at most this often, wall clock. */
#define CONTROLLER_NODE_LCM_RETRY_US 1000000u
/* Longest log line handed to controller_node_telemetry_t.log, including the NUL. */
#define CONTROLLER_NODE_LOG_MAX 640u
/* Frames read per period at most (nominal: about 4 per 10 ms period; a backlog drains over a few periods). */
#define CONTROLLER_NODE_RX_PER_PERIOD 64u
/* TX-queue waits (of CAN_BUS_SEND_WAIT_MS) one period may spend in all, PUMP_CMD's included: 5 ms at the
 * defaults, half the default period. */
#define CONTROLLER_NODE_TX_WAITS_PER_PERIOD 5u
/* Waits the final pump-off PUMP_CMD of controller_node_shutdown may spend. */
#define CONTROLLER_NODE_SHUTDOWN_WAITS 50u

/* Result of sending one frame through controller_node_bus_t.send. */
typedef enum {
    CONTROLLER_NODE_BUS_SENT = 0,
    CONTROLLER_NODE_BUS_DROPPED = 1, /* the TX queue stayed full: counted, the run goes on */
    CONTROLLER_NODE_BUS_FAILED = 2,  /* the bus is gone: the period ends with CONTROLLER_NODE_ERR_BUS */
} controller_node_bus_result_t;

/* Result of reading one frame through controller_node_bus_t.recv. */
typedef enum {
    CONTROLLER_NODE_RX_FRAME = 0, /* a data frame and its age */
    CONTROLLER_NODE_RX_EMPTY = 1, /* nothing queued */
    CONTROLLER_NODE_RX_OTHER = 2, /* something that is not a data frame (an error frame: the bus logs it) */
    CONTROLLER_NODE_RX_FAILED =
        3, /* the bus is gone: controller_node_drain returns CONTROLLER_NODE_ERR_BUS */
} controller_node_rx_result_t;

/* The bus as the node sees it. main.c wraps can_bus (and reports a failure's errno itself, once); tests
 * pass a fake that records the frames. */
typedef struct {
    /* Sends one frame, waiting at most max_waits times CAN_BUS_SEND_WAIT_MS for room in a full TX queue;
     * *waits (never NULL) is set to the waits it spent. */
    controller_node_bus_result_t (*send)(void *user, const struct can_frame *frame, unsigned max_waits,
                                         unsigned *waits);
    /* Reads one frame without waiting; *age_us: wall-clock time since the kernel received it, us (0 when
     * unknown: then it counts as received now). May be NULL: frames then come only through
     * controller_node_on_frame. */
    controller_node_rx_result_t (*recv)(void *user, struct can_frame *frame, uint64_t *age_us);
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
    /* The CAN interface is a virtual one (vcan/vxcan; main.c asks tank_netif): decides remote.* = auto and
     * whether lockstep/scaled time is allowed (controller_config_check_bus). */
    bool virtual_bus;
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
    bool skip_bus;        /* this period's receive budget is spent: do not poll the bus until the next one */
} controller_node_wait_t;

/* Counters of the bounds (they only grow). */
typedef struct {
    uint64_t rx_capped_periods; /* periods whose receive budget was spent with frames still queued */
    uint64_t stalls;            /* STALL trips */
    uint64_t max_gap_us;        /* longest controller time between two period starts (realtime/scaled) */
    uint64_t tx_deferred;       /* telemetry frames not tried because the TX queue was full */
} controller_node_stats_t;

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
    double jitter_us;             /* lateness of the tick that started this period (realtime/scaled) */
    uint64_t stall_timeout_us;    /* controller time; realtime/scaled only */
    uint64_t last_period_wall_us; /* wall clock at the start of the last period */
    bool have_period;             /* a period ran (last_period_wall_us is set) */
    uint32_t rx_left;             /* frames this period may still read */
    uint64_t next_cap_log_us;     /* controller time from which a capped period is logged again */
    unsigned tx_waits_left;       /* TX-queue waits this period may still spend */
    bool tx_congested;            /* the TX queue was full in this period */
    bool shutting_down;           /* controller_node_shutdown: the final PUMP_CMD may wait longer */
    /* CTRL_STATUS goes out on its DBC cycle and at once on a change (docs/protocol.md, bus budget). */
    bool status_sent;              /* a CTRL_STATUS went out */
    uint64_t status_next_us;       /* controller time from which the cyclic CTRL_STATUS is due again */
    rig_ctrl_status_t status_last; /* the one that went out */
    controller_node_stats_t stats;
    /* rig.profile = cia401: the module's master; its inputs feed the controller as the native frames do. */
    bool cia401;
    canopen_master_t canopen;
    /* rig.profile = vendor: the vendor's frames through [vendor]'s map (vendor_io.h). */
    bool vendor;
    vendor_io_t vendor_io;
    /* Version handshake (docs/controller.md): the NODE_INFO received per node (index rig_node_t). */
    bool node_info_sent;                               /* our NODE_INFO (the request) went out */
    bool node_info_seen[RIG_NODE_SWITCH + 1];          /* a NODE_INFO came from the node */
    bool node_info_absent_logged[RIG_NODE_SWITCH + 1]; /* "no NODE_INFO" was logged */
    bool hmi_foreign; /* the HMI announced another protocol: its commands are refused */
    bool woke;        /* realtime/scaled: the process woke since the last period (a tick may be taken) */
    supervisor_state_t last_state; /* for the change log */
    uint32_t last_trips;
    uint32_t last_tune_ends; /* relay tests whose end was logged */
    double stall_s;          /* inject.stall requested and not yet taken by main.c */
    /* Remote commands (remote.*, resolved for this bus at init). */
    bool lcm_commands;
    bool events_commands;
    bool virtual_bus;
    uint64_t remote_refused;     /* commands refused by remote.* (LCM and events), lifetime */
    uint64_t remote_refused_us;  /* controller time of the last refusal (valid if remote_refused > 0) */
    uint64_t lcm_refused_log_us; /* controller time of the last logged LCM refusal */
    uint64_t lcm_refused_quiet;  /* LCM refusals not logged since then */
    /* LCM health, wall clock (controller_node_lcm_failed). */
    bool lcm_down;               /* a failure was reported and LCM was not restored since */
    bool lcm_logged;             /* an LCM message was logged (lcm_warn_us is set) */
    bool lcm_restore_unlogged;   /* reconnected, not logged yet (rate limit) */
    uint64_t lcm_failures;       /* since LCM was last reported working */
    uint64_t lcm_failures_quiet; /* not logged since the last LCM message */
    uint64_t lcm_warn_us;        /* last LCM message */
    uint64_t lcm_retry_us;       /* next reconnect allowed */
    uint64_t lcm_failures_total; /* lifetime */
} controller_node_t;

/* Checks and copies the configuration, initialises the controller and the receiver. On
 * CONTROLLER_NODE_ERR_CONFIG err (may be NULL) names the problem: a missing bus function or clock, or the
 * message of controller_init or of the time base. */
controller_node_status_t controller_node_init(controller_node_t *self, const controller_node_config_t *cfg,
                                              tank_error_t *err);

/* The CAN IDs the node receives (the socket's filter): writes up to cap IDs and returns their number
 * (CONTROLLER_NODE_RX_STREAMS). */
size_t controller_node_rx_ids(canid_t *ids, size_t cap);

/* The CAN IDs to receive for cfg's rig.profile (the socket's filter): native as controller_node_rx_ids;
 * cia401 the HMI's SETPOINT_CMD, CTRL_CMD and EMCY and the module's EMCY, TPDO1, SDO answer and heartbeat;
 * vendor the HMI's three, our LEVEL_SWITCH node's (frame, EMCY, heartbeat) and the vendor's level and
 * pump feedback messages (a [vendor] map that does not parse gives the HMI's and the switch's only). Writes
 * up to cap IDs (CONTROLLER_NODE_RX_IDS_MAX is enough) and returns their number. */
size_t controller_node_rx_ids_for(const controller_config_t *cfg, canid_t *ids, size_t cap);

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

/* Reads the frames queued on the bus (bus.recv) until it is empty or this period's receive budget is spent,
 * and hands each to controller_node_on_frame at the controller time of its kernel receive time (lockstep:
 * the node's time). CONTROLLER_NODE_ERR_BUS when the bus reported it is gone; OK without bus.recv. */
controller_node_status_t controller_node_drain(controller_node_t *self);

/* One received frame: decoded and checked by rig_rx at the node's time, then handed to the supervisor
 * (levels, pump feedback, heartbeats, bad frames of supervised streams) or carried out (SETPOINT_CMD,
 * CTRL_CMD: logged with the outcome; EMCY: logged when its verdict is INITIAL or OK). */
void controller_node_on_frame(controller_node_t *self, const struct can_frame *frame);

/* A CAN error frame was received (error class and details in event): warning CTRL_FAULT_BUS_ERROR in the
 * next period's fault bits, and a log line. */
void controller_node_on_bus_error(controller_node_t *self, const can_bus_event_t *event);

/* The wall-clock stall an inject.stall event asked for (s, 0 if none), cleared by the call: main.c stops
 * the process for that long right after the period. */
double controller_node_take_stall(controller_node_t *self);

/* One TANK_CONTROLLER_CMD message (SET_SETPOINT, RESET, SET_ALGORITHM; others are refused), logged. */
/* One TANK_CONTROLLER_CMD message (SET_SETPOINT, RESET, SET_ALGORITHM, SET_MODE, SET_MANUAL_FLOW; others
 * are refused), logged. With remote.lcm_commands off for this bus every command is refused unexecuted:
 * counted, shown as CTRL_FAULT_REMOTE_REFUSED for CONTROLLER_NODE_REMOTE_REFUSED_HOLD_US, logged at most
 * once per CONTROLLER_NODE_REMOTE_LOG_US (a flood does not flood the log). Events-file lines are gated
 * the same way by remote.events_commands (each refused line is logged). */
void controller_node_lcm_command(controller_node_t *self, const tankhil_controller_command_t *msg);

/* LCM failed (what: e.g. "receive failed", "publish on TANK_CONTROLLER_STATUS failed", "reconnect
 * failed"). Telemetry never stops control: this only counts and warns. LCM messages (these warnings and
 * "LCM reconnected") share one rate limit: the first at once, then at most one per
 * CONTROLLER_NODE_LCM_WARN_US of wall clock, with the number of failures since the last one. */
void controller_node_lcm_failed(controller_node_t *self, const char *what);

/* After a failure: true when a reconnect may be tried now (the first at once, then at most one per
 * CONTROLLER_NODE_LCM_RETRY_US of wall clock); each true answer takes that slot. False while LCM works. */
bool controller_node_lcm_retry_due(controller_node_t *self);

/* The LCM connection works again (reconnected): "LCM reconnected after N failures" is logged when the
 * rate limit allows (at the latest in a later period) unless it failed again meanwhile. */
void controller_node_lcm_restored(controller_node_t *self);

/* Sends the final PUMP_CMD (flow 0, enable off, SAFE) and logs the run's summary; reason says why the run
 * ended ("signal", "fault", "duration reached"). */
void controller_node_shutdown(controller_node_t *self, const char *reason);

/* Controller time given to frames and commands now, us. */
static inline uint64_t controller_node_time_us(const controller_node_t *self)
{
    return self->now_us;
}

static inline const controller_node_stats_t *controller_node_stats(const controller_node_t *self)
{
    return &self->stats;
}

static inline const controller_t *controller_node_controller(const controller_node_t *self)
{
    return &self->ctrl;
}

#endif
