#include "controller_config.h"

#include <math.h>
#include <stdio.h>
#include <unistd.h>

#include "canopen_master.h"
#include "controller.h"

#ifndef TANK_DEFAULT_FIS
#define TANK_DEFAULT_FIS "controller/fis/fuzzy_pid.fis"
#endif
#define TANK_DEFAULT_IMPROVED_FIS "controller/fis/fuzzy_pid_improved.fis"

static const char *const time_modes[] = {"realtime", "scaled", "lockstep", NULL};
/* In the order of the DBC's Algorithm value table (hiltools reads the names from there and from here). */
static const char *const algorithms[] = {"pid", "fuzzy", "scheduled_pid", NULL};
static const char *const rule_bases[] = {"paper", "improved", NULL};
static const char *const starts[] = {"steady", "zero", NULL};
static const char *const derivs[] = {"on_error", "on_measurement", NULL};
static const char *const antiwindups[] = {"back_calculation", "clamping", "none", NULL};
/* manual mode and relay autotuning */
static const char *const modes[] = {"auto", "manual", "autotune", NULL};
static const char *const tune_rules[] = {"zn", "tl", "simc", NULL};
static const char *const tune_afters[] = {"hold", "pid", NULL};
static const char *const tune_gains[] = {"bias", "given", NULL};
/* controller_remote_t order */
static const char *const remote_modes[] = {"auto", "on", "off", NULL};
/* controller_profile_t order */
static const char *const profiles[] = {"native", "cia401", "vendor", NULL};

#define F(member) TANK_CONFIG_FIELD(controller_config_t, member)
/* Help of the [vendor] keys (VENDOR_MAP_CONFIG_KEYS): the signal's role and the layout's format. */
#define CC_VENDOR_HELP(key, role)                                                                            \
    role "; \"id=0x631 dlc=4 start=15 length=16 order=big|little signed=0|1 factor=F offset=O min=A "        \
         "max=B cycle_ms=C\" as `scripts/hil vendor-map` writes it; empty: not mapped"
#define CC_VENDOR_OK_HELP(key) "raw value of vendor." key " that means healthy (any other: the fault)"
#define INF HUGE_VAL

