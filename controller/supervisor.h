/*
 * supervisor: the controller's state machine, watchdogs and interlocks (docs/controller.md has the
 * diagram and the table of every transition).
 *
 *   INIT --first step--> WAIT_FOR_NODES --no trip condition--> RUN --any trip condition--> SAFE
 *                              ^                                                          |
 *                              +----------- supervisor_request_reset(), accepted ---------+
 *
 * WAIT_FOR_NODES -> RUN needs every trip condition clear, which means: heartbeats of PUMP, LEVEL1,
 * LEVEL2 and SWITCH within heartbeat_timeout and OPERATIONAL, a valid (E2E OK/INITIAL, usable status) frame
 * of LEVEL1, LEVEL2, LEVEL_SWITCH and PUMP_FB within their timeouts, both high-high switches HEALTHY, no
 * sensor or pump fault, pump feedback agreeing with the lagged command. The loop does not run without its
 * independent overfill protection: a switch that is tripped, in fault, silent or not OPERATIONAL is the
 * trip HH_SWITCH. In RUN, any trip condition sends the supervisor to SAFE and its bit becomes
 * safe_cause (if several appear in the same period: the lowest of those forced by supervisor_trip, else the
 * lowest). SAFE is left only by an explicit
 * reset, refused while any trip condition is still present; it leads to WAIT_FOR_NODES, which returns to
 * RUN at the next step if everything is healthy.
 *
 * Watchdogs run in controller time (now_us from the caller: simulated time in lockstep/scaled), so they
 * trip in lockstep exactly as in real time.
 *
 * Pure: no allocation, no I/O; the caller owns the supervisor_t and feeds it decoded frames.
 */
#ifndef TANK_SUPERVISOR_H
#define TANK_SUPERVISOR_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "e2e.h"
#include "rig.h"
#include "tank_error.h"
#include "tankhil_controller_status_t.h"

/* The CTRL_STATUS State table of the DBC (controller_status_t.state carries the same values). */
typedef enum {
    SUPERVISOR_INIT = RIG_CTRL_INIT,
    SUPERVISOR_WAIT_FOR_NODES = RIG_CTRL_WAIT_FOR_NODES,
    SUPERVISOR_RUN = RIG_CTRL_RUN,
    SUPERVISOR_SAFE = RIG_CTRL_SAFE,
} supervisor_state_t;

/* CTRL_FAULT_* bits (controller_status_t.fault_bits and safe_cause, CTRL_STATUS Faults): the names of
 * contracts.md. Each bit is defined once, as an LCM constant of protocol/lcm/controller_status_t.lcm, which
 * Python reads too; here it only becomes unsigned. */
#define CTRL_FAULT_BIT_(name) ((uint32_t)TANKHIL_CONTROLLER_STATUS_T_FAULT_##name)
/* Trip conditions: any of them sends RUN to SAFE. */
/* no valid LEVEL1 frame within level_timeout */
#define CTRL_FAULT_LEVEL1_TIMEOUT CTRL_FAULT_BIT_(LEVEL1_TIMEOUT)
/* no valid LEVEL2 frame within level_timeout */
#define CTRL_FAULT_LEVEL2_TIMEOUT CTRL_FAULT_BIT_(LEVEL2_TIMEOUT)
/* no valid PUMP_FB for more than pump.fb_timeout after a SYNC */
#define CTRL_FAULT_PUMP_FB_TIMEOUT CTRL_FAULT_BIT_(PUMP_FB_TIMEOUT)
/* E2E errors on LEVEL1: e2e_error_limit in a row, or the leaky bucket at e2e_error_budget */
#define CTRL_FAULT_E2E_LEVEL1 CTRL_FAULT_BIT_(E2E_LEVEL1)
/* E2E errors on LEVEL2: e2e_error_limit in a row, or the leaky bucket at e2e_error_budget */
#define CTRL_FAULT_E2E_LEVEL2 CTRL_FAULT_BIT_(E2E_LEVEL2)
/* E2E errors on PUMP_FB: e2e_error_limit in a row, or the leaky bucket at e2e_error_budget */
#define CTRL_FAULT_E2E_PUMP_FB CTRL_FAULT_BIT_(E2E_PUMP_FB)
/* PUMP heartbeat missing/late or not OPERATIONAL, or its NODE_INFO announced another protocol (so for every
 * HB bit and HH_SWITCH) */
