/*
 * controller: one control period of tank-controller, independent of sockets and clocks.
 *
 * It owns the supervisor, both algorithms (PID and fuzzy PID, from controller/algorithms) and the
 * setpoint. main.c feeds it decoded frames (controller_on_*), commands (controller_request_*, events) and
 * calls controller_step() once per period with the controller time; the frames it sends go out through
 * a controller_bus_t, so tests drive it with a fake bus and fake time.
 *
 * Each step: level monitor (controller/level_monitor.h; in RUN its findings are supervisor trips) ->
 * supervisor step -> algorithm (only when the supervisor allows the pump) -> PUMP_CMD ->
 * EMCY (on a transition to/from SAFE) -> CTRL_STATUS -> HEARTBEAT (every 100 ms) -> SYNC(cycle mod 256).
 * The SYNC ends the period: in lockstep the plant advances one period on it with the PUMP_CMD just sent,
 * and its PUMP_FB echoing this counter completes the period (controller_lockstep_done()).
 *
 * Outputs by state:  INIT/WAIT_FOR_NODES: flow 0, enable off, mode AUTO;  RUN: the algorithm's flow,
 * enable on (flow 0, enable off while the high-high interlock holds);  SAFE: flow 0, enable off, mode SAFE.
 *
 * Algorithms: pid (fixed gains, [pid]), fuzzy (fuzzy PID; fuzzy.rule_base paper: the .fis gives the gains,
 * improved: the .fis gives factors on the [schedule] gains at the measured H2), scheduled_pid (the [pid]
 * structure with derivative on measurement, weight schedule.b and the [schedule] gains at the measured H2,
 * changed every period with PID_RETUNE_BUMPLESS). control.feedforward adds the steady-state pump flow of the
 * setpoint to whichever runs; the algorithm's output range is then shifted by it, so its integral holds only
 * the correction (docs/controller.md).
 *
 * Bumpless: entering RUN starts the active algorithm at the steady-state flow of the measured H2
 * (control.start = steady) or 0; switching algorithms in RUN starts the new one at the output applied
 * last period (its reset API), so the command is continuous. While the interlock holds the pump off, the
 * algorithm tracks the applied 0 so its integral does not wind up.
 *
 * Modes (control.mode, docs/autotune.md): auto runs the algorithm; manual holds the flow manual.q open
 * loop; autotune runs a relay test (relay_tune.h) around the setpoint with the bias = the flow applied
 * when it starts (at RUN entry: the control.start flow), and when it ends hands over (autotune.after:
 * manual at the measured bias, or the PID with the rule's gains). Switching is bumpless: to manual holds
 * the applied flow, to auto starts the algorithm at it (its reset API), to autotune biases the relay at
 * it. The supervisor acts as always: an interlock or SAFE during a test ends it (no result) and leaves
 * manual mode at the bias.
 *
 * No allocation; a controller_t is ~200 kB (two fuzzy engines' tables): allocate it at start-up.
 */
#ifndef TANK_CONTROLLER_H
#define TANK_CONTROLLER_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "controller_config.h"
#include "e2e.h"
#include "fuzzy_pid.h"
#include "gain_schedule.h"
#include "level_monitor.h"
#include "pid.h"
#include "relay_tune.h"
#include "supervisor.h"
#include "tank_error.h"
#include "tank_config.h"
#include "tank_config_events.h"

/* Errors (CONTRIBUTING.md, "Errors": a process). A command that is refused returns its cause and fills
 * the caller's tank_error_t (may be NULL) with the text the operator sees, e.g. "setpoint rejected,
 * keeping 9 cm: ..."; a command carried out returns CONTROLLER_OK and says what it did in a
 * controller_report_t (may be NULL), e.g. "setpoint 9 cm -> 14 cm". */
typedef enum {
    CONTROLLER_OK = 0,
    /* controller_init: the configuration, the bus interface or the fuzzy system is refused */
    CONTROLLER_ERR_CONFIG,
    /* the setpoint is refused (controller_setpoint_check); the old one stays */
    CONTROLLER_ERR_SETPOINT,
    /* the algorithm asked for is not a controller_algorithm_t value */
    CONTROLLER_ERR_ALGORITHM,
    /* the new algorithm could not start at the current output: ALGORITHM fault, SAFE next period */
    CONTROLLER_ERR_ALGORITHM_START,
    /* the reset is ignored (not in SAFE) or refused (a trip condition persists) */
    CONTROLLER_ERR_RESET,
    /* a command frame is dropped because of its E2E verdict */
    CONTROLLER_ERR_DROPPED,
    /* an unknown command kind, or an event key that is not the controller's */
    CONTROLLER_ERR_COMMAND,
    /* bus: this frame was not sent (refused by the encoder, TX queue full); the run goes on */
    CONTROLLER_ERR_SEND,
    /* bus: gone for good; the process should stop (exit 1) */
    CONTROLLER_ERR_BUS,
    /* the mode asked for is not a controller_mode_t, or the relay test cannot start (err says why) */
    CONTROLLER_ERR_MODE,
    /* the manual flow is not a number in 0 .. pump.q_max */
    CONTROLLER_ERR_MANUAL_Q,
    /* bus: the PUMP_CMD could not be encoded and a pump-off one (flow 0, enable off) went out instead;
     * controller_step trips OUTPUT_INVALID */
    CONTROLLER_ERR_OUTPUT,
} controller_status_t;