static const tank_config_key_t keys[] = {
    /* [time] */
    {.section = "time",
     .key = "mode",
     .type = TANK_CONFIG_ENUM,
     .names = time_modes,
     .unit = "",
     .default_text = "realtime",
     .help =
         "realtime: own clock paces the periods; scaled: time.scale times faster; lockstep: next period when "
         "the plant answered the SYNC (--time)",
     F(time.mode)},
    {.section = "time",
     .key = "period",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.001,
     .max = 1.0,
     .unit = "s",
     .default_text = "0.01",
     .help = "control period in controller time; SYNC, PUMP_CMD and telemetry every period (--period)",
     F(time.period_s)},
    {.section = "time",
     .key = "scale",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.01,
     .max = 1000.0,
     .unit = "",
     .default_text = "1",
     .help = "scaled mode: controller time per wall-clock time (--scale)",
     F(time.scale)},
    {.section = "time",
     .key = "lockstep_timeout",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.001,
     .max = 60.0,
     .unit = "s",
     .default_text = "0.2",
     .help = "lockstep: wall-clock wait for PUMP_FB before the period advances without data",
     F(time.lockstep_timeout_s)},
    {.section = "time",
     .key = "stall_timeout",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.002,
     .max = 60.0,
     .unit = "s",
     .default_text = "auto",
     .help = "realtime/scaled: more controller time than this between the starts of two periods is the STALL "
             "trip (not checked in lockstep); at least 2 periods; auto = the shorter of "
             "supervisor.level_timeout and pump.fb_timeout",
     F(time.stall_timeout_s),
     .auto_word = "auto",
     TANK_CONFIG_AUTO_FLAG(controller_config_t, time.stall_timeout_auto)},
    {.section = "time",
     .key = "duration",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 1e7,
     .unit = "s",
     .default_text = "0",
     .help = "run time in controller time; 0 = until SIGINT/SIGTERM/SIGHUP (--duration)",
     F(time.duration_s)},
    {.section = "time",
     .key = "allow_simulated_on_real_bus",
     .type = TANK_CONFIG_BOOL,
     .unit = "",
     .default_text = "false",
     .help =
         "allow lockstep/scaled on a CAN interface that is not vcan/vxcan (watchdogs then run in simulated "
         "time next to a real tank); refused otherwise",
     F(time.allow_simulated_on_real_bus)},
    /* [can], [lcm]: the names tank-plant uses (the old [io] names are deprecated aliases) */
    {.section = "can",
     .key = "iface",
     .type = TANK_CONFIG_STRING,
     .unit = "",
     .default_text = "vcan0",
     .help = "SocketCAN interface (--iface)",
     F(can.iface)},
    {.section = "lcm",
     .key = "url",
     .type = TANK_CONFIG_STRING,
     .unit = "",
     .default_text = "",
     .help = "LCM URL; empty = LCM's default udpm://239.255.76.67:7667?ttl=0 (--lcm-url)",
     F(lcm.url)},
    /* [remote]: sources of commands that have no authentication */
    {.section = "remote",
     .key = "lcm_commands",
     .type = TANK_CONFIG_ENUM,
     .names = remote_modes,
     .unit = "",
     .default_text = "auto",
     .help =
         "TANK_CONTROLLER_CMD (SET_SETPOINT, RESET, SET_ALGORITHM, SET_MODE, SET_MANUAL_FLOW): on, off, or "
         "auto = on only on a virtual CAN interface (vcan/vxcan); refused ones: REMOTE_REFUSED",
     F(remote.lcm_commands)},
    {.section = "remote",
     .key = "events_commands",
     .type = TANK_CONFIG_ENUM,
     .names = remote_modes,
     .unit = "",
     .default_text = "auto",
     .help =
         "events-file lines (setpoint.h2, control.algorithm, control.mode, manual.q, supervisor.reset): on, "
         "off, or auto = on only on a virtual CAN interface; refused ones: REMOTE_REFUSED",
     F(remote.events_commands)},
    /* [setpoint] */
    {.section = "setpoint",
     .key = "h2",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 30.0,
     .unit = "cm",
     .default_text = "9",
     .runtime = true,
     .help =
         "tank-2 level setpoint; must also pass setpoint.min/max and the steady-state checks (--setpoint)",
     F(setpoint.h2_cm)},
    {.section = "setpoint",
     .key = "min",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 30.0,
     .unit = "cm",
     .default_text = "0.5",
     .help = "lowest setpoint accepted (config, CAN SETPOINT_CMD, LCM, events)",
     F(setpoint.min_cm)},
    {.section = "setpoint",
     .key = "max",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 30.0,
     .unit = "cm",
     .default_text = "20",
     .help = "highest setpoint accepted",
     F(setpoint.max_cm)},
    {.section = "setpoint",
     .key = "h1_max",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 30.0,
     .unit = "cm",
     .default_text = "26",
     .help = "highest steady tank-1 level H1 = H2 (1 + (a2/a3)^2) a setpoint may need; below "
             "supervisor.high_high - hh_hysteresis",
     F(setpoint.h1_max_cm)},
    /* [control] */
    {.section = "control",
     .key = "algorithm",
     .type = TANK_CONFIG_ENUM,
     .names = algorithms,
     .unit = "",
     .default_text = "pid",
     .runtime = true,
     .help = "pid: fixed-gain PID; fuzzy: fuzzy self-tuning PID; scheduled_pid: PID with the [schedule] "
             "gains at the "
             "measured H2; switching at run time is bumpless (--algorithm)",
     F(control.algorithm)},
    {.section = "control",
     .key = "start",
     .type = TANK_CONFIG_ENUM,
     .names = starts,
     .unit = "",
     .default_text = "steady",
     .help =
         "output on entering RUN: steady = steady-state pump flow of the measured H2 (rig.a1..a3), zero = 0",
     F(control.start)},
    /* [control] mode: manual (open loop) and relay autotuning (docs/autotune.md) */
    {.section = "control",
     .key = "mode",
     .type = TANK_CONFIG_ENUM,
     .names = modes,
     .unit = "",
     .default_text = "auto",
     .runtime = true,
     .help = "auto: closed loop with control.algorithm; manual: open loop at manual.q; autotune: relay test "
             "around the setpoint, then autotune.after (docs/autotune.md); switching is bumpless",
     F(control.mode)},
    {.section = "control",
     .key = "feedforward",
     .type = TANK_CONFIG_BOOL,
     .unit = "",
     .default_text = "false",
     .help = "add the steady-state pump flow a1 sqrt(H1) + a2 sqrt(H2) of the setpoint (rig.a1..a3) to any "
             "algorithm's output; its integral then carries only the correction (docs/controller.md)",
     F(control.feedforward)},
    /* [pid] */
    {.section = "pid",
     .key = "kp",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 1e6,
     .unit = "cm^3/s per cm",
     .default_text = "83.5",
     .help = "proportional gain (paper Table II)",
     F(pid.kp)},
    {.section = "pid",
     .key = "ki",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 1e6,
     .unit = "cm^3/s per cm s",
     .default_text = "14.5",
     .help = "integral gain (paper Table II)",
     F(pid.ki)},
    {.section = "pid",
     .key = "kd",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 1e6,
     .unit = "cm^3/s per cm/s",
     .default_text = "120",
     .help = "derivative gain (paper Table II)",
     F(pid.kd)},
    {.section = "pid",
     .key = "filter_n",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 1000.0,
     .unit = "",
     .default_text = "10",
     .help = "derivative filter Tf = (Kd/Kp)/N; 0 = unfiltered",
     F(pid.filter_n)},
    {.section = "pid",
     .key = "b",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 1.0,
     .unit = "",
     .default_text = "1",
     .help = "setpoint weight in the P term",
     F(pid.b)},
    {.section = "pid",
     .key = "c",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 1.0,
     .unit = "",
     .default_text = "1",
     .help = "setpoint weight in the D term (deriv = on_error)",
     F(pid.c)},
    {.section = "pid",
     .key = "deriv",
     .type = TANK_CONFIG_ENUM,
     .names = derivs,
     .unit = "",
     .default_text = "on_error",
     .help = "derivative of the (weighted) error or of the measurement only",
     F(pid.deriv)},
    {.section = "pid",
     .key = "antiwindup",
     .type = TANK_CONFIG_ENUM,
     .names = antiwindups,
     .unit = "",
     .default_text = "back_calculation",
     .help = "integrator anti-windup at the pump limits",
     F(pid.antiwindup)},
    {.section = "pid",
     .key = "tt",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.001,
     .max = 1000.0,
     .unit = "s",
     .default_text = "auto",
     .help = "back-calculation tracking time, at least one period; auto = max(period, sqrt(Ti Td)) for the "
             "gains in use (0 still means auto, with a deprecation warning)",
     F(pid.tt_s),
     .auto_word = "auto",
     TANK_CONFIG_AUTO_FLAG(controller_config_t, pid.tt_auto),
     .auto_legacy_zero = true},
    /* [fuzzy] */
    {.section = "fuzzy",
     .key = "fis",
     .type = TANK_CONFIG_STRING,
     .unit = "",
     .default_text = TANK_DEFAULT_FIS,
     .help = "Mamdani .fis file scheduling Kp, Ki, Kd from E, CE; a relative path is tried from the working "
             "directory, then from the source tree (--fis)",
     F(fuzzy.fis)},
    {.section = "fuzzy",
     .key = "ge",
     .type = TANK_CONFIG_DOUBLE,
     .min = 1e-6,
     .max = 1e6,
     .unit = "",
     .default_text = "1",
     .help = "scaling of E (cm) into the FIS input",
     F(fuzzy.ge)},
    {.section = "fuzzy",
     .key = "gce",
     .type = TANK_CONFIG_DOUBLE,
     .min = 1e-6,
     .max = 1e6,
     .unit = "",
     .default_text = "1",
     .help = "scaling of CE (cm/s) into the FIS input",
     F(fuzzy.gce)},
    {.section = "fuzzy",
     .key = "ce_filter",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 100.0,
     .unit = "s",
     .default_text = "0.5",
     .help = "time constant of each of the two low-pass stages that filter CE (docs/fuzzy_pid.md)",
     F(fuzzy.ce_filter_s)},
    {.section = "fuzzy",
     .key = "ki_min",
     .type = TANK_CONFIG_DOUBLE,
     .min = 1e-6,
     .max = 1e6,
     .unit = "cm^3/s per cm s",
     .default_text = "1",
     .help = "floor of the scheduled Ki (integral never off)",
     F(fuzzy.ki_min)},
    {.section = "fuzzy",
     .key = "rule_base",
     .type = TANK_CONFIG_ENUM,
     .names = rule_bases,
     .unit = "",
     .default_text = "paper",
     .help =
         "paper: fuzzy.fis gives the gains (the paper's design); improved: fuzzy.improved_fis gives factors "
         "on the [schedule] gains from normalised E, CE (docs/fuzzy_pid.md)",
     F(fuzzy.rule_base)},
    {.section = "fuzzy",
     .key = "improved_fis",
     .type = TANK_CONFIG_STRING,
     .unit = "",
     .default_text = TANK_DEFAULT_IMPROVED_FIS,
     .help =
         "Mamdani .fis of the improved rule base (inputs E/Es, CE Tce/Es; outputs factors on Kp, Ki, Kd); "
         "relative paths as for fuzzy.fis",
     F(fuzzy.improved_fis)},
    {.section = "fuzzy",
     .key = "e_scale_min",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.01,
     .max = 30.0,
     .unit = "cm",
     .default_text = "1",
     .help = "improved: the error scale Es is |E| at the last setpoint change, at least this",
     F(fuzzy.e_scale_min_cm)},
    {.section = "fuzzy",
     .key = "ce_time",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.01,
     .max = 1000.0,
     .unit = "s",
     .default_text = "10",
     .help = "improved: CE enters the FIS as CE Tce/Es",
     F(fuzzy.ce_time_s)},
    {.section = "fuzzy",
     .key = "b",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 1.0,
     .unit = "",
     .default_text = "0.6",
     .help = "improved: setpoint weight in P (the paper rule base keeps its 0.85)",
     F(fuzzy.b)},
    /* [schedule]: SIMC gains (Skogestad's half rule on the linearised rig, pump lag 1 s, h = 10 ms) with
     * tau_c chosen at each point for Ms = 1.6 (tests/unit/controller/test_controller_design.c) */
    {.section = "schedule",
     .key = "h2",
     .type = TANK_CONFIG_DOUBLE_LIST,
     .min = 0.0,
     .max = 30.0,
     .unit = "cm",
     .default_text = "3, 4, 5, 7, 9, 12, 15, 18",
     .help =
         "operating points of the gain table, strictly increasing; gains are interpolated linearly in the "
         "measured H2 and held beyond the ends",
     F(schedule.h2_cm)},
    {.section = "schedule",
     .key = "kp",
     .type = TANK_CONFIG_DOUBLE_LIST,
     .min = 0.0,
     .max = 1e6,
     .unit = "cm^3/s per cm",
     .default_text = "83.18, 78.21, 74.93, 70.76, 68.18, 65.69, 64.06, 62.90",
     .help = "proportional gain at each point (default: SIMC at Ms = 1.6)",
     F(schedule.kp)},
    {.section = "schedule",
     .key = "ki",
     .type = TANK_CONFIG_DOUBLE_LIST,
     .min = 0.0,
     .max = 1e6,
     .unit = "cm^3/s per cm s",
     .default_text = "11.228, 9.707, 8.724, 7.492, 6.729, 5.985, 5.485, 5.118",
     .help = "integral gain at each point",
     F(schedule.ki)},
    {.section = "schedule",
     .key = "kd",
     .type = TANK_CONFIG_DOUBLE_LIST,
     .min = 0.0,
     .max = 1e6,
     .unit = "cm^3/s per cm/s",
     .default_text = "125.45, 130.41, 135.13, 143.72, 151.35, 161.46, 170.36, 178.36",
     .help = "derivative gain at each point (derivative on the measurement, filter pid.filter_n)",
     F(schedule.kd)},
    {.section = "schedule",
     .key = "b",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 1.0,
     .unit = "",
     .default_text = "0.3",
     .help =
         "setpoint weight in P of scheduled_pid (its other settings are [pid]'s, derivative on measurement)",
     F(schedule.b)},
    /* [pump] */
    {.section = "pump",
     .key = "q_max",
     .type = TANK_CONFIG_DOUBLE,
     .min = 1.0,
     .max = 300.0,
     .unit = "cm^3/s",
     .default_text = "300",
     .help = "pump limit; the algorithms' output range is 0 .. q_max (paper Table I)",
     F(pump.q_max_cm3s)},
    {.section = "pump",
     .key = "lag",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 100.0,
     .unit = "s",
     .default_text = "1",
     .help =
         "pump time constant Tc (paper eq. (25)); the feedback is compared with the command through this lag",
     F(pump.lag_s)},
    {.section = "pump",
     .key = "fb_tolerance",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.01,
     .max = 300.0,
     .unit = "cm^3/s",
     .default_text = "10",
     .help = "allowed distance of the feedback from the lagged command (its envelope over "
             "pump.fb_lag_uncertainty)",
     F(pump.fb_tolerance_cm3s)},
    {.section = "pump",
     .key = "fb_lag_uncertainty",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 0.8,
     .unit = "",
     .default_text = "0.25",
     .help = "relative error of pump.lag the feedback check allows: the feedback is compared with the "
             "envelope of the command through lags pump.lag x (1 -+ this)",
     F(pump.fb_lag_uncertainty)},
    {.section = "pump",
     .key = "fb_gain_uncertainty",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 0.8,
     .unit = "",
     .default_text = "0.25",
     .help = "relative error of the drive's flow per unit of command the feedback check allows: the lag "
             "envelope is widened to (1 -+ this) times itself (a 20 % pump-gain error is no fault)",
     F(pump.fb_gain_uncertainty)},
    {.section = "pump",
     .key = "fb_time",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 100.0,
     .unit = "s",
     .default_text = "1",
     .help = "a disagreement lasting longer is the PUMP_FEEDBACK fault",
     F(pump.fb_time_s)},
    {.section = "pump",
     .key = "fb_timeout",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.001,
     .max = 60.0,
     .unit = "s",
     .default_text = "0.1",
     .help = "no valid PUMP_FB for longer than this (controller time) after a SYNC it should answer is "
             "PUMP_FB_TIMEOUT",
     F(pump.fb_timeout_s)},
    {.section = "pump",
     .key = "dead_band",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 300.0,
     .unit = "cm^3/s",
     .default_text = "0",
     .help = "the drive's dead band (hil commission measures it): commands below it deliver no flow. The "
             "controller commands 0 or at least this, and expects 0 below it (docs/real-rig.md)",
     F(pump.dead_band_cm3s)},
    {.section = "pump",
     .key = "curve_cmd",
     .type = TANK_CONFIG_DOUBLE_LIST,
     .min = 0.0,
     .max = 300.0,
     .unit = "cm^3/s",
     .default_text = "0, 300",
     .help = "the drive's pump curve, commands of its points (2 .. 8, strictly increasing; hil commission "
             "writes it): the algorithm's flow goes out as the command the inverse curve gives, and the "
             "feedback check expects the curve's flow. The default is the ideal drive (no change)",
     F(pump.curve_cmd_cm3s)},
    {.section = "pump",
     .key = "curve_flow",
     .type = TANK_CONFIG_DOUBLE_LIST,
     .min = 0.0,
     .max = 300.0,
     .unit = "cm^3/s",
     .default_text = "0, 300",
     .help = "the flows the drive delivers at the pump.curve_cmd points (as many points, non-decreasing, the "
             "last above the first: the curve must be invertible)",
     F(pump.curve_flow_cm3s)},
    /* [rig] */
    {.section = "rig",
     .key = "a1",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 1000.0,
     .unit = "cm^(5/2)/s",
     .default_text = "14.3",
     .help = "tank-1 outlet coefficient (paper Table I, whose unit cm^(3/2)/s is a slip), for the "
             "steady-state checks",
     F(rig.a1)},
    {.section = "rig",
     .key = "a2",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 1000.0,
     .unit = "cm^(5/2)/s",
     .default_text = "14.3",
     .help = "tank-2 outlet coefficient (paper Table I)",
     F(rig.a2)},
    {.section = "rig",
     .key = "a3",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.001,
     .max = 1000.0,
     .unit = "cm^(5/2)/s",
     .default_text = "20",
     .help = "coefficient of the tank 1 -> tank 2 connection (paper Table I)",
     F(rig.a3)},
    {.section = "rig",
     .key = "profile",
     .type = TANK_CONFIG_ENUM,
     .names = profiles,
     .unit = "",
     .default_text = "native",
     .help =
         "what is on the bus: native = our nodes and DBC frames with E2E; cia401 = one CANopen CiA 401 I/O "
         "module ([cia401], docs/real-rig.md; no E2E: UNPROTECTED); vendor = a drive and transmitters with "
         "frames of their own by the vendor's DBC ([vendor], from `scripts/hil vendor-map`; no E2E: "
         "UNPROTECTED; our LEVEL_SWITCH node stays on the bus)",
     F(rig.profile)},
    /* [cia401]: the CANopen CiA 401 I/O module (rig.profile = cia401) */
    {.section = "cia401",
     .key = "node_id",
     .type = TANK_CONFIG_INT,
     .min = 1,
     .max = 127,
     .unit = "",
     .default_text = "32",
     .help = "CANopen node id of the module; its COB-IDs (0x080/0x180/0x200/0x580/0x600/0x700 + id) must be "
             "free in the DBC (so not 1..6 or 16)",
     F(cia401.node_id)},
    {.section = "cia401",
     .key = "heartbeat",
     .type = TANK_CONFIG_INT,
     .min = 1,
     .max = 65535,
     .unit = "ms",
     .default_text = "100",
     .help = "heartbeat producer time written to the module (0x1017); below supervisor.heartbeat_timeout",
     F(cia401.heartbeat_ms)},
    {.section = "cia401",
     .key = "consumer",
     .type = TANK_CONFIG_INT,
     .min = 0,
     .max = 65535,
     .unit = "ms",
     .default_text = "1250",
     .help = "module's consumer time of our heartbeat (0x1016 sub 1): silent that long, the module sets its "
             "output to 0 flow (0x6443/0x6444); 0: not written, else at least 2 periods of our heartbeat "
             "(HEARTBEAT_CONTROLLER, 500 ms): 1000 ms",
     F(cia401.consumer_ms)},
    {.section = "cia401",
     .key = "sdo_timeout",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.001,
     .max = 10.0,
     .unit = "s",
     .default_text = "0.5",
     .help = "no answer to one start-up SDO write for this long (controller time): the configuration failed, "
             "retried after retry",
     F(cia401.sdo_timeout_s)},
    {.section = "cia401",
     .key = "boot_wait",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.001,
     .max = 10.0,
     .unit = "s",
     .default_text = "0.1",
     .help = "after the NMT reset, configuration starts at the boot-up message or after this long",
     F(cia401.boot_wait_s)},
    {.section = "cia401",
     .key = "retry",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.01,
     .max = 60.0,
     .unit = "s",
     .default_text = "1",
     .help = "a failed configuration, or a module whose heartbeat stays lost, is reset and configured again "
             "after this long",
     F(cia401.retry_s)},
    {.section = "cia401",
     .key = "ai_raw_4ma",
     .type = TANK_CONFIG_DOUBLE,
     .min = -32768.0,
     .max = 32767.0,
     .unit = "",
     .default_text = "4000",
     .help = "raw analogue input value (0x6401) at 4 mA (the default: 1 count = 1 uA)",
     F(cia401.ai_raw_4ma)},
    {.section = "cia401",
     .key = "ai_raw_20ma",
     .type = TANK_CONFIG_DOUBLE,
     .min = -32768.0,
     .max = 32767.0,
     .unit = "",
     .default_text = "20000",
     .help = "raw analogue input value at 20 mA",
     F(cia401.ai_raw_20ma)},
    {.section = "cia401",
     .key = "level1_ma1",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 25.0,
     .unit = "mA",
     .default_text = "4",
     .help = "level 1 calibration, first point: current",
     F(cia401.level_ma1[0])},
    {.section = "cia401",
     .key = "level1_cm1",
     .type = TANK_CONFIG_DOUBLE,
     .min = -100.0,
     .max = 100.0,
     .unit = "cm",
     .default_text = "0",
     .help = "level 1 calibration, first point: level at level1_ma1",
     F(cia401.level_cm1[0])},
    {.section = "cia401",
     .key = "level1_ma2",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 25.0,
     .unit = "mA",
     .default_text = "20",
     .help = "level 1 calibration, second point: current (not level1_ma1)",
     F(cia401.level_ma2[0])},
    {.section = "cia401",
     .key = "level1_cm2",
     .type = TANK_CONFIG_DOUBLE,
     .min = -100.0,
     .max = 100.0,
     .unit = "cm",
     .default_text = "50",
     .help = "level 1 calibration, second point: level at level1_ma2",
     F(cia401.level_cm2[0])},
    {.section = "cia401",
     .key = "level2_ma1",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 25.0,
     .unit = "mA",
     .default_text = "4",
     .help = "level 2 calibration, first point: current",
     F(cia401.level_ma1[1])},
    {.section = "cia401",
     .key = "level2_cm1",
     .type = TANK_CONFIG_DOUBLE,
     .min = -100.0,
     .max = 100.0,
     .unit = "cm",
     .default_text = "0",
     .help = "level 2 calibration, first point: level at level2_ma1",
     F(cia401.level_cm1[1])},
    {.section = "cia401",
     .key = "level2_ma2",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 25.0,
     .unit = "mA",
     .default_text = "20",
     .help = "level 2 calibration, second point: current (not level2_ma1)",
     F(cia401.level_ma2[1])},
    {.section = "cia401",
     .key = "level2_cm2",
     .type = TANK_CONFIG_DOUBLE,
     .min = -100.0,
     .max = 100.0,
     .unit = "cm",
     .default_text = "50",
     .help = "level 2 calibration, second point: level at level2_ma2",
     F(cia401.level_cm2[1])},
    {.section = "cia401",
     .key = "ao_raw_zero",
     .type = TANK_CONFIG_DOUBLE,
     .min = -32768.0,
     .max = 32767.0,
     .unit = "",
     .default_text = "0",
     .help = "raw analogue output value (0x6411) for 0 cm^3/s",
     F(cia401.ao_raw_zero)},
    {.section = "cia401",
     .key = "ao_raw_full",
     .type = TANK_CONFIG_DOUBLE,
     .min = -32768.0,
     .max = 32767.0,
     .unit = "",
     .default_text = "30000",
     .help = "raw analogue output value for ao_flow_full (not ao_raw_zero)",
     F(cia401.ao_raw_full)},
    {.section = "cia401",
     .key = "ao_flow_full",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.01,
     .max = 10000.0,
     .unit = "cm^3/s",
     .default_text = "300",
     .help = "pump flow at ao_raw_full",
     F(cia401.ao_flow_full_cm3s)},
    /* [vendor]: rig signals on the vendor's DBC (rig.profile = vendor; protocol/vendor_map.h) */
    VENDOR_MAP_CONFIG_KEYS(controller_config_t, CC_VENDOR_HELP, CC_VENDOR_OK_HELP),
    /* [level1], [level2]: sensor calibration (docs/real-rig.md) */
    {.section = "level1",
     .key = "offset",
     .type = TANK_CONFIG_DOUBLE,
     .min = -50.0,
     .max = 50.0,
     .unit = "cm",
     .default_text = "0",
     .help =
         "calibration of the tank-1 level sensor: its reading at level 0 (the sensor reads gain * level + "
         "offset; the controller uses (reading - offset) / gain; hil commission measures it)",
     F(level1.offset_cm)},
    {.section = "level1",
     .key = "gain",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.1,
     .max = 10.0,
     .unit = "",
     .default_text = "1",
     .help = "calibration of the tank-1 level sensor: reading change per cm of level (see level1.offset)",
     F(level1.gain)},
    {.section = "level2",
     .key = "offset",
     .type = TANK_CONFIG_DOUBLE,
     .min = -50.0,
     .max = 50.0,
     .unit = "cm",
     .default_text = "0",
     .help =
         "calibration of the tank-2 level sensor: its reading at level 0 (the sensor reads gain * level + "
         "offset; the controller uses (reading - offset) / gain; hil commission measures it)",
     F(level2.offset_cm)},
    {.section = "level2",
     .key = "gain",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.1,
     .max = 10.0,
     .unit = "",
     .default_text = "1",
     .help = "calibration of the tank-2 level sensor: reading change per cm of level (see level2.offset)",
     F(level2.gain)},
    /* [supervisor] */
    {.section = "supervisor",
     .key = "level_timeout",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.001,
     .max = 60.0,
     .unit = "s",
     .default_text = "0.1",
     .help = "no valid LEVEL1/LEVEL2 frame for this long: LEVELn_TIMEOUT",
     F(supervisor.level_timeout_s)},
    {.section = "supervisor",
     .key = "switch_timeout",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.001,
     .max = 60.0,
     .unit = "s",
     .default_text = "0.5",
     .help = "no valid LEVEL_SWITCH frame for this long: HH_SWITCH (five of its 100 ms cycles: a random loss "
             "of a few frames in a row is not a lost node; a trip itself is sent at once, not on the cycle)",
     F(supervisor.switch_timeout_s)},
    {.section = "supervisor",
     .key = "heartbeat_timeout",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.001,
     .max = 60.0,
     .unit = "s",
     .default_text = "1.75",
     .help =
         "no heartbeat of PUMP/LEVEL1/LEVEL2/SWITCH for this long (3.5 of their 500 ms periods): "
         "HB_<node> (SWITCH: HH_SWITCH); a silent PUMP, LEVEL1 or LEVEL2 trips sooner on its data timeout",
     F(supervisor.heartbeat_timeout_s)},
    {.section = "supervisor",
     .key = "e2e_error_limit",
     .type = TANK_CONFIG_INT,
     .min = 1,
     .max = 1000,
     .unit = "",
     .default_text = "3",
     .help = "consecutive E2E errors (CRC, sequence, repeated) on one stream: E2E_<stream> (a burst)",
     F(supervisor.e2e_error_limit)},
    {.section = "supervisor",
     .key = "e2e_error_budget",
     .type = TANK_CONFIG_INT,
     .min = 1,
     .max = 10000,
     .unit = "",
     .default_text = "10",
     .help = "leaky bucket per stream: each E2E error adds 1, e2e_leak drains it; this level is E2E_<stream> "
             "(every 2nd frame bad at 100 Hz: 0.21 s)",
     F(supervisor.e2e_error_budget)},
    {.section = "supervisor",
     .key = "e2e_leak",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 1000.0,
     .unit = "1/s",
     .default_text = "2",
     .help = "E2E errors per second the buckets forget: a sustained error rate above it trips",
     F(supervisor.e2e_leak_per_s)},
    {.section = "supervisor",
     .key = "duplicate_limit",
     .type = TANK_CONFIG_INT,
     .min = 1,
     .max = 1000,
     .unit = "",
     .default_text = "3",
     .help = "periods in which one stream brought 2+ frames, one REPEATED or WRONG_SEQUENCE (two senders on "
             "one ID), leaking at e2e_leak: DUPLICATE_NODE",
     F(supervisor.duplicate_limit)},
    {.section = "supervisor",
     .key = "rate_window",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.01,
     .max = 60.0,
     .unit = "s",
     .default_text = "1",
     .help = "window of the frame-rate check of LEVEL1, LEVEL2 and PUMP_FB",
     F(supervisor.rate_window_s)},
    {.section = "supervisor",
     .key = "max_frames_per_period",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.1,
     .max = 100.0,
     .unit = "",
     .default_text = "1.5",
     .help = "more frames of one stream per time.period over rate_window (the nodes send 1): DUPLICATE_NODE; "
             "raise it for level sensors faster than the control rate",
     F(supervisor.max_frames)},
    {.section = "supervisor",
     .key = "high_high",
     .type = TANK_CONFIG_DOUBLE,
     .min = 1.0,
     .max = 30.0,
     .unit = "cm",
     .default_text = "28",
     .help = "high-high level of either tank (rim 30 cm): pump forced off",
     F(supervisor.high_high_cm)},
    {.section = "supervisor",
     .key = "hh_hysteresis",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 10.0,
     .unit = "cm",
     .default_text = "1",
     .help = "the interlock releases when both levels are below high_high - this",
     F(supervisor.hh_hysteresis_cm)},
    {.section = "supervisor",
     .key = "hh_trip",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 3600.0,
     .unit = "s",
     .default_text = "10",
     .help = "interlock active this long in total within supervisor.hh_window: SAFE (HIGH_HIGH_PERSIST); "
             "0 = at once",
     F(supervisor.hh_trip_s)},
    {.section = "supervisor",
     .key = "hh_window",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.01,
     .max = 36000.0,
     .unit = "s",
     .default_text = "30",
     .help = "sliding window of hh_trip, >= hh_trip: an interlock that releases and re-engages (a pump "
             "cycling against it) adds up its active time",
     F(supervisor.hh_window_s)},
    {.section = "supervisor",
     .key = "hh_predict",
     .type = TANK_CONFIG_BOOL,
     .unit = "",
     .default_text = "true",
     .help = "predictive high-high: the interlock also engages when H1 plus the rise the flow still in the "
             "pump lag can cause (rig.a1/a3, plausibility.area1/uncertainty, pump.lag) reaches high_high",
     F(supervisor.hh_predict)},
    {.section = "supervisor",
     .key = "low_low1",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 30.0,
     .unit = "cm",
     .default_text = "1",
     .help = "tank-1 low level: warning LOW_LOW1 only (the pump draws from a sump)",
     F(supervisor.low_low1_cm)},
    {.section = "supervisor",
     .key = "reset",
     .type = TANK_CONFIG_BOOL,
     .unit = "",
     .default_text = "false",
     .runtime = true,
     .help = "events file: '1' asks to leave SAFE (refused while a fault persists)",
     F(supervisor.reset)},
    /* [hmi], [inject]: timed actions of the events file, carried out in controller time (defect 8) */
    {.section = "hmi",
     .key = "setpoint",
     .type = TANK_CONFIG_DOUBLE,
     .min = -1000.0,
     .max = 1000.0,
     .unit = "cm",
     .default_text = "9",
     .runtime = true,
     .help = "events file: an HMI's SET_SETPOINT, handled exactly as a TANK_CONTROLLER_CMD received over LCM "
             "at that controller time (range-checked by the controller, not here)",
     F(hmi.setpoint_cm)},
    {.section = "hmi",
     .key = "reset",
     .type = TANK_CONFIG_BOOL,
     .unit = "",
     .default_text = "false",
     .runtime = true,
     .help = "events file: '1' is an HMI's RESET, handled as a TANK_CONTROLLER_CMD RESET received over LCM",
     F(hmi.reset)},
    {.section = "inject",
     .key = "stall",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 600.0,
     .unit = "s",
     .default_text = "0",
     .runtime = true,
     .help = "events file: the process stops for this much wall-clock time right after that period's frames "
             "went out, as SIGSTOP/SIGCONT would stop it (fault injection)",
     F(inject.stall_s)},
    /* [plausibility]: the level monitor (controller/level_monitor.h, docs/controller.md) */
    {.section = "plausibility",
     .key = "area1",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.01,
     .max = 1e6,
     .unit = "cm^2",
     .default_text = "32",
     .help = "tank-1 cross section A1 (paper Table I)",
     F(plausibility.area1_cm2)},
    {.section = "plausibility",
     .key = "area2",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.01,
     .max = 1e6,
     .unit = "cm^2",
     .default_text = "32",
     .help = "tank-2 cross section A2 (paper Table I)",
     F(plausibility.area2_cm2)},
    {.section = "plausibility",
     .key = "uncertainty",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0,
     .max = 0.8,
     .unit = "",
     .default_text = "0.25",
     .help = "relative error allowed on rig.a1..a3, area1/2, the pump gain and pump.lag (every flow term of "
             "a bound is inflated by it)",
     F(plausibility.uncertainty)},
    {.section = "plausibility",
     .key = "disturbance1",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0,
     .max = 1000,
     .unit = "cm^3/s",
     .default_text = "30",
     .help = "unmeasured inflow or outflow allowed on tank 1 (the paper's load is 20 cm^3/s)",
     F(plausibility.disturbance1_cm3s)},
    {.section = "plausibility",
     .key = "disturbance2",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0,
     .max = 1000,
     .unit = "cm^3/s",
     .default_text = "30",
     .help = "unmeasured inflow or outflow allowed on tank 2",
     F(plausibility.disturbance2_cm3s)},
    {.section = "plausibility",
     .key = "rate",
     .type = TANK_CONFIG_BOOL,
     .unit = "",
     .default_text = "true",
     .help = "rate check: a reading that moves faster than the tank can is LEVELn_IMPLAUSIBLE",
     F(plausibility.rate)},
    {.section = "plausibility",
     .key = "rate_window",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.001,
     .max = 10,
     .unit = "s",
     .default_text = "0.1",
     .help = "shortest time over which the rate check compares readings (1 .. 511 periods)",
     F(plausibility.rate_window_s)},
    {.section = "plausibility",
     .key = "rate_window2",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0,
     .max = 10,
     .unit = "s",
     .default_text = "1",
     .help =
         "second rate-check window (0 or 1 .. 511 periods; 0: unused): slower falls than rate_window sees",
     F(plausibility.rate_window2_s)},
    {.section = "plausibility",
     .key = "rate_window3",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0,
     .max = 10,
     .unit = "s",
     .default_text = "3",
     .help = "third rate-check window (0 or 1 .. 511 periods; 0: unused)",
     F(plausibility.rate_window3_s)},
    {.section = "plausibility",
     .key = "rate_noise",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0,
     .max = 10,
     .unit = "cm",
     .default_text = "0.25",
     .help = "sensor noise allowed on top of the physical change (rate and consistency checks)",
     F(plausibility.rate_noise_cm)},
    {.section = "plausibility",
     .key = "frozen",
     .type = TANK_CONFIG_BOOL,
     .unit = "",
     .default_text = "true",
     .help = "frozen check: a reading unchanged while the flow into its tank changed is LEVELn_IMPLAUSIBLE",
     F(plausibility.frozen)},
    {.section = "plausibility",
     .key = "frozen_time",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.01,
     .max = 600,
     .unit = "s",
     .default_text = "3",
     .help = "how long a reading may stay unchanged after its inflow changed by frozen_flow",
     F(plausibility.frozen_time_s)},
    {.section = "plausibility",
     .key = "frozen_flow",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.1,
     .max = 1000,
     .unit = "cm^3/s",
     .default_text = "20",
     .help = "change of the inflow that must move the level",
     F(plausibility.frozen_flow_cm3s)},
    {.section = "plausibility",
     .key = "consistency",
     .type = TANK_CONFIG_BOOL,
     .unit = "",
     .default_text = "true",
     .help = "consistency check: more inflow than the tank can drain at its reading while the reading does "
             "not rise is LEVELn_IMPLAUSIBLE",
     F(plausibility.consistency)},
    {.section = "plausibility",
     .key = "consistency_time",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.01,
     .max = 600,
     .unit = "s",
     .default_text = "1",
     .help = "how long the inconsistency may last",
     F(plausibility.consistency_time_s)},
    {.section = "plausibility",
     .key = "residual",
     .type = TANK_CONFIG_BOOL,
     .unit = "",
     .default_text = "true",
     .help = "model residual: the tank observer cannot explain the readings within disturbance + "
             "uncertainty: MODEL_RESIDUAL",
     F(plausibility.residual)},
    {.section = "plausibility",
     .key = "residual_tau",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.01,
     .max = 100,
     .unit = "s",
     .default_text = "0.5",
     .help = "time constant of the observer (both poles at -1/tau)",
     F(plausibility.residual_tau_s)},
    {.section = "plausibility",
     .key = "residual_time",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0,
     .max = 600,
     .unit = "s",
     .default_text = "0.3",
     .help = "how long the residual may exceed its bound",
     F(plausibility.residual_time_s)},
    {.section = "plausibility",
     .key = "coupling_disturbance",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0,
     .max = 1000,
     .unit = "cm^3/s",
     .default_text = "10",
     .help = "allowance of the coupling residual (both tanks see the connection flow from the readings too "
             "large: H1 - H2 read too large, e.g. H2 failing low)",
     F(plausibility.coupling_disturbance_cm3s)},
    /* [manual], [autotune]: open-loop mode and the relay autotuner (docs/autotune.md) */
    {.section = "manual",
     .key = "q",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 300.0,
     .unit = "cm^3/s",
     .default_text = "0",
     .runtime = true,
     .help = "manual mode's pump flow (limited to pump.q_max): a run that starts in manual starts here; a "
             "switch to manual holds the flow applied last and a later manual.q sets a new one",
     F(manual.q_cm3s)},
    {.section = "autotune",
     .key = "d",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.01,
     .max = 300.0,
     .unit = "cm^3/s",
     .default_text = "40",
     .help = "relay amplitude: pump = bias +- d (limited to 0 .. pump.q_max around the bias)",
     F(autotune.d_cm3s)},
    {.section = "autotune",
     .key = "hysteresis",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 10.0,
     .unit = "cm",
     .default_text = "0.1",
     .help = "relay hysteresis eps (above the sensor noise: about 5 std)",
     F(autotune.hysteresis_cm)},
    {.section = "autotune",
     .key = "amplitude_max",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.01,
     .max = 20.0,
     .unit = "cm",
     .default_text = "2",
     .help = "largest excursion of H2 from the setpoint: a larger cycle scales d down",
     F(autotune.amplitude_max_cm)},
    {.section = "autotune",
     .key = "level_min",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 30.0,
     .unit = "cm",
     .default_text = "1",
     .help = "H2 below this ends the test (pump back to the bias)",
     F(autotune.level_min_cm)},
    {.section = "autotune",
     .key = "level_max",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.0,
     .max = 30.0,
     .unit = "cm",
     .default_text = "26",
     .help = "H2 above this ends the test (the high-high interlock acts as always)",
     F(autotune.level_max_cm)},
    {.section = "autotune",
     .key = "cycles",
     .type = TANK_CONFIG_INT,
     .min = 2,
     .max = 20,
     .unit = "",
     .default_text = "3",
     .help = "consecutive cycles whose period and amplitude must agree",
     F(autotune.cycles)},
    {.section = "autotune",
     .key = "tolerance",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.001,
     .max = 0.5,
     .unit = "",
     .default_text = "0.05",
     .help = "relative agreement of the cycles' period and amplitude (sensor noise jitters each cycle by "
             "1-3 %)",
     F(autotune.tolerance)},
    {.section = "autotune",
     .key = "timeout",
     .type = TANK_CONFIG_DOUBLE,
     .min = 1.0,
     .max = 1e5,
     .unit = "s",
     .default_text = "600",
     .help = "no result by then: the test ends (pump back to the bias, manual mode)",
     F(autotune.timeout_s)},
    {.section = "autotune",
     .key = "rule",
     .type = TANK_CONFIG_ENUM,
     .names = tune_rules,
     .unit = "",
     .default_text = "zn",
     .help = "gains handed to the PID by after = pid: zn Ziegler-Nichols, tl Tyreus-Luyben, simc SIMC PI "
             "(all three are logged)",
     F(autotune.rule)},
    {.section = "autotune",
     .key = "after",
     .type = TANK_CONFIG_ENUM,
     .names = tune_afters,
     .unit = "",
     .default_text = "hold",
     .help = "after a result: hold = manual mode at the measured bias; pid = PID with the rule's gains",
     F(autotune.after)},
    {.section = "autotune",
     .key = "gain",
     .type = TANK_CONFIG_ENUM,
     .names = tune_gains,
     .unit = "",
     .default_text = "bias",
     .help = "process gain of the FOPDT estimate: bias = 2 H2 / bias (square-root outflows), given = "
             "autotune.process_gain",
     F(autotune.gain)},
    {.section = "autotune",
     .key = "process_gain",
     .type = TANK_CONFIG_DOUBLE,
     .min = 1e-6,
     .max = 1e3,
     .unit = "cm per cm^3/s",
     .default_text = "0.188",
     .help = "process gain K for gain = given",
     F(autotune.process_gain)},
    {.section = "autotune",
     .key = "tau_c",
     .type = TANK_CONFIG_DOUBLE,
     .min = 0.01,
     .max = 100.0,
     .unit = "",
     .default_text = "1",
     .help = "SIMC closed-loop time constant as a multiple of the estimated dead time",
     F(autotune.tau_c_factor)},
};