#define CTRL_FAULT_HB_PUMP CTRL_FAULT_BIT_(HB_PUMP)
/* LEVEL1 heartbeat missing/late or not OPERATIONAL */
#define CTRL_FAULT_HB_LEVEL1 CTRL_FAULT_BIT_(HB_LEVEL1)
/* LEVEL2 heartbeat missing/late or not OPERATIONAL */
#define CTRL_FAULT_HB_LEVEL2 CTRL_FAULT_BIT_(HB_LEVEL2)
/* |flow feedback - lagged command| > tolerance for fb_time */
#define CTRL_FAULT_PUMP_FEEDBACK CTRL_FAULT_BIT_(PUMP_FEEDBACK)
/* PUMP_FB fault bits set or drive state FAULT */
#define CTRL_FAULT_PUMP_FAULT CTRL_FAULT_BIT_(PUMP_FAULT)
/* LEVEL1 SensorFault bit */
#define CTRL_FAULT_SENSOR1_FAULT CTRL_FAULT_BIT_(SENSOR1_FAULT)
/* LEVEL2 SensorFault bit */
#define CTRL_FAULT_SENSOR2_FAULT CTRL_FAULT_BIT_(SENSOR2_FAULT)
/* high-high interlock active longer than hh_trip */
#define CTRL_FAULT_HIGH_HIGH_PERSIST CTRL_FAULT_BIT_(HIGH_HIGH_PERSIST)
/* the control algorithm reported an error */
#define CTRL_FAULT_ALGORITHM CTRL_FAULT_BIT_(ALGORITHM)
/* realtime/scaled: more than time.stall_timeout between two periods; cleared by a reset */
#define CTRL_FAULT_STALL CTRL_FAULT_BIT_(STALL)
/* the pump command was not finite in 0 .. pump.q_max or not encodable; cleared by a reset */
#define CTRL_FAULT_OUTPUT_INVALID CTRL_FAULT_BIT_(OUTPUT_INVALID)
/* LEVEL1 reading UnderRange, or implausible to the level monitor (rate, frozen, consistency) */
#define CTRL_FAULT_LEVEL1_IMPLAUSIBLE CTRL_FAULT_BIT_(LEVEL1_IMPLAUSIBLE)
/* LEVEL2 reading UnderRange, or implausible to the level monitor */
#define CTRL_FAULT_LEVEL2_IMPLAUSIBLE CTRL_FAULT_BIT_(LEVEL2_IMPLAUSIBLE)
/* the level monitor's tank model cannot explain the readings (controller/level_monitor.h) */
#define CTRL_FAULT_MODEL_RESIDUAL CTRL_FAULT_BIT_(MODEL_RESIDUAL)
/* two sources on one supervised ID: interleaved sequence errors, or more frames than the node sends */
#define CTRL_FAULT_DUPLICATE_NODE CTRL_FAULT_BIT_(DUPLICATE_NODE)
/* Warnings: shown in fault_bits, never a trip. */
/* high-high interlock active, pump forced off */
#define CTRL_FAULT_HIGH_HIGH CTRL_FAULT_BIT_(HIGH_HIGH)
/* tank-1 level below low_low1 */
#define CTRL_FAULT_LOW_LOW1 CTRL_FAULT_BIT_(LOW_LOW1)
/* the last setpoint request was rejected */
#define CTRL_FAULT_SETPOINT_REJECTED CTRL_FAULT_BIT_(SETPOINT_REJECTED)
/* a node's heartbeat carries its fault flag */
#define CTRL_FAULT_NODE_FLAG CTRL_FAULT_BIT_(NODE_FLAG)
/* an E2E error this period (below the limit) */
#define CTRL_FAULT_E2E_ERRORS CTRL_FAULT_BIT_(E2E_ERRORS)
/* lockstep period advanced without PUMP_FB */
#define CTRL_FAULT_LOCKSTEP_TIMEOUT CTRL_FAULT_BIT_(LOCKSTEP_TIMEOUT)
/* a frame could not be sent this period */
#define CTRL_FAULT_TX_ERROR CTRL_FAULT_BIT_(TX_ERROR)
/* a CAN error frame (bus error, error passive, bus-off, ...) was received this period */
#define CTRL_FAULT_BUS_ERROR CTRL_FAULT_BIT_(BUS_ERROR)
/* a remote command (LCM, events file) was refused by remote.* (set by the caller) */
#define CTRL_FAULT_REMOTE_REFUSED CTRL_FAULT_BIT_(REMOTE_REFUSED)
/* trip: a high-high switch TRIPPED or FAULT, the drive reporting its hard-wired trip (PUMP_FB State
 * INTERLOCK), no valid LEVEL_SWITCH frame within level_timeout (or e2e_error_limit E2E errors in a row on
 * it), or the SWITCH heartbeat missing/late or not OPERATIONAL */