/* Fixed text of a status. Never NULL. */
const char *controller_strerror(controller_status_t status);

/* What a command carried out did: one log line. */
#define CONTROLLER_REPORT_MAX 256u
typedef struct {
    char text[CONTROLLER_REPORT_MAX]; /* "" when the command was refused */
} controller_report_t;

/* The log line of a command's outcome: report->text after CONTROLLER_OK, else err->message. */
static inline const char *controller_outcome(controller_status_t status, const controller_report_t *report,
                                             const tank_error_t *err)
{
    return status == CONTROLLER_OK ? report->text : err->message;
}

/* Frames the controller sends, in physical units. Each returns CONTROLLER_OK, CONTROLLER_ERR_SEND (this
 * frame is lost: counted and shown as CTRL_FAULT_TX_ERROR in the next period) or CONTROLLER_ERR_BUS (the
 * bus is gone: counted the same way, and controller_step reports it). */
typedef struct {
    controller_status_t (*send_pump_cmd)(void *user, double flow_cm3s, bool enable, bool safe_mode);
    controller_status_t (*send_sync)(void *user, uint8_t counter);
    controller_status_t (*send_status)(void *user, uint8_t state, uint8_t algorithm, double setpoint_cm,
                                       uint32_t faults);
    controller_status_t (*send_emcy)(void *user, uint16_t code, uint8_t severity, uint32_t info);
    controller_status_t (*send_heartbeat)(void *user, uint8_t nmt_state, bool fault);
    void *user;
} controller_bus_t;

/* |integral| limit of the scheduled PID, cm^3/s (controller.c, scheduled_init). */
#define CONTROLLER_SCHEDULE_INTEGRAL_LIMIT 10000.0

/* Controller heartbeat period (the DBC's GenMsgCycleTime, 500 ms; controller_node.c checks it) and its NMT
 * state while running. */
#define CONTROLLER_HEARTBEAT_US 500000u
#define CONTROLLER_NMT_OPERATIONAL SUPERVISOR_NMT_OPERATIONAL

/* What the last step did (telemetry: controller_status_t without the timing fields). */
typedef struct {
    uint64_t t_us;  /* controller time of the step */
    uint64_t cycle; /* period counter; SYNC counter = cycle mod 256 */
    double setpoint_cm;
    double h1_cm; /* last valid levels (NaN before the first) */
    double h2_cm;
    double error_cm; /* setpoint - h2 */
    double q_cmd_cm3s;
    double q_pump_fb_cm3s;
    pid_gains_t gains; /* in use this period */
    pid_terms_t terms; /* of the active algorithm's last update */
    supervisor_state_t state;
    controller_algorithm_t algorithm;
    bool pump_enable;
    uint32_t fault_bits;
    uint32_t safe_cause;
    uint64_t fuzzy_no_rule; /* cumulative */
    controller_mode_t mode;
    relay_tune_phase_t tune_phase; /* of the last relay test (RUNNING also before the first) */
    uint32_t tune_ends;            /* relay tests ended so far (result or not): a change means a new end */
} controller_telemetry_t;

typedef struct {
    uint64_t setpoints_accepted;
    uint64_t setpoints_rejected;
    uint64_t algorithm_switches;
    uint64_t tx_errors;
    uint64_t lockstep_timeouts;
} controller_stats_t;