/* The names of tank-controller before both processes used [can] iface and [lcm] url. */
static const tank_config_alias_t aliases[] = {
    {.old_section = "io", .old_key = "iface", .section = "can", .key = "iface"},
    {.old_section = "io", .old_key = "lcm_url", .section = "lcm", .key = "url"},
};

static const tank_config_schema_t schema = {
    .program = "tank-controller",
    .intro =
        "Generated by `tank-controller --help-config` from the key table in controller/controller_config.c; "
        "do not edit (the CTest test `controller.config_doc` fails when it is stale).\n\n"
        "Config files are INI (`[section]`, `key = value`, `;` or `#` comments), given with `--config FILE`; "
        "`--set section.key=value` overrides one key after the file. Keys marked run-time may also change "
        "in an events file (`--events FILE`, lines `T_S section.key value`). Cross-key checks: "
        "`setpoint.min < setpoint.max`, `setpoint.h1_max < supervisor.high_high - supervisor.hh_hysteresis`, "
        "the setpoint feasible at start, timeouts and a numeric `pid.tt` of at least one period. The former "
        "names `io.iface` and "
        "`io.lcm_url` still work, with a deprecation warning: use `can.iface` and `lcm.url`.",
    .keys = keys,
    .n_keys = sizeof keys / sizeof keys[0],
    .aliases = aliases,
    .n_aliases = sizeof aliases / sizeof aliases[0],
};