#define CTRL_FAULT_HH_SWITCH CTRL_FAULT_BIT_(HH_SWITCH)
#define CTRL_FAULT_TRIP_MASK CTRL_FAULT_BIT_(TRIP_MASK)

typedef enum {
    SUPERVISOR_STREAM_LEVEL1 = 0,
    SUPERVISOR_STREAM_LEVEL2 = 1,
    SUPERVISOR_STREAM_PUMP_FB = 2,
    SUPERVISOR_STREAM_SWITCH = 3, /* LEVEL_SWITCH, supervised with level_timeout */
    SUPERVISOR_STREAM_COUNT
} supervisor_stream_t;

typedef enum {
    SUPERVISOR_NODE_PUMP = 0,
    SUPERVISOR_NODE_LEVEL1 = 1,
    SUPERVISOR_NODE_LEVEL2 = 2,
    SUPERVISOR_NODE_SWITCH = 3, /* the high-high level switch node */
    SUPERVISOR_NODE_COUNT
} supervisor_node_t;

/* Status bits of a level frame, as rig_decode gives them (rig_level_t.status). */
/* level clamped to 0: refused (on a 4-20 mA loop the sign of a broken wire), LEVELn_IMPLAUSIBLE */
#define SUPERVISOR_LEVEL_UNDER_RANGE RIG_LEVEL_UNDER_RANGE
#define SUPERVISOR_LEVEL_OVER_RANGE RIG_LEVEL_OVER_RANGE     /* clamped to the span: usable, is high-high */
#define SUPERVISOR_LEVEL_SENSOR_FAULT RIG_LEVEL_SENSOR_FAULT /* must not be used: SENSORn_FAULT */
#define SUPERVISOR_LEVEL_NOT_READY RIG_LEVEL_NOT_READY       /* must not be used (start-up): no refresh */

/* PUMP_FB fault bits (rig_pump_fb_t.faults) and the DBC's drive state FAULT. */
#define SUPERVISOR_PUMP_FAULT_WATCHDOG RIG_PUMP_FAULT_WATCHDOG
#define SUPERVISOR_PUMP_FAULT_OVER_CURRENT RIG_PUMP_FAULT_OVER_CURRENT
#define SUPERVISOR_PUMP_FAULT_OVER_TEMP RIG_PUMP_FAULT_OVER_TEMP
#define SUPERVISOR_PUMP_FAULT_DRY_RUN RIG_PUMP_FAULT_DRY_RUN
#define SUPERVISOR_PUMP_STATE_FAULT TANK_RIG_PUMP_FB_STATE_FAULT_CHOICE
/* the drive reports its hard-wired high-high trip: HH_SWITCH, even when the switch node is silent */
#define SUPERVISOR_PUMP_STATE_INTERLOCK TANK_RIG_PUMP_FB_STATE_INTERLOCK_CHOICE

