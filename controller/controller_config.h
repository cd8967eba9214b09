/*
 * controller_config: every setting of tank-controller, described once in a tank_config key table.
 *
 * The table (controller_config_schema()) is the single source of the defaults, the validation of the
 * config file, of --set and of events files, of `tank-controller --help-config` and of the generated
 * docs/config-controller.md. Checks that involve several keys (e.g. setpoint.min < setpoint.max, the
 * setpoint's steady state below the high-high level) are in controller_config_check().
 */
#ifndef TANK_CONTROLLER_CONFIG_H
#define TANK_CONTROLLER_CONFIG_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "fis.h"
#include "pump_curve.h"
#include "rig.h"
#include "tank_config.h"
#include "tank_error.h"
#include "vendor_map.h"

typedef enum {
    CONTROLLER_TIME_REALTIME = 0, /* the controller's own clock paces the periods */
    CONTROLLER_TIME_SCALED = 1,   /* like realtime, k = time.scale times faster */
    CONTROLLER_TIME_LOCKSTEP = 2, /* next period as soon as the plant answered the previous SYNC */
} controller_time_mode_t;

typedef enum {
    /* the DBC's CTRL_STATUS Algorithm table (controller_status_t.algorithm carries the same values) */
    CONTROLLER_ALGORITHM_PID = RIG_ALGO_PID,
    CONTROLLER_ALGORITHM_FUZZY = RIG_ALGO_FUZZY_PID,             /* fuzzy self-tuning PID */
    CONTROLLER_ALGORITHM_SCHEDULED_PID = RIG_ALGO_SCHEDULED_PID, /* PID with gains scheduled on H2 */
} controller_algorithm_t;

typedef enum {
    CONTROLLER_RULE_BASE_PAPER = 0,    /* fuzzy.fis read as absolute gains (the shipped fuzzy_pid.fis) */
    CONTROLLER_RULE_BASE_IMPROVED = 1, /* fuzzy.improved_fis: factors on the [schedule] gains */
} controller_rule_base_t;

typedef enum {
    CONTROLLER_START_STEADY = 0, /* integrator starts at the steady-state pump flow of the measured H2 */
    CONTROLLER_START_ZERO = 1,   /* integrator starts at 0 */
} controller_start_t;

typedef struct {
    int mode;                  /* controller_time_mode_t */
    double period_s;           /* control period (controller time) */
    double scale;              /* scaled mode: controller time runs scale times faster than the wall clock */
    double lockstep_timeout_s; /* wall-clock time to wait for PUMP_FB before advancing without data */
    double stall_timeout_s;    /* realtime/scaled: longest gap between period starts, controller time */
    bool stall_timeout_auto;   /* stall_timeout = auto: controller_config_stall_timeout_s decides */
    double duration_s;         /* 0 = until SIGINT/SIGTERM/SIGHUP */
    /* lockstep/scaled on an interface that is not a virtual CAN bus: watchdogs would run in simulated time
     * on a real rig, so it is refused unless this is set (controller_config_check_bus) */
    bool allow_simulated_on_real_bus;
} controller_time_config_t;

typedef struct {
    double h2_cm;     /* setpoint of the tank-2 level */
    double min_cm;    /* lowest setpoint accepted */
    double max_cm;    /* highest setpoint accepted */
    double h1_max_cm; /* highest steady-state tank-1 level a setpoint may need */
} controller_setpoint_config_t;

typedef struct {
    int algorithm;    /* controller_algorithm_t */
    int start;        /* controller_start_t */
    int mode;         /* controller_mode_t */
    bool feedforward; /* add the steady-state pump flow of the setpoint to the algorithm's output */
} controller_control_config_t;

/* The gain table of the scheduled PID (and the base gains of the improved fuzzy PID): operating points and
 * parallel gains at each; all four lists have the same length (checked by controller_init). */
typedef struct {
    tank_config_list_t h2_cm; /* strictly increasing, cm */
    tank_config_list_t kp;    /* cm^3/s per cm */
    tank_config_list_t ki;    /* cm^3/s per (cm s) */
    tank_config_list_t kd;    /* cm^3/s per (cm/s) */
    double b;                 /* setpoint weight in P of the scheduled PID */
} controller_schedule_config_t;

/* ---- manual (open-loop) mode and relay autotuning (docs/autotune.md) ---- */
typedef enum {
    CONTROLLER_MODE_AUTO = 0,     /* closed loop with control.algorithm */
    CONTROLLER_MODE_MANUAL = 1,   /* open loop: the pump flow manual.q */
    CONTROLLER_MODE_AUTOTUNE = 2, /* relay test around the setpoint, then hand-over (autotune.after) */
} controller_mode_t;