const tank_config_schema_t *controller_config_schema(void)
{
    return &schema;
}

tank_config_status_t controller_config_defaults(controller_config_t *cfg, tank_error_t *err)
{
    return tank_config_defaults(&schema, cfg, err);
}

double controller_config_steady_h1_cm(const controller_rig_config_t *rig, double h2_cm)
{
    const double ratio = rig->a2 / rig->a3;
    return h2_cm * (1.0 + ratio * ratio);
}

double controller_config_steady_flow_cm3s(const controller_rig_config_t *rig, double h2_cm)
{
    const double h1 = controller_config_steady_h1_cm(rig, h2_cm);
    return rig->a1 * sqrt(h1 > 0.0 ? h1 : 0.0) + rig->a2 * sqrt(h2_cm > 0.0 ? h2_cm : 0.0);
}

const char *controller_config_fis_path(const controller_config_t *cfg)
{
    return cfg->fuzzy.rule_base == CONTROLLER_RULE_BASE_IMPROVED ? cfg->fuzzy.improved_fis : cfg->fuzzy.fis;
}

fis_status_t controller_config_load_fis(const controller_config_t *cfg, const char *source_dir,
                                        fuzzy_config_t *out, tank_error_t *err)
{
    const char *path = controller_config_fis_path(cfg);
    char in_tree[TANK_ERROR_FILE_MAX];
    if (source_dir != NULL && path[0] != '/' && access(path, R_OK) != 0) {
        const int n = snprintf(in_tree, sizeof in_tree, "%s/%s", source_dir, path);
        if (n > 0 && (size_t)n < sizeof in_tree && access(in_tree, R_OK) == 0) {
            path = in_tree;
        }
    }
    tank_error_t load_err;
    const fis_status_t st = fis_load_file(path, out, &load_err);
    if (st != FIS_OK) {
        tank_error_set(err, "%s = '%s': line %u: %s",
                       cfg->fuzzy.rule_base == CONTROLLER_RULE_BASE_IMPROVED ? "fuzzy.improved_fis"
                                                                             : "fuzzy.fis",
                       path, load_err.line, load_err.message);
        err->line = load_err.line;
    }
    return st;
}