/* LEVEL_SWITCH.Tank1/Tank2 states (the DBC's SwitchState table). */
#define SUPERVISOR_SWITCH_HEALTHY RIG_SWITCH_HEALTHY
#define SUPERVISOR_SWITCH_TRIPPED RIG_SWITCH_TRIPPED
#define SUPERVISOR_SWITCH_FAULT RIG_SWITCH_FAULT

/* CANopen NMT state OPERATIONAL (the DBC's NmtState table, HEARTBEAT State signal). */
#define SUPERVISOR_NMT_OPERATIONAL TANK_RIG_HEARTBEAT_PUMP_STATE_OPERATIONAL_CHOICE

/* EMCY error codes and severities (the DBC's ErrorCode and Severity value tables). */
#define SUPERVISOR_EMCY_NO_ERROR TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_NO_ERROR_CHOICE
#define SUPERVISOR_EMCY_GENERIC TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_GENERIC_CHOICE
#define SUPERVISOR_EMCY_HARDWARE TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_HARDWARE_CHOICE
#define SUPERVISOR_EMCY_SOFTWARE TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_SOFTWARE_CHOICE
#define SUPERVISOR_EMCY_SENSOR TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_SENSOR_CHOICE
#define SUPERVISOR_EMCY_HEARTBEAT_TIMEOUT TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_HEARTBEAT_TIMEOUT_CHOICE
#define SUPERVISOR_EMCY_E2E_FAILURE TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_E2_E_FAILURE_CHOICE
#define SUPERVISOR_EMCY_LEVEL_HIGH_HIGH TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_LEVEL_HIGH_HIGH_CHOICE
#define SUPERVISOR_EMCY_SEVERITY_INFO TANK_RIG_EMCY_CONTROLLER_SEVERITY_INFO_CHOICE
#define SUPERVISOR_EMCY_SEVERITY_CRITICAL TANK_RIG_EMCY_CONTROLLER_SEVERITY_CRITICAL_CHOICE

/* Resolution of the high-high window: its active time is summed in this many slots (one slot's worth of
 * interlock time, hh_window / 60, may fall out of the window early). */
#define SUPERVISOR_HH_SLOTS 60u

typedef struct {
    uint64_t level_timeout_us;  /* > 0; LEVEL1, LEVEL2 */
    uint64_t switch_timeout_us; /* > 0; LEVEL_SWITCH (sent every 20 ms, half as often as the levels) */
    /* PUMP_FB answers every SYNC, so its watchdog runs from the oldest SYNC not answered yet (each step sends
     * one): no valid PUMP_FB for more than this much controller time after it trips. A controller that
     * stalled and sent no SYNC does not blame the pump (the node's STALL check catches the stall). */
    uint64_t pump_fb_timeout_us;   /* > 0 */
    uint64_t heartbeat_timeout_us; /* > 0 */
    uint32_t e2e_error_limit;      /* >= 1: E2E errors in a row on one stream that trip (a burst) */
    double high_high_cm;           /* > 0 */
    double hh_hysteresis_cm;       /* >= 0, < high_high_cm */
    uint64_t hh_trip_us;           /* interlock time within hh_window_us that trips; 0 = at once */
    /* sliding window of the high-high trip, >= hh_trip_us, > 0: the interlock's active time is summed over
     * it, so an interlock that releases and re-engages (a pump cycling against it) still trips */
    uint64_t hh_window_us;
    /* Predictive high-high (hh_predict): the interlock also engages when H1 plus the rise the pump flow
     * still in the lag can cause reaches high_high: with the command cut the flow q decays as
     * q exp(-t / Tc) and fills until it meets the outflow o = a1 sqrt(H1) + a3 sqrt(H1 - H2), a rise of
     * (1 + u) Tc (q - o - o ln(q / o)) / ((1 - u) A1) when q > o, else 0 (q the larger of the lagged
     * command and the feedback, u = hh_uncertainty on the lag and the area). At rest (q = o) it is 0.
     * Tank 2 needs no prediction: it fills only from tank 1 and stays below it. */
    bool hh_predict;
    double hh_uncertainty;    /* [0, 0.9) */
    double area1_cm2;         /* > 0 (used when hh_predict) */
    double a1, a3;            /* >= 0, cm^(5/2)/s */
    double low_low1_cm;       /* >= 0 */
    double fb_tolerance_cm3s; /* > 0 */
    uint64_t fb_time_us;      /* disagreement duration that trips */
    double pump_lag_s;        /* >= 0; 0 = compare with the command itself */
    /* [0, 0.9): the feedback is compared with the envelope of the command through the lags pump_lag_s
     * (1 -+ fb_lag_uncertainty): a drive whose lag is off by that much is not a PUMP_FEEDBACK fault */
    double fb_lag_uncertainty;
    /* [0, 0.9): and that envelope is widened to (1 -+ fb_gain_uncertainty) times itself: a drive whose flow
     * per unit of command is off by that much is not a PUMP_FEEDBACK fault */
    double fb_gain_uncertainty;
    double period_s; /* > 0, step period for the lag filter */
    /* Leaky bucket per stream: every E2E error adds 1, the bucket drains e2e_leak_per_s per second of
     * controller time, and a level of e2e_error_budget trips, so a sustained error rate above the leak
     * trips within budget / (rate - leak) however the errors interleave with good frames. */
    uint32_t e2e_error_budget; /* >= 1 */
    double e2e_leak_per_s;     /* >= 0, finite */
    /* Two sources on one ID (a duplicate node, a forger): a period in which a stream brought two or more
     * frames with a good CRC, one of them REPEATED or WRONG_SEQUENCE, adds 1 to a second bucket (same
     * leak); duplicate_limit trips DUPLICATE_NODE. A single sender sends at most one frame per period, so
     * loss never fills it. */
    uint32_t duplicate_limit; /* >= 1 */
    /* Rate check: more than max_frames_per_period frames with a good CRC per period, averaged over a window
     * of rate_window_us of controller time, is a second sender even if every counter is right. */
    uint64_t rate_window_us;      /* > 0 */
    double max_frames_per_period; /* > 0, finite */
} supervisor_config_t;