typedef struct {
    controller_config_t cfg;
    controller_bus_t bus;
    supervisor_t sup;
    level_monitor_t monitor; /* [plausibility] checks; their findings trip the supervisor in RUN */
    double reading_cm[2];    /* last E2E-valid level readings as received (NaN before the first) */
    bool reading_usable[2];  /* that reading had no SensorFault, NotReady or UnderRange */
    pid_controller_t pid;
    fuzzy_pid_t fuzzy;
    pid_controller_t sched_pid; /* scheduled_pid: gains from schedule at the measured H2 */
    gain_schedule_t schedule;   /* [schedule]; also the improved fuzzy PID's base gains */
    controller_algorithm_t algorithm;
    double setpoint_cm;
    bool setpoint_rejected; /* CTRL_FAULT_SETPOINT_REJECTED until the next accepted setpoint */
    bool tx_error;          /* a send failed this period */
    double u_applied;       /* flow sent last period, cm^3/s (0 when the pump was off) */
    pump_curve_t curve;     /* [pump] dead band and curve: flow -> the drive's command and back */
    double q_expected;      /* flow the drive should deliver for last period's command, cm^3/s */
    uint64_t cycle;
    uint8_t sync_sent;
    bool have_sync;
    uint8_t sync_echo;
    bool have_echo;
    uint64_t next_heartbeat_us;
    controller_telemetry_t telemetry;
    controller_stats_t stats;
    /* manual mode and relay autotuning */
    controller_mode_t mode;
    double manual_q;   /* cm^3/s */
    relay_tune_t tune; /* the last test */
    bool tune_running;
    uint32_t tune_ends;
    tank_error_t tune_why; /* why the last test ended without a result ("" after a result) */
} controller_t;

/* Validates cfg (controller_config_check, algorithm configs) and initialises in INIT. fis is the loaded
 * fuzzy system (copied; the caller may free it afterwards). bus functions must all be set. On
 * CONTROLLER_ERR_CONFIG err names the problem: controller_config_check's message, "[pid]: " or
 * "[fuzzy]: " and the algorithm's, or the missing bus function or fuzzy system. */
controller_status_t controller_init(controller_t *self, const controller_config_t *cfg,
                                    const fuzzy_config_t *fis, const controller_bus_t *bus,
                                    tank_error_t *err);

/* ---- received frames (now_us: controller time of reception, us) ----
 * Each hands the decoded frame and its E2E verdict to the supervisor (supervisor.h has the verdict rules);
 * none fails: a frame that cannot be used is counted as an E2E error or ignored. */

/* HEARTBEAT of PUMP, LEVEL1 or LEVEL2: NMT state (5 = OPERATIONAL) and the node's fault flag. */
void controller_on_heartbeat(controller_t *self, supervisor_node_t node, uint8_t nmt_state, bool fault,
                             uint64_t now_us);
/* LEVEL1 (tank 1) or LEVEL2 (tank 2): level in cm (0..50), flags SUPERVISOR_LEVEL_* (= RIG_LEVEL_*). */
void controller_on_level(controller_t *self, int tank, double level_cm, uint8_t flags, e2e_verdict_t verdict,
                         uint64_t now_us);
/* PUMP_FB: delivered flow in cm^3/s, drive state (0 stopped, 1 running, 2 fault), faults
 * SUPERVISOR_PUMP_FAULT_*, and the SYNC counter it answers (lockstep completion, controller_lockstep_done).
 */
void controller_on_pump_fb(controller_t *self, double flow_cm3s, uint8_t state, uint8_t faults,
                           uint8_t sync_echo, e2e_verdict_t verdict, uint64_t now_us);
/* A frame of a supervised stream that did not decode (wrong DLC, bad CRC, signal out of range). */
void controller_on_bad_frame(controller_t *self, supervisor_stream_t stream);

/* ---- commands ---- */

/* An operator command, whatever its source: LCM TANK_CONTROLLER_CMD, CAN SETPOINT_CMD / CTRL_CMD, or an
 * events file. Every source goes through controller_command(), so they behave the same. */
typedef enum {
    CONTROLLER_CMD_SETPOINT,  /* controller_request_setpoint(setpoint_cm) */
    CONTROLLER_CMD_RESET,     /* controller_request_reset() */
    CONTROLLER_CMD_ALGORITHM, /* controller_request_algorithm(algorithm) */
    CONTROLLER_CMD_MODE,      /* controller_request_mode(mode) */
    CONTROLLER_CMD_MANUAL_Q,  /* controller_request_manual_flow(flow_cm3s) */
} controller_command_kind_t;

typedef struct {
    controller_command_kind_t kind;
    double setpoint_cm; /* CONTROLLER_CMD_SETPOINT: requested H2, cm */
    int algorithm;      /* CONTROLLER_CMD_ALGORITHM: a controller_algorithm_t value (others are refused) */
    int mode;           /* CONTROLLER_CMD_MODE: a controller_mode_t value */
    double flow_cm3s;   /* CONTROLLER_CMD_MANUAL_Q: manual pump flow, 0 .. pump.q_max */
} controller_command_t;

/* Carries out cmd at controller time now_us with the request function of its kind and returns its result
 * (done: what it did; err: why it was refused). CONTROLLER_ERR_COMMAND for an unknown kind. */
controller_status_t controller_command(controller_t *self, const controller_command_t *cmd, uint64_t now_us,
                                       controller_report_t *done, tank_error_t *err);

