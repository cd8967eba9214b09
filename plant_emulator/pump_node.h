/*
 * pump_node: the emulated pump drive (CAN node PUMP): command handling, drive watchdog, injected faults
 * and the content of its PUMP_FB frame.
 *
 * The drive follows the last VALID command (a PUMP_CMD frame whose E2E check said OK; the caller filters,
 * invalid frames never reach pump_node_command). Its output is the flow command Qc (cm^3/s) for the
 * actuator eq. (25) of the plant model, whose state is the flow actually delivered.
 *
 *     c  = clamp(flow_cm3s, 0, qmax_cm3s)
 *     Qc = min(gain * curve(c), qmax_cm3s)  if enabled, in mode AUTO, the watchdog has not tripped and
 *                                           c >= dead_band_cm3s
 *        = 0                                 c below the dead band (the drive does not start: a real pump's
 *                                            minimum speed, or the static head it cannot lift), or otherwise
 *                                            (mode SAFE: the controller's safe state; the drive ramps to 0
 *                                            through the actuator lag and ignores the flow)
 *
 * curve is the drive's pump curve, delivered flow against commanded flow: linear interpolation through the
 * curve_n points (curve_cmd_cm3s[i], curve_flow_cm3s[i]), the end values held beyond the first and the last
 * point. curve_n = 0 is the ideal drive, curve(c) = c (the emulator's default, so nominal runs stay what they
 * were; the points (0, 0) and (300, 300) give the same flows bit for bit).
 *
 * Watchdog (a real drive's command timeout): armed by the first valid command; when no valid command has
 * arrived for watchdog_s, it trips: Qc = 0 and the status says WATCHDOG. It clears at the next valid
 * command (the drive follows commands again). Time is the plant's (us), so lockstep runs are exact.
 *
 * Hard-wired high-high trip (pump_node_set_interlock: the input of the drive's enable that the level
 * switches open, not a CAN signal): while it is open, Qc = 0 whatever the controller commands and whatever
 * fault is injected (the enable removes the motor's torque, below the speed control that the faults break).
 * The drive then stays off (latched) until the input has closed AND a valid command asks for no flow
 * (enable off, mode SAFE or flow 0) arriving after that: no automatic restart at the commanded flow when
 * the level falls back below the release point. The feedback says interlocked all the while.
 *
 * Injected faults (pump_node_set_fault):
 *   STUCK  the drive keeps delivering the flow it had when the fault started (Qc = that flow), whatever is
 *          commanded and even after a watchdog trip; it reports what the flow meter measures.
 *   DEAD   the motor delivers nothing (Qc = 0) while the status keeps reporting running/enabled as if it
 *          followed the command.
 *   RUNAWAY  the drive delivers fault_magnitude cm^3/s more than commanded (Qc = min(cmd + X, qmax)) while it
 *          follows; disabling it, mode SAFE and the watchdog still stop it (its enable is a safe torque off
 *          input, not part of the faulty speed loop).
 *   REVERSED the drive is wired the wrong way: the impeller turns backwards and pumps the commanded flow out
 *          of tank 1 back to the reservoir. Qc = 0 for the actuator model and pump_node_reverse_cm3s() gives
 *          the flow drawn from tank 1 (the caller enters it as an outflow of tank 1); the flow meter sees no
 *          forward flow.
 * Whether the drive's self-diagnosis announces a fault (fault bit, heartbeat fault flag, EMCY) is the
 * caller's choice (pump.fault_reported); this module only keeps the fault.
 *
 * Pure: no allocation, no I/O, no global state. The caller owns every pump_node_t.
 */
#ifndef TANK_PUMP_NODE_H
#define TANK_PUMP_NODE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

typedef enum {
    PUMP_NODE_FAULT_NONE = 0,
    PUMP_NODE_FAULT_STUCK = 1,
    PUMP_NODE_FAULT_DEAD = 2,
    PUMP_NODE_FAULT_RUNAWAY = 3,
    PUMP_NODE_FAULT_REVERSED = 4,
} pump_node_fault_t;

typedef enum {
    PUMP_NODE_OK = 0,
    PUMP_NODE_ERR_WATCHDOG,  /* watchdog_s not in [0.001, 60] s */
    PUMP_NODE_ERR_QMAX,      /* qmax_cm3s not in (0, 1e6] cm^3/s */
    PUMP_NODE_ERR_COMMAND,   /* flow not finite or unknown mode (command ignored) */
    PUMP_NODE_ERR_FAULT,     /* unknown fault code or non-finite flow */
    PUMP_NODE_ERR_GAIN,      /* gain not in [0.1, 10] */
    PUMP_NODE_ERR_CURVE,     /* curve_n is 1 or above PUMP_NODE_CURVE_MAX; a point outside [0, 300] cm^3/s or
                              * not finite; commands not strictly increasing; flows decreasing */
    PUMP_NODE_ERR_DEAD_BAND, /* dead_band_cm3s not in [0, 300] cm^3/s */
} pump_node_status_t;

/* Most points of a pump curve. */
#define PUMP_NODE_CURVE_MAX 8u
/* Commands and flows of a curve lie in [0, PUMP_NODE_CURVE_LIMIT_CM3S] (the PUMP_CMD/PUMP_FB range). */
#define PUMP_NODE_CURVE_LIMIT_CM3S 300.0