typedef enum {
    SUPERVISOR_OK = 0,
    /* a timeout is 0, e2e_error_limit 0, a level or tolerance not positive/finite, hysteresis >= high_high,
     * or period/lag not finite */
    SUPERVISOR_ERR_CONFIG,
    /* supervisor_request_reset outside SAFE: nothing to leave, ignored */
    SUPERVISOR_ERR_NOT_SAFE,
    /* supervisor_request_reset while a trip condition is present */
    SUPERVISOR_ERR_FAULTS_PERSIST,
} supervisor_status_t;

/* An EMCY the caller must send (one per transition to SAFE, and an error reset on leaving it). */
typedef struct {
    bool pending;
    uint16_t code;    /* SUPERVISOR_EMCY_* */
    uint8_t severity; /* SUPERVISOR_EMCY_SEVERITY_* */
    uint32_t info;    /* the CTRL_FAULT_* bit of the cause */
} supervisor_emcy_t;

typedef struct {
    supervisor_state_t state;
    bool pump_allowed;   /* RUN and no high-high interlock: the algorithm may drive the pump */
    bool interlock;      /* high-high interlock active (pump forced off) */
    bool entered_run;    /* this step moved to RUN: initialise the algorithm bumplessly */
    bool entered_safe;   /* this step moved to SAFE */
    uint32_t fault_bits; /* conditions present now, plus safe_cause while in SAFE */
    uint32_t safe_cause; /* one CTRL_FAULT_* bit, 0 if not in SAFE */
    supervisor_emcy_t emcy;
} supervisor_output_t;

typedef struct {
    uint64_t last_valid_us;
    bool have_valid;
    uint32_t consecutive_errors;
    bool error_this_period;
    double error_level;     /* E2E leaky bucket, errors */
    double duplicate_level; /* periods with two sources, leaky */
    uint32_t period_frames; /* frames with a good CRC since the last step */
    bool period_seq_error;  /* one of them REPEATED or WRONG_SEQUENCE */
    uint32_t window_frames; /* frames with a good CRC in the current rate window */
    bool rate_high;         /* the last complete rate window was above max_frames_per_period */
} supervisor_stream_state_t;