typedef enum {
    CONTROLLER_AUTOTUNE_AFTER_HOLD = 0, /* manual mode at the measured bias */
    CONTROLLER_AUTOTUNE_AFTER_PID = 1,  /* the PID with the autotune.rule gains, bumpless from the bias */
} controller_autotune_after_t;

typedef enum {
    CONTROLLER_AUTOTUNE_GAIN_BIAS = 0,  /* K = 2 H2 / bias (square-root outflows) */
    CONTROLLER_AUTOTUNE_GAIN_GIVEN = 1, /* K = autotune.process_gain */
} controller_autotune_gain_t;

typedef struct {
    double q_cm3s; /* manual mode's pump flow */
} controller_manual_config_t;

typedef struct {
    double d_cm3s;           /* relay amplitude asked for */
    double hysteresis_cm;    /* relay hysteresis eps */
    double amplitude_max_cm; /* largest level excursion wanted */
    double level_min_cm;     /* the test ends when H2 leaves [level_min, level_max] */
    double level_max_cm;
    int64_t cycles;      /* agreeing cycles */
    double tolerance;    /* relative agreement */
    double timeout_s;    /* no result by then: the test ends */
    int rule;            /* relay_tune_rule_t (same order as the names) */
    int after;           /* controller_autotune_after_t */
    int gain;            /* controller_autotune_gain_t */
    double process_gain; /* cm per cm^3/s, gain = given */
    double tau_c_factor; /* SIMC tau_c / theta */
} controller_autotune_config_t;

typedef struct {
    double kp;       /* cm^3/s per cm */
    double ki;       /* cm^3/s per (cm s) */
    double kd;       /* cm^3/s per (cm/s) */
    double filter_n; /* derivative filter Tf = Td / N; 0 = no filter */
    double b;        /* setpoint weight in P */
    double c;        /* setpoint weight in D */
    int deriv;       /* pid_deriv_t (the key's names are in the same order) */
    int antiwindup;  /* pid_antiwindup_t (same order) */
    double tt_s;     /* back-calculation tracking time (>= time.period); unused while tt_auto */
    bool tt_auto;    /* [pid] tt = auto: the PID derives the tracking time from its gains */
} controller_pid_config_t;

typedef struct {
    char fis[256];          /* .fis file of the fuzzy gain scheduler */
    double ge;              /* E scaling */
    double gce;             /* CE scaling */
    double ce_filter_s;     /* CE low-pass time constant */
    double ki_min;          /* floor of the scheduled Ki, cm^3/s per (cm s) */
    int rule_base;          /* controller_rule_base_t */
    char improved_fis[256]; /* .fis of the improved rule base (factors on the [schedule] gains) */
    double e_scale_min_cm;  /* improved: least error scale of the normalised E */
    double ce_time_s;       /* improved: time scale of the normalised CE */
    double b;               /* improved: setpoint weight in P */
} controller_fuzzy_config_t;

typedef struct {
    double q_max_cm3s;          /* drive limit: controller output range is 0 .. q_max */
    double lag_s;               /* pump actuator time constant Tc (paper eq. (25)) */
    double fb_tolerance_cm3s;   /* |feedback - lagged command| allowed */
    double fb_lag_uncertainty;  /* relative error of lag_s the feedback check allows */
    double fb_gain_uncertainty; /* relative error of the drive's flow per command the feedback check allows */
    double fb_time_s;           /* how long the disagreement may last before it is a fault */
    double fb_timeout_s;        /* no valid PUMP_FB for this long: fault */
    /* The drive's measured behaviour (pump_curve.h): no flow below dead_band, the curve above it. */
    double dead_band_cm3s;
    tank_config_list_t curve_cmd_cm3s;  /* commands, strictly increasing */
    tank_config_list_t curve_flow_cm3s; /* flows delivered there, non-decreasing */
} controller_pump_config_t;

/* rig.profile: what the controller talks to on the bus. Add a profile here, to the key's names and to
 * controller_node's dispatch (controller_node.c, "profiles"). */
typedef enum {
    CONTROLLER_PROFILE_NATIVE = 0, /* our own nodes and DBC frames with E2E (contracts.md) */
    CONTROLLER_PROFILE_CIA401 = 1, /* one CANopen CiA 401 I/O module (canopen_master.h, [cia401]) */
    CONTROLLER_PROFILE_VENDOR = 2, /* a vendor's own frames, by its DBC ([vendor], vendor_io.h) */
} controller_profile_t;

