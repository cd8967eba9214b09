/*
 * tank_model: the coupled two-tank plant integrated with SUNDIALS CVODE.
 *
 * Nonlinear plant (TANK_MODEL_NONLINEAR), paper eq. (6)/(7) with the sign of the interconnecting flow
 * corrected (see docs/paper.md) and the pump drive of eq. (25) as a third state:
 *
 *   A1 dH1/dt = Qp - a1*r(H1) - Q12 + Qd1          Q12 = a3*r(H1 - H2)   (reverses when H2 > H1)
 *   A2 dH2/dt = Q12 - a2*r(H2) + Qd2               r(x) = sign(x)*sqrt(|x|), regularised for |x| < h_eps
 *   Tc dQp/dt = clamp(Qc, 0, Qmax) - Qp
 *
 * Edges: a tank held at its rim spills what flows in beyond what flows out; a tank held empty lets a
 * negative disturbance draw only what flows in. Both are hybrid modes found by CVODE root functions.
 * Cumulative pumped, drained, spilled and disturbance volumes are integrated as extra ODE states so that
 * pumped - drained - spilled + disturbance = stored change holds to round-off (a linear invariant, which
 * BDF and Adams preserve). docs/plant_model.md derives all of this and gives the measured figures.
 *
 * Linear plant (TANK_MODEL_LINEAR_PAPER): the paper's transfer function eq. (26) for h2 = H2 - H2op,
 * eq. (19) for h1 = H1 - H1op, and the actuator eq. (25), around a configurable operating point. The
 * disturbance flows enter as in eq. (19)/(20): qd1 adds to the pump flow into tank 1, qd2 reaches h2
 * through G2(s) = K2 (tau1 s + 1) / (den2 s^2 + den1 s + den0) (docs/plant_model.md section 6).
 *
 * The library: this header is its whole public API. Inside, tank_model.c is the CVODE driver (set-up,
 * teardown, integration, restarts), tank_nonlinear.c the equations of the rig and tank_linear.c the
 * state-space realisation of the paper's transfer functions; tank_nonlinear.h and tank_linear.h are
 * internal (the state layouts for tests and analysis, tests/support/tank_analysis.h).
 *
 * Usage (one plant instance per tank_model_t; not thread safe; no global state):
 *   tank_model_config_t cfg;
 *   tank_model_default_config(&cfg);                  then edit cfg
 *   tank_model_t m;
 *   tank_error_t err;
 *   if (tank_model_init(&m, &cfg, &err) != TANK_MODEL_OK)   report err.message
 *   every sample:
 *     tank_model_set_inputs(&m, qc, qd1, qd2, &err);
 *     tank_model_advance(&m, 0.01, &err);
 *     tank_model_state(&m, &st);
 *   tank_model_destroy(&m);
 * tank_model_init is the only call that allocates (SUNDIALS context, vectors, matrix, solver memory);
 * tank_model_destroy frees all of it. Every other call is allocation free and safe in the control loop
 * (only a CVODE failure path allocates: CVodeGetReturnFlagName returns a malloc'd name, freed at once).
 * The tank_model_t must not move in memory between init and destroy (CVODE keeps a pointer to it).
 */
#ifndef TANK_MODEL_H
#define TANK_MODEL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "tank_error.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Status of every tank_model_ call. The calls that can fail for a reason worth a sentence (init, reset,
 * set_inputs, set_coefficients, advance) also take a caller-owned tank_error_t *err (may be NULL) and fill
 * it on failure: the field and its allowed range, or the CVODE flag name and CVODE's own message. */
typedef enum {
    TANK_MODEL_OK = 0,
    TANK_MODEL_ERR_CONFIG,      /* a configuration value is out of its allowed range (message names it) */
    TANK_MODEL_ERR_INPUT,       /* NaN/infinite command, negative coefficient, dt <= 0: call had no effect */
    TANK_MODEL_ERR_ALLOC,       /* SUNDIALS could not allocate at init (out of memory) */
    TANK_MODEL_ERR_SOLVER,      /* CVODE failed (message holds the CV_ flag name); instance is faulted */
    TANK_MODEL_ERR_EVENTS,      /* more than max_events_per_advance mode switches in one advance (chatter) */
    TANK_MODEL_ERR_FAULTED,     /* an earlier ERR_SOLVER/ERR_EVENTS: call tank_model_reset() first */
    TANK_MODEL_ERR_NOT_INIT,    /* instance not initialised (or init failed) */
    TANK_MODEL_ERR_KIND,        /* the call only exists for the other plant kind (nonlinear/linear) */
    TANK_MODEL_ERR_UNREACHABLE, /* steady state: level needs more than Qmax, overflows, or a3 = 0 */
} tank_model_status_t;

