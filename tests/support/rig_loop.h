/*
 * rig_loop: the closed loop of the controller-level unit tests, in process and in lockstep as tank-plant
 * runs it over CAN. A real controller_t, configured through the same "section.key=value" path as
 * `tank-controller --set` and the [controller] set table of `hil run`, on a recording bus; the real plant
 * model (tank_model, CVODE; the nonlinear rig or the paper's linear plant) started at rest at the steady
 * state of a tank-2 level; and the nodes' reports the controller waits for: heartbeats of the pump and
 * both level nodes every 100 ms, both levels and the pump feedback echoing the last SYNC counter, all with
 * E2E_OK, every period. The sensors have no noise and no delay.
 *
 * One period (rig_loop_period), PERIOD 10 ms:
 *
 *     the controller steps at t_k (sends SYNC n and the pump command u(k)); the plant integrates
 *     [t_k, t_k+1] with u(k) (0 while the pump is disabled) and the disturbance flows; the nodes report
 *     the state at t_k+1
 *
 * Test support only (no process uses it): failures are CMocka failures (fail_msg, assert_*) of the test
 * that calls, naming the key or the call that failed. No global state; a loop is one heap block (the model
 * and the controller keep pointers into it, so it must not move), allocated by rig_loop_new and freed by
 * rig_loop_free; nothing is allocated per period.
 */
#ifndef RIG_LOOP_H
#define RIG_LOOP_H

#include <stdbool.h>
#include <stdint.h>

#include "controller.h"
#include "fis.h"
#include "tank_model.h"

#define RIG_LOOP_PERIOD_US 10000u
#define RIG_LOOP_PERIOD_S 0.01

typedef enum {
    RIG_LOOP_NONLINEAR, /* tank_model defaults (TANK_MODEL_NONLINEAR) */
    RIG_LOOP_LINEAR,    /* TANK_MODEL_LINEAR_PAPER with the numerator lin_num_cm_s_cm3 */
} rig_loop_plant_kind_t;

/* Where the linear plant is linearised (eq. (26) around its operating point). */
typedef enum {
    RIG_LOOP_OP_DEFAULT, /* the model's default operating point (13.60 cm, 9 cm, 95.64 cm^3/s) */
    RIG_LOOP_OP_AT_H2,   /* the nonlinear rig's steady state at the start level h2_cm */
} rig_loop_op_t;

/* An off-nominal plant: factors on the plant model's Table I values (0 means 1, the nominal plant). The
 * controller keeps its nominal configuration, so these are the model errors its checks must tolerate.
 * pump_gain: the drive follows the command through its lag and reports that flow (its flow meter agrees with
 * the command), but the water delivered is pump_gain times it (a worn impeller, a different head). */
typedef struct {
    double a1, a2, a3;   /* outlet coefficients */
    double area1, area2; /* cross sections A1, A2 */
    double tc;           /* pump lag Tc */
    double pump_gain;    /* delivered / reported flow */
} rig_loop_plant_factors_t;

typedef struct {
    rig_loop_plant_kind_t kind;
    rig_loop_plant_factors_t off;  /* zero-initialised: the nominal plant */
    double lin_num_cm_s_cm3;       /* linear only: the eq. (26) numerator, cm/s per cm^3/s */
    rig_loop_op_t lin_op;          /* linear only */
    const char *fis_path;          /* the paper rule base (controller/fis/fuzzy_pid.fis) */
    const char *improved_fis_path; /* loaded instead when fuzzy.rule_base = improved; may be NULL if unused */
} rig_loop_config_t;

/* What the recording bus keeps of the frames the controller sent last (the rest is not looked at). */
typedef struct {
    double flow;          /* pump command, cm^3/s */
    bool enable;          /* pump enable of that command */
    uint8_t sync_counter; /* last SYNC counter, echoed by the pump feedback */
    uint8_t state;        /* supervisor state of the last status frame (supervisor_state_t) */
} rig_loop_bus_t;

/* A level sensor between the plant and the controller: turns the true level of tank (1 or 2) at t_us into the
 * reported reading, and may set RIG_LEVEL_* status bits in *flags (0 on entry). NULL: the ideal sensor. */
typedef double (*rig_loop_sensor_fn)(void *user, int tank, double truth_cm, uint64_t t_us, uint8_t *flags);

/* Read the fields freely; write only qd1_cm3s/qd2_cm3s and sensor/sensor_user (applied from the next period
 * on). */
typedef struct {
    controller_config_t cfg; /* as configured; the controller was initialised from it */
    fuzzy_config_t fis;
    controller_t ctrl;
    rig_loop_bus_t bus;
    tank_model_config_t plant_cfg; /* the plant's configuration, its start state in h*_init/qp_init */
    tank_model_t plant;
    bool plant_up;
    uint64_t now_us;  /* time of the next controller step */
    double qd1_cm3s;  /* disturbance flow into tank 1 (negative: drained) */
    double qd2_cm3s;  /* disturbance flow into tank 2 */
    double pump_gain; /* rig_loop_config_t off.pump_gain (1 when nominal) */
    rig_loop_sensor_fn sensor;
    void *sensor_user;
    double reading_cm[2]; /* the last readings reported (after sensor) */
} rig_loop_t;

/* The recording bus's callbacks on rec, for a controller_init outside a rig_loop_t. */
controller_bus_t rig_loop_bus(rig_loop_bus_t *rec);

/* Applies "section.key=value" to cfg as --set does; fails the test with the schema's message. */
void rig_loop_set(controller_config_t *cfg, const char *assignment);

/* Defaults, setpoint.h2 = h2_cm, then the NULL-terminated assignments sets (NULL: none), the FIS of the
 * configured rule base; the plant at rest at the steady state of h2_cm (no disturbance); the controller
 * initialised, not stepped yet. Never NULL (fails the test instead). */
rig_loop_t *rig_loop_new(const rig_loop_config_t *c, double h2_cm, const char *const *sets);

/* Frees l and its plant; NULL is allowed. */
void rig_loop_free(rig_loop_t *l);

/* The three nodes' heartbeats (NMT operational, no fault) at t_us. */
void rig_loop_heartbeats(rig_loop_t *l, uint64_t t_us);

/* Heartbeats and reports now, then periods until the supervisor is in RUN (at most 10; fails if not). */
void rig_loop_start(rig_loop_t *l);

/* One lockstep period (above); returns the plant's state after it. */
tank_model_state_t rig_loop_period(rig_loop_t *l);

#endif