typedef struct {
    /* Outlet coefficients, cm^(5/2)/s: a sqrt(H) with H in cm is a flow in cm^3/s (the paper's Table I
     * prints cm^(3/2)/s, which does not give a flow). */
    double a1;   /* outlet of tank 1, cm^(5/2)/s */
    double a2;   /* outlet of tank 2, cm^(5/2)/s */
    double a3;   /* connection tank 1 -> tank 2, cm^(5/2)/s */
    int profile; /* controller_profile_t */
} controller_rig_config_t;

/* [cia401]: the CiA 401 I/O module of rig.profile = cia401 (docs/real-rig.md). */
typedef struct {
    int64_t node_id;      /* 1..127, its COB-IDs free in the DBC */
    int64_t heartbeat_ms; /* module heartbeat producer time (0x1017) */
    int64_t consumer_ms;  /* module's consumer time of our heartbeat (0x1016); 0: not written */
    double sdo_timeout_s;
    double boot_wait_s;
    double retry_s;
    double ai_raw_4ma, ai_raw_20ma;    /* raw AI values at 4 and 20 mA */
    double level_ma1[2], level_cm1[2]; /* per sensor: two-point calibration mA -> cm */
    double level_ma2[2], level_cm2[2];
    double ao_raw_zero, ao_raw_full; /* raw AO values at 0 flow and at ao_flow_full */
    double ao_flow_full_cm3s;
} controller_cia401_config_t;

/* [vendor]: rig.profile = vendor, the rig signals on a vendor's DBC (protocol/vendor_map.h; written by
 * `scripts/hil vendor-map`). Texts in signal_codec_parse's format, "" = not mapped. */
typedef struct {
    char text[VENDOR_MAP_COUNT][SIGNAL_CODEC_TEXT_MAX]; /* vendor_map_signal_t order */
    int64_t ok[VENDOR_MAP_COUNT];                       /* <status>_ok: healthy raw value */
} controller_vendor_config_t;
/* Calibration of one level sensor ([level1], [level2]; written by `hil commission`, docs/real-rig.md): the
 * sensor reads gain * level + offset, the controller uses (reading - offset) / gain as the level, in its
 * frame handling before the supervisor sees it. offset 0 and gain 1 leave the reading as it is, bit for bit.
 */
typedef struct {
    double offset_cm; /* [-50, 50] cm */
    double gain;      /* [0.1, 10] */
} controller_level_cal_t;

typedef struct {
    double level_timeout_s;     /* no valid level frame for this long: fault */
    double switch_timeout_s;    /* no valid LEVEL_SWITCH frame for this long: HH_SWITCH */
    double heartbeat_timeout_s; /* no heartbeat of a node for this long: fault */
    int64_t e2e_error_limit;    /* consecutive E2E errors on one stream that are a fault */
    int64_t e2e_error_budget;   /* leaky-bucket level of E2E errors on one stream that is a fault */
    double e2e_leak_per_s;      /* errors per second the buckets forget */
    int64_t duplicate_limit;    /* periods with two sources on one stream (leaky): DUPLICATE_NODE */
    double rate_window_s;       /* window of the frame-rate check */
    double max_frames;          /* frames of one stream per period over the window: DUPLICATE_NODE */
    double high_high_cm;        /* high-high level of either tank: pump off */
    double hh_hysteresis_cm;    /* the interlock releases below high_high - hysteresis */
    double hh_trip_s;           /* interlock active this long within hh_window: SAFE */
    double hh_window_s;         /* sliding window of hh_trip (>= hh_trip) */
    bool hh_predict;            /* interlock also on H1 + the rise the lagged pump flow can still cause */
    double low_low1_cm;         /* tank-1 low level warning */
    bool reset;                 /* run-time trigger: leave SAFE (events file) */
} controller_supervisor_config_t;

/* [plausibility]: the level monitor (controller/level_monitor.h, docs/controller.md "Plausibility"). */
typedef struct {
    double area1_cm2, area2_cm2; /* tank cross sections A1, A2 */
    double uncertainty;          /* relative error allowed on a1..a3, A1, A2, pump gain and lag */
    double disturbance1_cm3s;    /* unmeasured flow allowed into/out of tank 1 */
    double disturbance2_cm3s;    /* same, tank 2 */
    bool rate;
    double rate_window_s;
    double rate_window2_s; /* 0: unused */
    double rate_window3_s; /* 0: unused */
    double rate_noise_cm;
    bool frozen;
    double frozen_time_s;
    double frozen_flow_cm3s;
    bool consistency;
    double consistency_time_s;
    bool residual;
    double residual_tau_s;
    double residual_time_s;
    double coupling_disturbance_cm3s;
} controller_plausibility_config_t;