/* What pump_node_update observed this step. */
typedef enum {
    PUMP_NODE_EVENT_NONE = 0,
    PUMP_NODE_EVENT_WATCHDOG_TRIP = 1,  /* valid commands stopped: Qc forced to 0 */
    PUMP_NODE_EVENT_WATCHDOG_CLEAR = 2, /* a valid command arrived after a trip */
} pump_node_event_t;

typedef struct {
    double watchdog_s;     /* command timeout, [0.001, 60] s */
    double qmax_cm3s;      /* drive limit, (0, 1e6] cm^3/s */
    double gain;           /* flow delivered per unit commanded, [0.1, 10] (1: ideal; an off-nominal drive) */
    double dead_band_cm3s; /* commands below it give no flow, [0, 300] cm^3/s (0: none) */
    size_t curve_n;        /* points of the pump curve: 0 (ideal, curve(c) = c) or 2 .. PUMP_NODE_CURVE_MAX */
    double curve_cmd_cm3s[PUMP_NODE_CURVE_MAX];  /* commanded flow, strictly increasing, [0, 300] cm^3/s */
    double curve_flow_cm3s[PUMP_NODE_CURVE_MAX]; /* flow delivered there, non-decreasing, [0, 300] cm^3/s */
} pump_node_config_t;

/* Content of the PUMP_FB frame apart from the SYNC echo. */
typedef struct {
    double flow_cm3s;        /* flow actually delivered (flow meter) */
    bool enabled;            /* drive enabled by the last valid command and not tripped */
    bool running;            /* motor running (enabled with a flow command > 0; DEAD still says so) */
    bool watchdog_tripped;   /* the watchdog has tripped and no valid command came since */
    bool interlocked;        /* the hard-wired high-high trip holds the drive off (open or latched) */
    pump_node_fault_t fault; /* injected fault in force */
} pump_node_feedback_t;

typedef struct {
    pump_node_config_t cfg;
    uint64_t watchdog_us;
    bool have_command; /* the watchdog is armed */
    uint64_t last_command_us;
    double cmd_flow_cm3s; /* last valid command, clamped */
    bool cmd_enable;
    uint8_t cmd_mode;
    bool tripped;
    bool clear_pending; /* a command after a trip: report WATCHDOG_CLEAR at the next update */
    pump_node_fault_t fault;
    double stuck_flow_cm3s;
    double fault_magnitude_cm3s; /* RUNAWAY: flow above the command */
    bool interlock_open;         /* the high-high trip input is open now */
    bool interlock_latched;      /* held off since the input opened, until closed + a no-flow command */
    uint64_t interlock_trips;    /* cumulative openings of the input */
    uint64_t valid_commands;     /* cumulative */
    uint64_t watchdog_trips;     /* cumulative */
} pump_node_t;

pump_node_status_t pump_node_init(pump_node_t *self, const pump_node_config_t *cfg);

/* Values of PUMP_CMD.Mode. */
#define PUMP_NODE_MODE_AUTO 0u
#define PUMP_NODE_MODE_SAFE 1u

/* A valid PUMP_CMD received at plant time now_us: flow (cm^3/s, clamped to [0, qmax]), enable and mode
 * (PUMP_NODE_MODE_*). A non-finite flow or an unknown mode returns PUMP_NODE_ERR_COMMAND and does not count
 * as a command (the watchdog keeps running). */
pump_node_status_t pump_node_command(pump_node_t *self, uint64_t now_us, double flow_cm3s, bool enable,
                                     uint8_t mode);

/* Runs the watchdog at plant time now_us (call once per plant step, before the model advances). */
pump_node_event_t pump_node_update(pump_node_t *self, uint64_t now_us);

/* Starts or ends a fault. actual_flow_cm3s is the flow being delivered now (what STUCK holds). */
pump_node_status_t pump_node_set_fault(pump_node_t *self, pump_node_fault_t fault, double actual_flow_cm3s);

/* RUNAWAY's excess flow (cm^3/s, finite, >= 0; PUMP_NODE_ERR_FAULT otherwise). Takes effect at once. */
pump_node_status_t pump_node_set_fault_magnitude(pump_node_t *self, double magnitude_cm3s);

/* The hard-wired high-high trip input at this plant step: true while the switches' loop is open. */
void pump_node_set_interlock(pump_node_t *self, bool open);

/* The trip holds the drive off now (input open, or latched until a no-flow command). */
bool pump_node_interlocked(const pump_node_t *self);

/* The drive's steady flow for a command c (cm^3/s, clamped to [0, qmax]) while it follows, without faults:
 * 0 below the dead band, else min(gain * curve(c), qmax). What pump_node_qc gives for a followed command. */
double pump_node_delivered_cm3s(const pump_node_config_t *cfg, double flow_cm3s);

/* The flow command for the actuator model now (cm^3/s). */
double pump_node_qc(const pump_node_t *self);

/* REVERSED: the flow the backwards-turning pump draws from tank 1 (cm^3/s, >= 0); 0 for every other fault. */
double pump_node_reverse_cm3s(const pump_node_t *self);

/* Fills the feedback for the flow actually delivered (cm^3/s, from the model). */
void pump_node_feedback(const pump_node_t *self, double actual_flow_cm3s, pump_node_feedback_t *out);

/* "none", "stuck", "dead", "runaway", "reversed"; NULL for an unknown code. */
const char *pump_node_fault_name(pump_node_fault_t fault);

const char *pump_node_strerror(pump_node_status_t status);

#endif