typedef enum {
    TANK_MODEL_NONLINEAR = 0,   /* eq. (6)/(7) corrected + eq. (25) */
    TANK_MODEL_LINEAR_PAPER = 1 /* eq. (26) + (19) + (25) around an operating point */
} tank_model_kind_t;

typedef enum {
    /* Variable order BDF, Newton iteration, dense direct linear solver, analytic Jacobian. For stiff
     * configurations (a pump time constant or tank areas orders of magnitude smaller than the paper's). */
    TANK_MODEL_BDF_NEWTON_DENSE = 0,
    /* Variable order Adams-Moulton with fixed-point (functional) iteration: no Jacobian, no matrix.
     * The default: on the benchmark 1.3-2.5x less wall time and a smaller error than BDF at the same
     * tolerances (docs/plant_model.md has the figures). */
    TANK_MODEL_ADAMS_FIXED_POINT = 1
} tank_model_integrator_t;

/* Paper eq. (26) + (19) + (20) parameters, den(s) = den2 s^2 + den1 s + den0, q = Qp - qop:
 *   h2(s) = num / den(s) * (q(s) + qd1(s)) + k2 (tau1 s + 1) / den(s) * qd2(s)
 *   tau1 dh1/dt = -h1 + k1*(q + qd1) + k12*h2
 * Absolute levels reported are H1op + h1, H2op + h2. */
typedef struct {
    double h1op_cm;      /* default 13.60 (steady state of the corrected model at H2 = 9 cm) */
    double h2op_cm;      /* default 9.0 */
    double qop_cm3s;     /* default 95.64 */
    double num_cm_s_cm3; /* default 0.045 (eq. 26 numerator; K1*K21 = 0.1251 would be consistent) */
    double den2_s2;      /* default 46.159 */
    double den1_s;       /* default 13.645 */
    double den0;         /* default 0.65295 (dimensionless) */
    double tau1_s;       /* default 7.445 */
    double k1_s_cm2;     /* default 0.23267 (cm per cm^3/s) */
    double k12;          /* default 0.6453 (dimensionless) */
    double k2_s_cm2;     /* default 0.1939 (cm per cm^3/s, K2 of eq. 20), in [0, 1e3]: gain of qd2 */
} tank_model_linear_config_t;

/* Every parameter with unit and allowed range; tank_model_default_config() fills the paper's Table I. */
typedef struct {
    tank_model_kind_t kind;
    tank_model_integrator_t integrator;
    double area1_cm2, area2_cm2; /* cross sections A1, A2 > 0; default 32 */
    double a1, a2, a3;       /* outlet coefficients >= 0, cm^(5/2)/s (paper: "cm^3/2/s"); 14.3, 14.3, 20 */
    double tc_s;             /* pump drive time constant > 0; default 1 */
    double qmax_cm3s;        /* pump flow limit > 0; default 300 */
    double rim1_cm, rim2_cm; /* tank heights (overflow level) > 0; default 30 */
    double h_eps_cm;         /* regularisation head of r(x), 0 < h_eps <= 0.1; default 1e-3 */
    double h1_init_cm, h2_init_cm; /* initial levels in [0, rim]; default 0 */
    double qp_init_cm3s;           /* initial pump flow in [0, Qmax]; default 0 */
    double rtol;                   /* CVODE relative tolerance, 1e-12..1e-2; default 1e-8 */
    double atol_cm; /* absolute tolerance on levels, 1e-14..1; default 1e-10 (flows, volumes scaled) */
    long max_steps_per_advance;        /* CVODE mxstep for one tank_model_advance, >= 1; default 100000 */
    int max_events_per_advance;        /* mode switches allowed in one advance, >= 1; default 1000 */
    tank_model_linear_config_t linear; /* used (and checked) only when kind == TANK_MODEL_LINEAR_PAPER */
} tank_model_config_t;