typedef struct {
    char iface[16]; /* CAN interface (at most IFNAMSIZ - 1 characters) */
} controller_can_config_t;

typedef struct {
    char url[160]; /* "" = LCM's default */
} controller_lcm_config_t;

/* Whether commands from a source that has no authentication are carried out (remote.*). */
typedef enum {
    CONTROLLER_REMOTE_AUTO = 0, /* on on a virtual CAN interface (a bench), off on a real one */
    CONTROLLER_REMOTE_ON = 1,
    CONTROLLER_REMOTE_OFF = 2,
} controller_remote_t;

typedef struct {
    int lcm_commands;    /* controller_remote_t: TANK_CONTROLLER_CMD (every command) */
    int events_commands; /* controller_remote_t: events-file lines (every run-time key) */
} controller_remote_config_t;

typedef struct {
    controller_time_config_t time;
    controller_can_config_t can;
    controller_lcm_config_t lcm;
    controller_remote_config_t remote;
    controller_setpoint_config_t setpoint;
    controller_control_config_t control;
    controller_pid_config_t pid;
    controller_fuzzy_config_t fuzzy;
    controller_schedule_config_t schedule;
    controller_pump_config_t pump;
    controller_rig_config_t rig;
    controller_cia401_config_t cia401;
    controller_vendor_config_t vendor;
    controller_level_cal_t level1;
    controller_level_cal_t level2;
    controller_supervisor_config_t supervisor;
    controller_plausibility_config_t plausibility;
    controller_manual_config_t manual;
    controller_autotune_config_t autotune;
    /* Events only (fault campaigns, docs/experiments.md): actions the process carries out in its own time. */
    struct {
        double setpoint_cm; /* hmi.setpoint: a TANK_CONTROLLER_CMD SET_SETPOINT, as if received over LCM */
        bool reset;         /* hmi.reset: a TANK_CONTROLLER_CMD RESET */
    } hmi;
    struct {
        double stall_s; /* inject.stall: the process stops for this long of wall clock */
    } inject;
} controller_config_t;

typedef enum {
    CONTROLLER_CONFIG_OK = 0,
    CONTROLLER_CONFIG_ERR_LIMITS,        /* setpoint.min is not below setpoint.max */
    CONTROLLER_CONFIG_ERR_H1_MAX,        /* setpoint.h1_max not below high_high - hh_hysteresis */
    CONTROLLER_CONFIG_ERR_TIMEOUT,       /* a timeout shorter than time.period */
    CONTROLLER_CONFIG_ERR_SETPOINT_NAN,  /* the setpoint is not a number */
    CONTROLLER_CONFIG_ERR_SETPOINT_OUT,  /* the setpoint is outside setpoint.min .. setpoint.max */
    CONTROLLER_CONFIG_ERR_SETPOINT_H1,   /* its steady tank-1 level is above setpoint.h1_max */
    CONTROLLER_CONFIG_ERR_SETPOINT_FLOW, /* its steady pump flow is above pump.q_max */
    CONTROLLER_CONFIG_ERR_TT,            /* pid.tt is a number below time.period (not auto) */
    CONTROLLER_CONFIG_ERR_HH_WINDOW,     /* supervisor.hh_window below supervisor.hh_trip */
    CONTROLLER_CONFIG_ERR_RATE_WINDOW,   /* a plausibility.rate_window* not 1 .. 511 periods (2, 3: or 0) */
    CONTROLLER_CONFIG_ERR_REAL_BUS,      /* lockstep/scaled time on a CAN interface that is not virtual */
    CONTROLLER_CONFIG_ERR_CIA401,        /* rig.profile = cia401 and a [cia401] value the master refuses */
    CONTROLLER_CONFIG_ERR_VENDOR,        /* rig.profile = vendor and a [vendor] map vendor_map refuses, or a
                                            timeout shorter than two cycles of the message it watches */
    CONTROLLER_CONFIG_ERR_PUMP_CURVE, /* pump.dead_band / curve_cmd / curve_flow refused by pump_curve_init */
} controller_config_status_t;

/* Fixed text of a status. Never NULL. */
const char *controller_config_strerror(controller_config_status_t status);

/* The key table of tank-controller (static, never NULL). */
const tank_config_schema_t *controller_config_schema(void);

/* Fills cfg with the table's defaults. Anything but TANK_CONFIG_OK means the table itself is broken (err says
 * how). */
