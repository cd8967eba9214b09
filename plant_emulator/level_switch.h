/*
 * level_switch: the emulated independent high-high level switches of both tanks (CAN node SWITCH), one
 * float-type switch per tank read by one discrete I/O node. docs/level_switch.md says what the real rig must
 * provide and how this emulation maps to it.
 *
 * Each switch looks at the TRUE level of its tank (the model's state, never a level sensor's reading, which
 * may be the faulty part), once per plant step:
 *
 *     trips    when level >= trip_cm[i]                  has held for debounce_s (continuously)
 *     releases when level <  trip_cm[i] - hysteresis_cm  has held for debounce_s (continuously)
 *
 * so a single-sample splash neither trips nor releases it, and the contact does not chatter at the point.
 * The debounce runs in plant time (us), so lockstep runs are exact.
 *
 * What the node reports per tank (LEVEL_SWITCH.Tank1/Tank2, the DBC's SwitchState table) and what its
 * hard-wired output to the pump drive's enable does (the trip output, level_switch_trip_output):
 *
 *     fault          reported state                  trip output (drive disabled)
 *     none           TRIPPED when tripped, else HEALTHY    while TRIPPED
 *     stuck_healthy  HEALTHY, whatever the level      never: the dangerous undetected failure
 *     spurious_trip  TRIPPED, whatever the level      always
 *     wire_break     FAULT (line monitoring sees it)  always: an open loop disables the drive (fail safe)
 *
 * A dead node (level_switch_set_dead) sends nothing on CAN; its contacts are wired to the drive without it,
 * so the trip output keeps working. The debounce keeps following the level underneath every fault, so a
 * fault that ends leaves the switch in the state the level gives.
 *
 * Pure: no allocation, no I/O, no global state. The caller owns every level_switch_t.
 */
#ifndef TANK_LEVEL_SWITCH_H
#define TANK_LEVEL_SWITCH_H

#include <stdbool.h>
#include <stdint.h>

/* Values of LEVEL_SWITCH.Tank1/Tank2 (the DBC's SwitchState table; plant_runner checks they agree). */
typedef enum {
    LEVEL_SWITCH_HEALTHY = 0,
    LEVEL_SWITCH_TRIPPED = 1,
    LEVEL_SWITCH_FAULT = 2,
} level_switch_state_t;

/* Injected faults of one switch (switch.fault1 / switch.fault2). */
typedef enum {
    LEVEL_SWITCH_FAULT_NONE = 0,
    LEVEL_SWITCH_FAULT_STUCK_HEALTHY = 1,
    LEVEL_SWITCH_FAULT_SPURIOUS_TRIP = 2,
    LEVEL_SWITCH_FAULT_WIRE_BREAK = 3,
} level_switch_fault_t;

typedef enum {
    LEVEL_SWITCH_OK = 0,
    LEVEL_SWITCH_ERR_TRIP,       /* a trip_cm not in (0, 50] cm */
    LEVEL_SWITCH_ERR_HYSTERESIS, /* hysteresis_cm not in [0, 10] cm, or not below both switch points */
    LEVEL_SWITCH_ERR_DEBOUNCE,   /* debounce_s not in [0, 10] s */
    LEVEL_SWITCH_ERR_FAULT,      /* unknown fault code or tank index not 0 or 1 */
} level_switch_status_t;

typedef struct {
    double trip_cm[2];    /* switch points of tank 1 and tank 2, (0, 50] cm */
    double hysteresis_cm; /* release below trip_cm - hysteresis_cm, [0, 10] cm and below both points */
    double debounce_s;    /* time the condition must hold to trip or to release, [0, 10] s */
} level_switch_config_t;

typedef struct {
    level_switch_config_t cfg;
    uint64_t debounce_us;
    bool tripped[2];  /* debounced state from the true level (what a healthy switch reports) */
    bool changing[2]; /* the level asks for the other state since change_since_us */
    uint64_t change_since_us[2];
    level_switch_fault_t fault[2];
    bool dead;         /* node silent on CAN */
    uint64_t trips[2]; /* cumulative trips from the level (not from faults) */
} level_switch_t;

/* Validates cfg (see level_switch_status_t) and starts with both switches HEALTHY, no fault, alive. */
level_switch_status_t level_switch_init(level_switch_t *self, const level_switch_config_t *cfg);

/* One plant step at plant time now_us with the true levels of tank 1 and 2 (cm). */
void level_switch_step(level_switch_t *self, uint64_t now_us, const double true_level_cm[2]);

/* Starts or ends a fault of switch `tank` (0: tank 1, 1: tank 2). */
level_switch_status_t level_switch_set_fault(level_switch_t *self, unsigned tank, level_switch_fault_t fault);

/* Node fault: a dead node sends no frame and no heartbeat (the trip output still works). */
void level_switch_set_dead(level_switch_t *self, bool dead);

bool level_switch_dead(const level_switch_t *self);

/* What the node reports for switch `tank` now (HEALTHY for a tank index other than 0, 1). */
level_switch_state_t level_switch_state(const level_switch_t *self, unsigned tank);

/* The hard-wired output to the pump drive's enable: true while either switch's loop is open (TRIPPED by
 * the level or a spurious trip, or a wire break). */
bool level_switch_trip_output(const level_switch_t *self);

/* "none", "stuck_healthy", "spurious_trip", "wire_break"; NULL for an unknown code. */
const char *level_switch_fault_name(level_switch_fault_t fault);

const char *level_switch_strerror(level_switch_status_t status);

#endif