/* Snapshot of the plant at time t_s. Levels are clamped to [0, rim] for the nonlinear plant (the raw
 * CVODE state may sit within the tolerance outside). Flows (q12, q1_out, q2_out) are those the RHS
 * integrates at the raw state, with the regularised r() (so q12 = a3*r(H1 - H2) exactly, also where
 * |H1 - H2| < h_eps); for the linear plant they are the linearised flows at the operating point, for
 * telemetry only (eq. 26 has no such state). Volumes are cumulative since init/reset, cm^3; the linear
 * plant reports pumped and disturbance volumes (it has no drain, spill or volume balance). */
typedef struct {
    double t_s;
    double h1_cm, h2_cm;
    double qp_cm3s;                  /* pump flow actually delivered (state of eq. 25) */
    double qc_cm3s;                  /* command after clamping to [0, Qmax] */
    double q12_cm3s;                 /* flow tank 1 -> tank 2 (negative: reverse flow) */
    double q1_out_cm3s, q2_out_cm3s; /* outlet flows a1*r(H1), a2*r(H2) */
    /* Dry: the level is below h_eps (where r() is regularised and the outflow a*r(H) < a*sqrt(h_eps)
     * tends to 0 with H; without a negative disturbance a draining tank only approaches 0, it never gets
     * there in finite time), or the tank is held empty because a negative disturbance draws all inflow. */
    bool dry1, dry2;
    bool overflow1, overflow2; /* tank held at its rim and spilling */
    bool qc_clamped;           /* last command was outside [0, Qmax] */
    double vol_pumped_cm3;
    double vol_drained1_cm3, vol_drained2_cm3;         /* through outlets a1, a2 */
    double vol_spilled1_cm3, vol_spilled2_cm3;         /* over the rims */
    double vol_disturbance1_cm3, vol_disturbance2_cm3; /* net disturbance volume that really flowed */
    double vol_stored_change_cm3;                      /* A1*(H1-H1init) + A2*(H2-H2init) */
    double last_event_t_s; /* time of the last mode switch (overflow/dry enter/leave), -1 if none */
} tank_model_state_t;

/* Counters that only grow (since init; tank_model_reset keeps them). */
typedef struct {
    uint64_t advances;
    uint64_t steps;     /* CVODE internal steps */
    uint64_t rhs_evals; /* every call of the RHS */
    uint64_t jac_evals; /* analytic Jacobian evaluations (BDF only) */
    uint64_t err_test_fails;
    uint64_t nonlin_iters;
    uint64_t nonlin_conv_fails;
    uint64_t root_fn_evals;
    uint64_t reinits;            /* CVodeReInit calls (input jumps, coefficient changes, mode switches) */
    uint64_t overflow_events[2]; /* tank i reached its rim */
    uint64_t dry_events[2];      /* tank i ran empty */
    uint64_t mode_leave_events;  /* a tank left its rim or empty mode */
    uint64_t qc_clamps;          /* commands clamped to [0, Qmax] */
    uint64_t input_rejects; /* set_inputs/set_coefficients/set_pump_tc/advance calls refused (ERR_INPUT) */
} tank_model_stats_t;

/* Instance. Fields are private to the model library (visible so the caller can own the storage). */
typedef struct tank_model {
    tank_model_config_t cfg;
    bool initialised, faulted, need_reinit;
    int mode[2]; /* per tank: 0 normal, 1 held at rim, 2 held empty */
    double t_s;
    double qc, qd[2]; /* inputs, cm^3/s (qc already clamped) */
    double a[3];      /* current outlet coefficients */
    bool qc_clamped;
    double last_event_t_s;
    double h_start[2]; /* levels at init/reset, for the stored volume change */
    int n_state;
    void *sunctx;     /* SUNContext */
    void *y, *abstol; /* N_Vector */
    void *jac_matrix; /* SUNMatrix (BDF) */
    void *linsol;     /* SUNLinearSolver (BDF) */
    void *nonlinsol;  /* SUNNonlinearSolver (Adams) */
    void *cvode_mem;
    tank_model_stats_t stats;
    uint64_t cv_base[6]; /* CVODE counters harvested before each CVodeReInit */
    /* The err of the public call in progress (CVODE's error handler, which only gets the instance, writes
     * its detail there); NULL between calls. Borrowed, never owned. */
    tank_error_t *call_err;
} tank_model_t;