tank_config_status_t controller_config_defaults(controller_config_t *cfg, tank_error_t *err);

/* Cross-key checks after loading: setpoint.min < setpoint.max, h1_max below high_high, timeouts of at
 * least one period, the setpoint feasible (controller_setpoint_check's status; its message prefixed with
 * "setpoint.h2: "). On failure err (may be NULL; no file or line) names the keys and the limit. */
controller_config_status_t controller_config_check(const controller_config_t *cfg, tank_error_t *err);

/* Checks that depend on the CAN interface, once its kind is known (virtual_bus: a vcan/vxcan interface,
 * tank_netif): time.mode lockstep or scaled on a bus that is not virtual is CONTROLLER_CONFIG_ERR_REAL_BUS
 * unless time.allow_simulated_on_real_bus (the watchdogs would run in simulated time next to a real tank).
 * On failure err (may be NULL) names the interface, the mode and the key that allows it. */
controller_config_status_t controller_config_check_bus(const controller_config_t *cfg, bool virtual_bus,
                                                       tank_error_t *err);

/* Whether a remote.* setting (controller_remote_t) lets commands through on this bus: on, off, or auto =
 * only on a virtual interface. */
bool controller_config_remote_allowed(int setting, bool virtual_bus);

/* "on", "off", "auto" of a remote.* setting. Never NULL. */
const char *controller_config_remote_name(int setting);

/* Steady state of the rig for a tank-2 level h2_cm (corrected model, docs/paper.md, eq. (2)/(7)):
 * a2 sqrt(H2) = a3 sqrt(H1 - H2)  =>  H1 = H2 (1 + (a2/a3)^2);  Qp = a1 sqrt(H1) + a2 sqrt(H2). */
double controller_config_steady_h1_cm(const controller_rig_config_t *rig, double h2_cm);
/* time.stall_timeout in s: the configured value, or for auto the shorter of supervisor.level_timeout and
 * pump.fb_timeout (a controller blind for longer than it lets its inputs be silent could not notice their
 * timeouts in time). */
double controller_config_stall_timeout_s(const controller_config_t *cfg);

double controller_config_steady_flow_cm3s(const controller_rig_config_t *rig, double h2_cm);

struct canopen_master_config_s;
/* The CANopen master's configuration of rig.profile = cia401 ([cia401], supervisor.heartbeat_timeout,
 * pump.lag, time.period; the log sink is left NULL). */
void controller_config_cia401(const controller_config_t *cfg, struct canopen_master_config_s *out);
/* The map of rig.profile = vendor from [vendor] (vendor_map_parse's status; err names the key). */
vendor_map_status_t controller_config_vendor(const controller_config_t *cfg, vendor_map_t *out,
                                             tank_error_t *err);
/* The drive's pump curve of [pump] dead_band, curve_cmd, curve_flow (pump_curve_init's status; err names the
 * key and the point). */
pump_curve_status_t controller_config_pump_curve(const controller_config_t *cfg, pump_curve_t *out,
                                                 tank_error_t *err);
/* The level of tank 1 or 2 (cm) for a sensor reading (cm) under the [level1]/[level2] calibration:
 * (reading - offset) / gain. A tank other than 1 or 2 returns the reading. */
double controller_config_level_cm(const controller_config_t *cfg, int tank, double reading_cm);

/* The .fis file the configured fuzzy rule base reads: fuzzy.fis (paper) or fuzzy.improved_fis. */
const char *controller_config_fis_path(const controller_config_t *cfg);

/* Loads that .fis file into *out (caller-owned; unchanged on failure). A relative path that does not exist
 * from the working directory is tried under source_dir (the source tree, so that the shipped files are found
 * from anywhere; NULL: not tried). On failure returns the loader's status and err (never NULL) says
 * "KEY = 'PATH': line N: problem", KEY being fuzzy.fis or fuzzy.improved_fis and line 0 the whole file (it
 * cannot be opened or misses a section); err->line keeps the line. */
fis_status_t controller_config_load_fis(const controller_config_t *cfg, const char *source_dir,
                                        fuzzy_config_t *out, tank_error_t *err);

/* Whether a setpoint can be accepted: a number within [min, max], its steady H1 <= h1_max and its steady
 * flow <= q_max (CONTROLLER_CONFIG_ERR_SETPOINT_* for the first limit violated). On failure err (may be
 * NULL) gets a message naming the violated limit, the key and the highest/lowest value that would be
 * accepted. */
controller_config_status_t controller_setpoint_check(const controller_config_t *cfg, double h2_cm,
                                                     tank_error_t *err);

#endif