/* Highest H2 whose steady flow stays within q_max (flow grows monotonically with H2): bisection. */
static double highest_h2_for_flow(const controller_config_t *cfg)
{
    double lo = 0.0;
    double hi = 30.0;
    for (int i = 0; i < 60; i++) {
        const double mid = 0.5 * (lo + hi);
        if (controller_config_steady_flow_cm3s(&cfg->rig, mid) <= cfg->pump.q_max_cm3s) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    return lo;
}

double controller_config_stall_timeout_s(const controller_config_t *cfg)
{
    return cfg->time.stall_timeout_auto ? fmin(cfg->supervisor.level_timeout_s, cfg->pump.fb_timeout_s)
                                        : cfg->time.stall_timeout_s;
}

pump_curve_status_t controller_config_pump_curve(const controller_config_t *cfg, pump_curve_t *out,
                                                 tank_error_t *err)
{
    const controller_pump_config_t *p = &cfg->pump;
    return pump_curve_init(out, p->dead_band_cm3s, p->curve_cmd_cm3s.v, p->curve_cmd_cm3s.n,
                           p->curve_flow_cm3s.v, p->curve_flow_cm3s.n, err);
}

const char *controller_config_strerror(controller_config_status_t status)
{
    switch (status) {
    case CONTROLLER_CONFIG_OK:
        return "ok";
    case CONTROLLER_CONFIG_ERR_LIMITS:
        return "setpoint.min must be below setpoint.max";
    case CONTROLLER_CONFIG_ERR_H1_MAX:
        return "setpoint.h1_max must be below supervisor.high_high - supervisor.hh_hysteresis";
    case CONTROLLER_CONFIG_ERR_TIMEOUT:
        return "a timeout is shorter than time.period";
    case CONTROLLER_CONFIG_ERR_SETPOINT_NAN:
        return "the setpoint is not a number";
    case CONTROLLER_CONFIG_ERR_SETPOINT_OUT:
        return "the setpoint is outside setpoint.min .. setpoint.max";
    case CONTROLLER_CONFIG_ERR_SETPOINT_H1:
        return "the setpoint needs a steady tank-1 level above setpoint.h1_max";
    case CONTROLLER_CONFIG_ERR_SETPOINT_FLOW:
        return "the setpoint needs a steady pump flow above pump.q_max";
    case CONTROLLER_CONFIG_ERR_TT:
        return "pid.tt is shorter than time.period";
    case CONTROLLER_CONFIG_ERR_HH_WINDOW:
        return "supervisor.hh_window is shorter than supervisor.hh_trip";
    case CONTROLLER_CONFIG_ERR_RATE_WINDOW:
        return "a plausibility.rate_window* is not 1 .. 511 periods (rate_window2/3: or 0)";
    case CONTROLLER_CONFIG_ERR_REAL_BUS:
        return "lockstep/scaled time on a CAN interface that is not virtual";
    case CONTROLLER_CONFIG_ERR_CIA401:
        return "a [cia401] value the CANopen master refuses";
    case CONTROLLER_CONFIG_ERR_VENDOR:
        return "a [vendor] mapping refused";
    case CONTROLLER_CONFIG_ERR_PUMP_CURVE:
        return "pump.dead_band, curve_cmd, curve_flow: not a monotonic pump curve";
    }
    return "unknown controller_config status";
}

controller_config_status_t controller_setpoint_check(const controller_config_t *cfg, double h2_cm,
                                                     tank_error_t *err)
{
    if (!isfinite(h2_cm)) {
        tank_error_set(err, "setpoint is not a number; allowed: %.4g .. %.4g cm", cfg->setpoint.min_cm,
                       cfg->setpoint.max_cm);
        return CONTROLLER_CONFIG_ERR_SETPOINT_NAN;
    }
    if (h2_cm < cfg->setpoint.min_cm || h2_cm > cfg->setpoint.max_cm) {
        tank_error_set(err,
                       "setpoint %.4g cm is outside the limits setpoint.min .. setpoint.max; allowed: "
                       "%.4g .. %.4g cm",
                       h2_cm, cfg->setpoint.min_cm, cfg->setpoint.max_cm);
        return CONTROLLER_CONFIG_ERR_SETPOINT_OUT;
    }
    const double h1 = controller_config_steady_h1_cm(&cfg->rig, h2_cm);
    if (h1 > cfg->setpoint.h1_max_cm) {
        const double factor = controller_config_steady_h1_cm(&cfg->rig, 1.0);
        tank_error_set(err,
                       "setpoint %.4g cm needs a steady tank-1 level H1 = H2 (1 + (a2/a3)^2) = %.4g cm above "
                       "setpoint.h1_max = %.4g cm; allowed: H2 <= %.4g cm",
                       h2_cm, h1, cfg->setpoint.h1_max_cm, cfg->setpoint.h1_max_cm / factor);
        return CONTROLLER_CONFIG_ERR_SETPOINT_H1;
    }
    const double q = controller_config_steady_flow_cm3s(&cfg->rig, h2_cm);
    if (q > cfg->pump.q_max_cm3s) {
        tank_error_set(
            err,
            "setpoint %.4g cm needs a steady pump flow a1 sqrt(H1) + a2 sqrt(H2) = %.4g cm^3/s above "
            "pump.q_max = %.4g cm^3/s; allowed: H2 <= %.4g cm",
            h2_cm, q, cfg->pump.q_max_cm3s, highest_h2_for_flow(cfg));
        return CONTROLLER_CONFIG_ERR_SETPOINT_FLOW;
    }
    tank_error_clear(err);
    return CONTROLLER_CONFIG_OK;
}

controller_config_status_t controller_config_check(const controller_config_t *cfg, tank_error_t *err)
{
    const double period = cfg->time.period_s;
    const double hh_release = cfg->supervisor.high_high_cm - cfg->supervisor.hh_hysteresis_cm;
    if (!(cfg->setpoint.min_cm < cfg->setpoint.max_cm)) {
        tank_error_set(err, "setpoint.min = %.4g cm must be below setpoint.max = %.4g cm",
                       cfg->setpoint.min_cm, cfg->setpoint.max_cm);
        return CONTROLLER_CONFIG_ERR_LIMITS;
    }
    if (!(cfg->setpoint.h1_max_cm < hh_release)) {
        tank_error_set(
            err,
            "setpoint.h1_max = %.4g cm must be below supervisor.high_high - supervisor.hh_hysteresis = "
            "%.4g cm, or a reachable setpoint would run into the high-high interlock",
            cfg->setpoint.h1_max_cm, hh_release);
        return CONTROLLER_CONFIG_ERR_H1_MAX;
    }
    pump_curve_t curve;
    if (controller_config_pump_curve(cfg, &curve, err) != PUMP_CURVE_OK) {
        return CONTROLLER_CONFIG_ERR_PUMP_CURVE;
    }
    const struct {
        const char *name;
        double value;
    } timeouts[] = {
        {"supervisor.level_timeout", cfg->supervisor.level_timeout_s},
        {"supervisor.switch_timeout", cfg->supervisor.switch_timeout_s},
        {"supervisor.heartbeat_timeout", cfg->supervisor.heartbeat_timeout_s},
        {"pump.fb_timeout", cfg->pump.fb_timeout_s},
    };
    for (size_t i = 0; i < sizeof timeouts / sizeof timeouts[0]; i++) {
        if (timeouts[i].value < period) {
            tank_error_set(err,
                           "%s = %.4g s is shorter than time.period = %.4g s; allowed: "
                           ">= one period",
                           timeouts[i].name, timeouts[i].value, period);
            return CONTROLLER_CONFIG_ERR_TIMEOUT;
        }
    }
    /* One period between two period starts is nominal; a bound below two would trip on any jitter. */
    if (!cfg->time.stall_timeout_auto && cfg->time.stall_timeout_s < 2.0 * period) {
        tank_error_set(
            err,
            "time.stall_timeout = %.4g s is shorter than 2 * time.period = %.4g s; allowed: auto or "
            ">= two periods",
            cfg->time.stall_timeout_s, 2.0 * period);
        return CONTROLLER_CONFIG_ERR_TIMEOUT;
    }
    /* The PID's back-calculation cannot track faster than it samples (pid_init refuses it too). */
    if (!cfg->pid.tt_auto && cfg->pid.tt_s < period) {
        tank_error_set(err,
                       "pid.tt = %.4g s is shorter than time.period = %.4g s; allowed: auto or >= one period",
                       cfg->pid.tt_s, period);
        return CONTROLLER_CONFIG_ERR_TT;
    }
    if (cfg->supervisor.hh_window_s < cfg->supervisor.hh_trip_s) {
        tank_error_set(
            err,
            "supervisor.hh_window = %.4g s is shorter than supervisor.hh_trip = %.4g s; allowed: >= hh_trip",
            cfg->supervisor.hh_window_s, cfg->supervisor.hh_trip_s);
        return CONTROLLER_CONFIG_ERR_HH_WINDOW;
    }
    const struct {
        const char *key;
        double s;
        bool may_be_off;
    } windows[] = {{"rate_window", cfg->plausibility.rate_window_s, false},
                   {"rate_window2", cfg->plausibility.rate_window2_s, true},
                   {"rate_window3", cfg->plausibility.rate_window3_s, true}};
    for (size_t i = 0; i < sizeof windows / sizeof windows[0]; i++) {
        const double w = windows[i].s;
        const bool off = windows[i].may_be_off && !(w > 0.0);
        if (!off && (w < period || w > 511.0 * period)) {
            tank_error_set(err,
                           "plausibility.%s = %.4g s is not within 1 .. 511 periods of time.period = %.4g s; "
                           "allowed: %s%.4g .. %.4g s",
                           windows[i].key, w, period, windows[i].may_be_off ? "0 or " : "", period,
                           511.0 * period);
            return CONTROLLER_CONFIG_ERR_RATE_WINDOW;
        }
    }
    if (cfg->rig.profile == CONTROLLER_PROFILE_CIA401) {
        canopen_master_config_t master;
        controller_config_cia401(cfg, &master);
        if (canopen_master_check_config(&master, err) != CANOPEN_MASTER_OK) {
            return CONTROLLER_CONFIG_ERR_CIA401;
        }
    }
    if (cfg->rig.profile == CONTROLLER_PROFILE_VENDOR) {
        vendor_map_t map;
        if (controller_config_vendor(cfg, &map, err) != VENDOR_MAP_OK) {
            return CONTROLLER_CONFIG_ERR_VENDOR;
        }
        /* A watchdog shorter than two of the cycles it watches trips on one late frame. */
        const struct {
            const char *key;
            double timeout_s;
            vendor_map_signal_t sig;
        } watched[] = {{"supervisor.level_timeout", cfg->supervisor.level_timeout_s, VENDOR_MAP_H1},
                       {"supervisor.level_timeout", cfg->supervisor.level_timeout_s, VENDOR_MAP_H2},
                       {"pump.fb_timeout", cfg->pump.fb_timeout_s, VENDOR_MAP_FLOW_FB}};
        for (size_t i = 0; i < sizeof watched / sizeof watched[0]; i++) {
            const double cycle_s = (double)map.sig[watched[i].sig].cycle_ms * 1e-3;
            if (watched[i].timeout_s < 2.0 * cycle_s) {
                tank_error_set(
                    err,
                    "%s = %.4g s is shorter than two cycles of vendor.%s (cycle_ms = %u); allowed: "
                    ">= %.4g s",
                    watched[i].key, watched[i].timeout_s, vendor_map_key(watched[i].sig),
                    (unsigned)map.sig[watched[i].sig].cycle_ms, 2.0 * cycle_s);
                return CONTROLLER_CONFIG_ERR_VENDOR;
            }
        }
    }
    tank_error_t why;
    const controller_config_status_t st = controller_setpoint_check(cfg, cfg->setpoint.h2_cm, &why);
    if (st != CONTROLLER_CONFIG_OK) {
        tank_error_set(err, "setpoint.h2: %s", why.message);
        return st;
    }
    tank_error_clear(err);
    return CONTROLLER_CONFIG_OK;
}

controller_config_status_t controller_config_check_bus(const controller_config_t *cfg, bool virtual_bus,
                                                       tank_error_t *err)
{
    if (!virtual_bus && cfg->time.mode != CONTROLLER_TIME_REALTIME &&
        !cfg->time.allow_simulated_on_real_bus) {
        tank_error_set(err,
                       "time.mode = %s on can.iface = %s, which is not a virtual CAN interface (vcan/vxcan): "
                       "the watchdogs would run in simulated time next to a real tank; use realtime, or set "
                       "time.allow_simulated_on_real_bus = true",
                       time_modes[cfg->time.mode], cfg->can.iface);
        return CONTROLLER_CONFIG_ERR_REAL_BUS;
    }
    tank_error_clear(err);
    return CONTROLLER_CONFIG_OK;
}

bool controller_config_remote_allowed(int setting, bool virtual_bus)
{
    return setting == CONTROLLER_REMOTE_ON || (setting == CONTROLLER_REMOTE_AUTO && virtual_bus);
}

const char *controller_config_remote_name(int setting)
{
    return setting >= CONTROLLER_REMOTE_AUTO && setting <= CONTROLLER_REMOTE_OFF ? remote_modes[setting]
                                                                                 : "?";
}

void controller_config_cia401(const controller_config_t *cfg, canopen_master_config_t *out)
{
    const controller_cia401_config_t *c = &cfg->cia401;
    *out = (canopen_master_config_t){
        .node_id = (uint8_t)c->node_id,
        .master_node_id = (uint8_t)RIG_NODE_CONTROLLER,
        .heartbeat_ms = (uint16_t)c->heartbeat_ms,
        .consumer_ms = (uint16_t)c->consumer_ms,
        .master_heartbeat_us = CONTROLLER_HEARTBEAT_US,
        .heartbeat_timeout_us = (uint64_t)llround(cfg->supervisor.heartbeat_timeout_s * 1e6),
        .sdo_timeout_us = (uint64_t)llround(c->sdo_timeout_s * 1e6),
        .boot_wait_us = (uint64_t)llround(c->boot_wait_s * 1e6),
        .retry_us = (uint64_t)llround(c->retry_s * 1e6),
        .ai_raw_4ma = c->ai_raw_4ma,
        .ai_raw_20ma = c->ai_raw_20ma,
        .ao_raw_zero = c->ao_raw_zero,
        .ao_raw_full = c->ao_raw_full,
        .ao_flow_full_cm3s = c->ao_flow_full_cm3s,
        .pump_lag_s = cfg->pump.lag_s,
        .period_s = cfg->time.period_s,
    };
    for (int i = 0; i < 2; i++) {
        out->level[i] =
            (canopen_two_point_t){c->level_ma1[i], c->level_cm1[i], c->level_ma2[i], c->level_cm2[i]};
    }
}

vendor_map_status_t controller_config_vendor(const controller_config_t *cfg, vendor_map_t *out,
                                             tank_error_t *err)
{
    const char *text[VENDOR_MAP_COUNT];
    for (size_t i = 0; i < VENDOR_MAP_COUNT; i++) {
        text[i] = cfg->vendor.text[i];
    }
    return vendor_map_parse(text, cfg->vendor.ok, out, err);
}

double controller_config_level_cm(const controller_config_t *cfg, int tank, double reading_cm)
{
    if (tank != 1 && tank != 2) {
        return reading_cm;
    }
    const controller_level_cal_t *cal = tank == 1 ? &cfg->level1 : &cfg->level2;
    /* x - 0 and x / 1 are x bit for bit: an uncalibrated controller sees the readings unchanged. */
    return (reading_cm - cal->offset_cm) / cal->gain;
}