typedef struct {
    uint64_t last_us;
    bool seen;
    uint8_t nmt_state;
    bool fault_flag;
    bool foreign; /* its last NODE_INFO announced another protocol (supervisor_on_node_info) */
} supervisor_node_state_t;

typedef struct {
    uint64_t steps;
    uint64_t safe_entries;
    uint64_t resets_accepted;
    uint64_t resets_refused;
    uint64_t e2e_errors[SUPERVISOR_STREAM_COUNT];
} supervisor_stats_t;

typedef struct {
    supervisor_config_t cfg;
    supervisor_state_t state;
    uint32_t safe_cause;
    uint32_t warnings; /* one-period warnings set by the caller (supervisor_warn) */
    supervisor_stream_state_t streams[SUPERVISOR_STREAM_COUNT];
    supervisor_node_state_t nodes[SUPERVISOR_NODE_COUNT];
    double level_cm[2];
    uint8_t level_flags[2];
    uint8_t switch_state[2]; /* last valid LEVEL_SWITCH.Tank1/Tank2 (SUPERVISOR_SWITCH_*) */
    double pump_fb_cm3s;
    uint8_t pump_state;
    uint8_t pump_faults;
    double q_lagged_cm3s; /* command through the pump lag */
    double q_fast_cm3s;   /* command through the lag pump_lag_s (1 - fb_lag_uncertainty) */
    double q_slow_cm3s;   /* command through the lag pump_lag_s (1 + fb_lag_uncertainty) */
    bool have_lagged;
    bool mismatch;
    uint64_t mismatch_since_us;
    bool interlock;
    uint64_t interlock_since_us;
    /* interlock active time per slot of hh_window_us / SUPERVISOR_HH_SLOTS, the slot of time t at
     * (t / slot) % SUPERVISOR_HH_SLOTS; hh_slot_index says which slot number each holds */
    uint64_t hh_active_us[SUPERVISOR_HH_SLOTS];
    uint64_t hh_slot_index[SUPERVISOR_HH_SLOTS];
    uint64_t hh_last_us;
    bool hh_have_last;
    bool fb_due;              /* a SYNC was sent after the last valid PUMP_FB */
    uint64_t fb_due_since_us; /* the step time of the oldest such SYNC */
    uint32_t forced;          /* trip bits forced by supervisor_trip until the next reset */
    bool stepped;             /* a step ran: last_step_us is set */
    uint64_t last_step_us;    /* for the leak of the E2E buckets */
    uint64_t window_start_us; /* start of the current rate window */
    supervisor_emcy_t emcy;
    supervisor_stats_t stats;
} supervisor_t;

/* Validates cfg and starts in INIT with no data. self untouched on error. */
supervisor_status_t supervisor_init(supervisor_t *self, const supervisor_config_t *cfg);

/* A heartbeat of a node at controller time now_us. */
void supervisor_on_heartbeat(supervisor_t *self, supervisor_node_t node, uint8_t nmt_state, bool fault_flag,
                             uint64_t now_us);

/* A node's NODE_INFO: compatible false when it announced another protocol major or frame-layout hash than
 * this build's. Until a compatible one comes (the node rebooted with the right firmware) the node counts as
 * not OPERATIONAL: its heartbeat bit (HB_PUMP, HB_LEVEL1, HB_LEVEL2; HH_SWITCH for the switch node) is a trip
 * condition. A node that never sends NODE_INFO is not affected. */
void supervisor_on_node_info(supervisor_t *self, supervisor_node_t node, bool compatible);

/* A level frame (tank 1: LEVEL1, tank 2: LEVEL2) with the receiver's E2E verdict. INITIAL and OK with a
 * usable status (not SENSOR_FAULT, not NOT_READY, not UNDER_RANGE) refresh the stream's timeout and update
 * the level (an UNDER_RANGE frame is refused and LEVELn_IMPLAUSIBLE is a condition while it lasts);
 * REPEATED, WRONG_SEQUENCE and CRC_ERROR are E2E errors (consecutive count and leaky bucket; NONE and
 * TIMEOUT are ignored); INITIAL, OK, REPEATED and WRONG_SEQUENCE count for the duplicate and rate checks.
 * Returns true when level_cm was taken as the new valid level. */