/* A command that arrived in an E2E-protected CAN frame (SETPOINT_CMD, CTRL_CMD): carried out by
 * controller_command() when the verdict is INITIAL, OK or WRONG_SEQUENCE (on-demand streams: the newest
 * command counts, lost ones do not matter); REPEATED (a duplicate), CRC_ERROR and the others drop it
 * (CONTROLLER_ERR_DROPPED, err "dropped: E2E REPEATED"). */
controller_status_t controller_on_command_frame(controller_t *self, const controller_command_t *cmd,
                                                e2e_verdict_t verdict, uint64_t now_us,
                                                controller_report_t *done, tank_error_t *err);

/* New setpoint: accepted if controller_setpoint_check passes, else CONTROLLER_ERR_SETPOINT ("setpoint
 * rejected, keeping 9 cm: <the check's message>"): the old setpoint stays, the rejection is counted and
 * CTRL_FAULT_SETPOINT_REJECTED is shown until the next accepted one. */
controller_status_t controller_request_setpoint(controller_t *self, double h2_cm, controller_report_t *done,
                                                tank_error_t *err);

/* Switches the algorithm (bumpless in RUN; asking for the active one is accepted and changes nothing).
 * CONTROLLER_ERR_ALGORITHM for a value that is not a controller_algorithm_t, CONTROLLER_ERR_ALGORITHM_START
 * when the new one cannot start at the current output (the supervisor trips: ALGORITHM fault). */
controller_status_t controller_request_algorithm(controller_t *self, int algorithm, controller_report_t *done,
                                                 tank_error_t *err);

/* Switches the mode (bumpless, see the file comment); asking for the active one changes nothing.
 * CONTROLLER_ERR_MODE for a value that is not a controller_mode_t, or when the relay test refuses to start
 * (err: relay_tune's message, e.g. the bias outside the pump range); the mode then stays. Leaving a
 * running test stops it without a result. */
controller_status_t controller_request_mode(controller_t *self, int mode, controller_report_t *done,
                                            tank_error_t *err);

/* Manual mode's flow (cm^3/s, 0 .. pump.q_max; CONTROLLER_ERR_MANUAL_Q otherwise). Takes effect at once
 * in manual mode; in the other modes it is kept for a run that starts in manual. */
controller_status_t controller_request_manual_flow(controller_t *self, double flow_cm3s,
                                                   controller_report_t *done, tank_error_t *err);

/* The last relay test (its phase, result and gains: relay_tune.h); why it ended without a result is in
 * controller_autotune_why (""). */
static inline const relay_tune_t *controller_autotune(const controller_t *self)
{
    return &self->tune;
}

static inline const char *controller_autotune_why(const controller_t *self)
{
    return self->tune_why.message;
}

/* Leave SAFE (supervisor_request_reset): done "reset accepted: SAFE (cause X) -> WAIT_FOR_NODES", or
 * CONTROLLER_ERR_RESET with the supervisor's message. */
controller_status_t controller_request_reset(controller_t *self, uint64_t now_us, controller_report_t *done,
                                             tank_error_t *err);

/* An event from an events file (setpoint.h2, control.algorithm, control.mode, manual.q, supervisor.reset),
 * carried out by controller_command(). Returns the request's result; other run-time keys are not controller
 * keys (CONTROLLER_ERR_COMMAND, err says so). supervisor.reset 0 does nothing and is accepted. */
controller_status_t controller_apply_event(controller_t *self, const tank_config_event_t *event,
                                           uint64_t now_us, controller_report_t *done, tank_error_t *err);

/* Realtime/scaled: the process did not run for longer than time.stall_timeout (the node measured the gap):
 * the STALL trip, so the next controller_step goes to SAFE and computes no output from the data of before
 * the gap. Cleared by a reset. */
void controller_note_stall(controller_t *self);

/* Lockstep: the period advanced without PUMP_FB (shown as CTRL_FAULT_LOCKSTEP_TIMEOUT next step). */
void controller_note_lockstep_timeout(controller_t *self);

/* ---- the period ---- */

/* One control period at controller time now_us (see the file comment). Every frame of the period is
 * attempted whatever the bus says; CONTROLLER_ERR_BUS when a send reported the bus gone, else
 * CONTROLLER_OK (a lost frame is only counted and shown as CTRL_FAULT_TX_ERROR). */
controller_status_t controller_step(controller_t *self, uint64_t now_us);

/* Shutdown: sends PUMP_CMD flow 0, enable off, mode SAFE (no SYNC). Returns the bus's result. */
controller_status_t controller_shutdown(controller_t *self);

/* Lockstep: true once PUMP_FB echoed the SYNC of the last step. */
bool controller_lockstep_done(const controller_t *self);

static inline const controller_telemetry_t *controller_telemetry(const controller_t *self)
{
    return &self->telemetry;
}

#endif