/* Fills cfg with the paper's Table I, a 30 cm tank height, h_eps = 1e-3 cm, Adams, rtol 1e-8, atol 1e-10 cm
 * (with a command change every 10 ms sample: level error < 1e-4 cm over an hour, docs/plant_model.md). */
void tank_model_default_config(tank_model_config_t *cfg);

/* Checks every field; on error returns TANK_MODEL_ERR_CONFIG with "field = value: allowed range" in err
 * (may be NULL). Lets a config parser report a bad value before init. */
tank_model_status_t tank_model_config_check(const tank_model_config_t *cfg, tank_error_t *err);

/* Validates cfg, allocates all SUNDIALS objects and sets the initial state (inputs: Qc = qp_init,
 * Qd = 0, coefficients from cfg). On failure the instance is left uninitialised (destroy is still safe)
 * and err (may be NULL) says why: "field = value: allowed range" for ERR_CONFIG, the SUNDIALS call for
 * ERR_ALLOC, the CVODE flag name for ERR_SOLVER. */
tank_model_status_t tank_model_init(tank_model_t *self, const tank_model_config_t *cfg, tank_error_t *err);

/* Frees everything init allocated. Safe on a zeroed, failed or already destroyed instance. */
void tank_model_destroy(tank_model_t *self);

/* Restarts at time 0 with the given levels (cm, in [0, rim]) and pump flow (cm^3/s, [0, Qmax]); clears
 * volumes and a fault; keeps stats, inputs and coefficients. No allocation. ERR_INPUT (err names the
 * allowed ranges) changes nothing. */
tank_model_status_t tank_model_reset(tank_model_t *self, double h1_cm, double h2_cm, double qp_cm3s,
                                     tank_error_t *err);

/* Pump command qc (cm^3/s, clamped to [0, Qmax], clamping counted) and disturbance flows qd1, qd2
 * (cm^3/s, any finite value; positive into the tank). Held constant until changed (zero-order hold).
 * A non-finite value returns ERR_INPUT (err gives the three values) and changes nothing. A changed value
 * restarts CVODE at the next advance (CVodeReInit), so set inputs only when they change if you care about
 * speed. */
tank_model_status_t tank_model_set_inputs(tank_model_t *self, double qc_cm3s, double qd1_cm3s,
                                          double qd2_cm3s, tank_error_t *err);

/* Outlet coefficients (cm^(5/2)/s, finite, in [0, 1e4]; 0 closes that outlet): the paper's load
 * disturbance. For the linear plant they only change the reported q12/outlet flows, not its dynamics.
 * ERR_INPUT (err names the coefficient) changes nothing. */
tank_model_status_t tank_model_set_coefficients(tank_model_t *self, double a1, double a2, double a3,
                                                tank_error_t *err);

/* Pump drive time constant Tc of eq. (25) from now on (s, finite, in (0, 1e4]): a drive whose enable is cut
 * (safe torque off) coasts down faster than its speed ramp. ERR_INPUT (err names the range) changes nothing;
 * a changed value restarts CVODE at the next advance. */
tank_model_status_t tank_model_set_pump_tc(tank_model_t *self, double tc_s, tank_error_t *err);

/* Integrates from t to exactly t + dt_s (0 < dt_s <= 1e6 s) with the inputs held, handling overflow and
 * dry-out events inside the interval. ERR_SOLVER/ERR_EVENTS fault the instance (state stays at the time
 * reached; err has the CVODE flag name and CVODE's message, or the event count); ERR_INPUT leaves it
 * untouched. err (may be NULL) is emptied at the start of the call. */
tank_model_status_t tank_model_advance(tank_model_t *self, double dt_s, tank_error_t *err);

/* Copies the current state. Returns ERR_NOT_INIT if the instance is not initialised. */
tank_model_status_t tank_model_state(const tank_model_t *self, tank_model_state_t *out);

/* Copies the counters (CVODE counters accumulated across restarts). */
tank_model_status_t tank_model_stats(const tank_model_t *self, tank_model_stats_t *out);

/* Static name of a status, e.g. "TANK_MODEL_ERR_CONFIG: bad configuration value". */
const char *tank_model_strerror(tank_model_status_t status);

#ifdef __cplusplus
}
#endif

#endif