bool supervisor_on_level(supervisor_t *self, int tank, double level_cm, uint8_t flags, e2e_verdict_t verdict,
                         uint64_t now_us);

/* A LEVEL_SWITCH frame: the states of the tank-1 and tank-2 switches (SUPERVISOR_SWITCH_*), its NotReady
 * bit and the receiver's verdict. Same verdict rules as levels: INITIAL and OK without NotReady refresh
 * the stream and update the states. Returns true when the states were taken. */
bool supervisor_on_level_switch(supervisor_t *self, uint8_t tank1, uint8_t tank2, bool not_ready,
                                e2e_verdict_t verdict, uint64_t now_us);

/* A PUMP_FB frame (state 0 stopped, 1 running, 2 fault; faults SUPERVISOR_PUMP_FAULT_*). Same verdict
 * rules as levels. Returns true when it was taken. */
bool supervisor_on_pump_fb(supervisor_t *self, double flow_cm3s, uint8_t state, uint8_t faults,
                           e2e_verdict_t verdict, uint64_t now_us);

/* A frame of a supervised stream that could not be decoded (wrong DLC, bad signal): an E2E error. */
void supervisor_on_bad_frame(supervisor_t *self, supervisor_stream_t stream);

/* Forces a trip condition (e.g. CTRL_FAULT_ALGORITHM); it stays until a reset is accepted. */
void supervisor_trip(supervisor_t *self, uint32_t fault_bit);

/* A warning bit shown in the next step's fault_bits only (e.g. CTRL_FAULT_LOCKSTEP_TIMEOUT). */
void supervisor_warn(supervisor_t *self, uint32_t warning_bits);

/* One period at now_us: evaluates watchdogs and interlocks, makes the transitions, fills *out. */
void supervisor_step(supervisor_t *self, uint64_t now_us, supervisor_output_t *out);

/* The pump command really sent this period (0 whenever the pump is off), for the feedback check. */
void supervisor_commanded(supervisor_t *self, double q_cmd_cm3s);

/* Leave SAFE. Accepted (SUPERVISOR_OK) only in SAFE with no trip condition present at now_us: the
 * supervisor goes to WAIT_FOR_NODES, the SAFE cause is cleared and an EMCY error reset is queued.
 * Otherwise SUPERVISOR_ERR_NOT_SAFE ("reset ignored: the controller is in RUN, not SAFE") or
 * SUPERVISOR_ERR_FAULTS_PERSIST ("reset refused: faults persist: LEVEL2_TIMEOUT (SAFE cause: ...)"), the
 * text in err (may be NULL), and the refusal is counted. */
supervisor_status_t supervisor_request_reset(supervisor_t *self, uint64_t now_us, tank_error_t *err);

/* Fixed text of a status. Never NULL. */
const char *supervisor_strerror(supervisor_status_t status);

/* The trip and warning conditions present at now_us (without state, cause or one-period warnings). */
uint32_t supervisor_conditions(const supervisor_t *self, uint64_t now_us);

/* Writes the names of the bits (e.g. "LEVEL1_TIMEOUT, HB_PUMP") into buf. Returns buf. */
const char *supervisor_fault_names(uint32_t bits, char *buf, size_t size);

/* "INIT", "WAIT_FOR_NODES", "RUN", "SAFE". */
const char *supervisor_state_name(supervisor_state_t state);

static inline supervisor_state_t supervisor_state(const supervisor_t *self)
{
    return self->state;
}

/* Last valid level of tank 1 or 2 in cm (NaN before the first). */
double supervisor_level_cm(const supervisor_t *self, int tank);

/* The rise of H1 the predictive high-high allows for (cm, >= 0; 0 when hh_predict is off or H1 unknown):
 * the interlock engages at H1 >= high_high - this. */
double supervisor_hh_rise_cm(const supervisor_t *self);

#endif
