#include "plant_config.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "cia401_scaling.h"
#include "tank_channels.h"

static const char *const plant_config_model_names[] = {"nonlinear", "linear", NULL};
static const char *const plant_config_integrator_names[] = {"bdf", "adams", NULL};
/* In the order of level_sensor_fault_t and pump_node_fault_t (the index is the code). */
static const char *const plant_config_sensor_fault_names[] = {
    "none",  "stuck", "dropout", "spike", "drift",      "bad_crc", "wrong_counter", "fail_low", "fail_high",
    "noise", "delay", "offset",  "gain",  "wire_break", NULL};
static const char *const plant_config_pump_fault_names[] = {"none",    "stuck",    "dead",
                                                            "runaway", "reversed", NULL};
/* In level_switch_fault_t order. */
static const char *const plant_config_switch_fault_names[] = {"none", "stuck_healthy", "spurious_trip",
                                                              "wire_break", NULL};
static const char *const plant_config_switch_node_names[] = {"none", "dead", NULL};
/* PLANT_NODE_* order after "none" */
static const char *const plant_config_foreign_info_names[] = {"none",   "pump",   "level1",
                                                              "level2", "switch", NULL};
static const char *const plant_config_time_names[] = {"realtime", "scaled", "lockstep", NULL};
static const char *const plant_config_start_names[] = {"immediate", "first_sync", NULL};
/* plant_profile_t order */
static const char *const plant_config_profile_names[] = {"native", "cia401", "vendor", NULL};
static const char *const plant_config_kind_names[] = {"builtin", "fmu", NULL};

#define PC_DOUBLE(sec, k, member, lo, hi, u, def, rt, text)                                                  \
    {                                                                                                        \
        .section = sec, .key = k, .type = TANK_CONFIG_DOUBLE, .min = lo, .max = hi, .unit = u,               \
        .default_text = def, .runtime = rt, .help = text, TANK_CONFIG_FIELD(plant_config_t, member)          \
    }
#define PC_ENUM(sec, k, member, list, def, rt, text)                                                         \
    {                                                                                                        \
        .section = sec, .key = k, .type = TANK_CONFIG_ENUM, .names = list, .unit = "", .default_text = def,  \
        .runtime = rt, .help = text, TANK_CONFIG_FIELD(plant_config_t, member)                               \
    }
#define PC_BOOL(sec, k, member, def, text)                                                                   \
    {                                                                                                        \
        .section = sec, .key = k, .type = TANK_CONFIG_BOOL, .unit = "", .default_text = def, .help = text,   \
        TANK_CONFIG_FIELD(plant_config_t, member)                                                            \
    }

#define PC_STRING(sec, k, member, def, text)                                                                 \
    {                                                                                                        \
        .section = sec, .key = k, .type = TANK_CONFIG_STRING, .unit = "", .default_text = def, .help = text, \
        TANK_CONFIG_FIELD(plant_config_t, member)                                                            \
    }

/* Help of the [vendor] keys (VENDOR_MAP_CONFIG_KEYS): the controller's keys, read again here. */
#define PC_VENDOR_HELP(key, role)                                                                            \
    "rig.profile = vendor: the place of " key " in the vendor's frame, the same text as the controller's "   \
    "vendor." key " (`scripts/hil vendor-map` writes one section for both); empty: not mapped"
#define PC_VENDOR_OK_HELP(key)                                                                               \
    "raw value of vendor." key " that means healthy (sent while no fault is announced)"

/* One sensor's keys; the two sensors differ only in the section and the member. */
#define PC_SENSOR(sec, m)                                                                                    \
    PC_DOUBLE(sec, "rate", m.rate_hz, 0.01, 1000.0, "Hz", "100", false,                                      \
              "sample rate; at most the plant sample rate 1/time.period"),                                   \
        PC_DOUBLE(sec, "noise_std", m.noise_std_cm, 0.0, 10.0, "cm", "0.02", false,                          \
                  "standard deviation of the Gaussian measurement noise (seeded by run.seed)"),              \
        PC_DOUBLE(sec, "quant", m.quant_cm, 0.0, 10.0, "cm", "0.01", false,                                  \
                  "quantisation step of the reading (0: only the frame's 0.001 cm)"),                        \
        PC_DOUBLE(sec, "offset", m.offset_cm, -50.0, 50.0, "cm", "0", false,                                 \
                  "offset error added to the reading"),                                                      \
        PC_DOUBLE(sec, "gain", m.gain, 0.1, 10.0, "", "1", false,                                            \
                  "gain error factor: reading = gain * level + offset"),                                     \
        PC_DOUBLE(sec, "delay", m.delay_s, 0.0, 60.0, "s", "0", false,                                       \
                  "transport delay (at most 8190 sample periods)"),                                          \
        PC_DOUBLE(sec, "range_min", m.range_min_cm, 0.0, 50.0, "cm", "0", false,                             \
                  "lower end of the measuring span; below it the reading is clamped and UnderRange set"),    \
        PC_DOUBLE(sec, "range_max", m.range_max_cm, 0.0, 50.0, "cm", "50", false,                            \
                  "upper end of the measuring span; above it the reading is clamped and OverRange set"),     \
        PC_DOUBLE(sec, "spike_probability", m.spike_probability, 0.0, 1.0, "", "0.05", false,                \
                  "per-sample probability of a spike while fault = spike (the first sample always spikes)"), \
        PC_ENUM(sec, "fault", m.fault, plant_config_sensor_fault_names, "none", true,                        \
                "injected fault (docs/plant.md)"),                                                           \
        PC_DOUBLE(sec, "fault_magnitude", m.fault_magnitude, -50.0, 50.0, "cm, cm/s, s or factor", "1",      \
                  true,                                                                                      \
                  "spike height, noise standard deviation or offset (cm), drift rate (cm/s), extra delay "   \
                  "(s), gain factor"),                                                                       \
        PC_BOOL(                                                                                             \
            sec, "fault_reported", m.fault_reported, "true",                                                 \
            "true: the sensor's self-diagnosis announces an injected fault (SensorFault, heartbeat fault "   \
            "flag, EMCY); false: the fault is silent and the controller must detect it")

static const tank_config_key_t plant_config_keys[] = {
    PC_ENUM(
        "model", "type", model.type, plant_config_model_names, "nonlinear", false,
        "nonlinear: eq. (6)/(7) corrected + actuator eq. (25); linear: the paper's eq. (26) + (19) + (25)"),
    PC_ENUM("model", "integrator", model.integrator, plant_config_integrator_names, "adams", false,
            "CVODE method: bdf (Newton, dense, analytic Jacobian) or adams (fixed-point)"),
    PC_DOUBLE("model", "area1", model.area1_cm2, 1.0, 10000.0, "cm^2", "32", false,
              "cross section A1 of tank 1"),
    PC_DOUBLE("model", "area2", model.area2_cm2, 1.0, 10000.0, "cm^2", "32", false,
              "cross section A2 of tank 2"),
    PC_DOUBLE("model", "a1", model.a1, 0.0, 1000.0, "cm^(5/2)/s", "14.3", true,
              "outlet coefficient of tank 1"),
    PC_DOUBLE("model", "a2", model.a2, 0.0, 1000.0, "cm^(5/2)/s", "14.3", true,
              "outlet coefficient of tank 2"),
    PC_DOUBLE("model", "a3", model.a3, 0.0, 1000.0, "cm^(5/2)/s", "20", true,
              "coefficient of the connection tank 1 -> tank 2"),
    PC_DOUBLE("model", "tc", model.tc_s, 0.001, 100.0, "s", "1", false,
              "pump drive time constant Tc, eq. (25)"),
    PC_DOUBLE("model", "qmax", model.qmax_cm3s, 1.0, 300.0, "cm^3/s", "300", false,
              "pump flow limit (the PUMP_FB range ends at 300)"),
    PC_DOUBLE("model", "rim1", model.rim1_cm, 1.0, 50.0, "cm", "30", false,
              "height of tank 1 (it spills above)"),
    PC_DOUBLE("model", "rim2", model.rim2_cm, 1.0, 50.0, "cm", "30", false,
              "height of tank 2 (it spills above)"),
    PC_DOUBLE("model", "h_eps", model.h_eps_cm, 1e-9, 0.1, "cm", "0.001", false,
              "regularisation head of the square roots near 0"),
    PC_DOUBLE("model", "h1_init", model.h1_init_cm, 0.0, 50.0, "cm", "0", false,
              "initial level of tank 1 (at most model.rim1)"),
    PC_DOUBLE("model", "h2_init", model.h2_init_cm, 0.0, 50.0, "cm", "0", false,
              "initial level of tank 2 (at most model.rim2)"),
    PC_DOUBLE("model", "qp_init", model.qp_init_cm3s, 0.0, 300.0, "cm^3/s", "0", false,
              "initial pump flow (state of eq. (25); at most model.qmax)"),
    PC_DOUBLE("model", "rtol", model.rtol, 1e-12, 1e-2, "", "1e-8", false, "CVODE relative tolerance"),
    PC_DOUBLE("model", "atol", model.atol_cm, 1e-14, 1.0, "cm", "1e-10", false,
              "CVODE absolute tolerance on levels"),
    {.section = "model",
     .key = "max_steps",
     .type = TANK_CONFIG_INT,
     .min = 1.0,
     .max = 10000000.0,
     .unit = "",
     .default_text = "100000",
     .help = "CVODE steps allowed in one sample period (more: the run stops with a solver failure)",
     TANK_CONFIG_FIELD(plant_config_t, model.max_steps)},
    PC_ENUM(
        "model", "kind", model.kind, plant_config_kind_names, "builtin", false,
        "builtin: the emulator's own model (model.type); fmu: an FMI 2.0/3.0 co-simulation FMU (model.fmu, "
        "docs/fmi.md)"),
    PC_STRING("model", "fmu", model.fmu, "",
              "path of the FMU when model.kind = fmu (unpacked into a temporary directory at start-up; "
              "binaries/linux64 or binaries/x86_64-linux)"),
    PC_STRING("model", "fmu_qc", model.fmu_qc, "q_cmd",
              "FMU input (Real/Float64) that receives the pump flow command, cm^3/s (required)"),
    PC_STRING("model", "fmu_qd1", model.fmu_qd1, "qd1",
              "FMU input that receives disturbance.qd1, cm^3/s (empty: none; disturbance.qd1 must stay 0)"),
    PC_STRING("model", "fmu_qd2", model.fmu_qd2, "qd2",
              "FMU input that receives disturbance.qd2, cm^3/s (empty: none; disturbance.qd2 must stay 0)"),
    PC_STRING("model", "fmu_h1", model.fmu_h1, "H1",
              "FMU output (Real/Float64) the LEVEL1 sensor measures, cm"),
    PC_STRING("model", "fmu_h2", model.fmu_h2, "H2", "FMU output the LEVEL2 sensor measures, cm"),
    PC_STRING("model", "fmu_qp", model.fmu_qp, "Qp",
              "FMU output of the pump flow delivered, cm^3/s, for PUMP_FB (empty: the command is reported)"),
    PC_STRING("model", "fmu_h1_init", model.fmu_h1_init, "H1_start",
              "FMU variable set to model.h1_init before initialisation (empty: the FMU's own start value)"),
    PC_STRING("model", "fmu_h2_init", model.fmu_h2_init, "H2_start",
              "FMU variable set to model.h2_init before initialisation (empty: none)"),
    PC_STRING("model", "fmu_qp_init", model.fmu_qp_init, "Qp_start",
              "FMU variable set to model.qp_init before initialisation (empty: none)"),
    PC_STRING("model", "fmu_start", model.fmu_start, "",
              "more FMU start values, set before initialisation: comma-separated NAME=VALUE (e.g. "
              "'A1=30,a2=12'; parameters of the FMU, not checked against the builtin model's keys)"),

    PC_DOUBLE("linear", "h1op", linear.h1op_cm, 0.0, 50.0, "cm", "13.6", false,
              "operating point H1 of the linear model"),
    PC_DOUBLE("linear", "h2op", linear.h2op_cm, 0.0, 50.0, "cm", "9", false, "operating point H2"),
    PC_DOUBLE("linear", "qop", linear.qop_cm3s, 0.0, 300.0, "cm^3/s", "95.64", false,
              "operating point pump flow"),
    PC_DOUBLE("linear", "num", linear.num, 1e-9, 1e3, "cm/(cm^3/s)", "0.045", false, "numerator of eq. (26)"),
    PC_DOUBLE("linear", "den2", linear.den2_s2, 1e-9, 1e6, "s^2", "46.159", false,
              "s^2 coefficient of eq. (26)"),
    PC_DOUBLE("linear", "den1", linear.den1_s, 1e-9, 1e6, "s", "13.645", false, "s coefficient of eq. (26)"),
    PC_DOUBLE("linear", "den0", linear.den0, 1e-9, 1e6, "", "0.65295", false, "constant of eq. (26)"),
    PC_DOUBLE("linear", "tau1", linear.tau1_s, 1e-6, 1e6, "s", "7.445", false, "tau1 of eq. (19)"),
    PC_DOUBLE("linear", "k1", linear.k1, 0.0, 1e3, "cm/(cm^3/s)", "0.23267", false, "K1 of eq. (19)"),
    PC_DOUBLE("linear", "k12", linear.k12, 0.0, 1e3, "", "0.6453", false, "K12 of eq. (19)"),
    PC_DOUBLE("linear", "k2", linear.k2, 0.0, 1e3, "cm/(cm^3/s)", "0.1939", false,
              "K2 of eq. (20): gain of the disturbance qd2 into tank 2"),

    PC_DOUBLE("pump", "watchdog", pump.watchdog_s, 0.001, 60.0, "s", "0.5", false,
              "drive watchdog: flow command 0 when no valid PUMP_CMD arrived for this long"),
    PC_DOUBLE(
        "pump", "coast_down", pump.coast_down_s, 0.001, 100.0, "s", "0.2", false,
        "time constant of the flow after the high-high switch cut the drive's enable (safe torque off: the "
        "motor coasts, no speed ramp); model.tc when that is shorter"),
    PC_ENUM("pump", "fault", pump.fault, plant_config_pump_fault_names, "none", true,
            "injected fault: stuck holds the flow, dead gives 0 flow while reporting running, runaway "
            "delivers pump.fault_magnitude above the command, reversed pumps the command out of tank 1"),
    PC_DOUBLE("pump", "gain", pump.gain, 0.1, 10.0, "", "1", false,
              "flow the drive delivers per unit commanded (an off-nominal drive; the flow meter shows it)"),
    PC_DOUBLE("pump", "dead_band", pump.dead_band_cm3s, 0.0, 300.0, "cm^3/s", "0", false,
              "commands below this give no flow (the drive does not start; docs/plant.md); at and above it "
              "the drive delivers pump.gain times the pump curve"),
    {.section = "pump",
     .key = "curve_cmd",
     .type = TANK_CONFIG_DOUBLE_LIST,
     .min = 0.0,
     .max = 300.0,
     .unit = "cm^3/s",
     .default_text = "0, 300",
     .help = "pump curve, commanded flows of its points (2 .. 8, strictly increasing); delivered flow = "
             "linear interpolation of pump.curve_flow, end values held beyond the ends; the default is the "
             "ideal drive",
     TANK_CONFIG_FIELD(plant_config_t, pump.curve_cmd_cm3s)},
    {.section = "pump",
     .key = "curve_flow",
     .type = TANK_CONFIG_DOUBLE_LIST,
     .min = 0.0,
     .max = 300.0,
     .unit = "cm^3/s",
     .default_text = "0, 300",
     .help = "pump curve, flow delivered at each pump.curve_cmd point (as many points, non-decreasing)",
     TANK_CONFIG_FIELD(plant_config_t, pump.curve_flow_cm3s)},
    PC_DOUBLE("pump", "fault_magnitude", pump.fault_magnitude_cm3s, 0.0, 300.0, "cm^3/s", "50", true,
              "runaway: flow delivered above the command (limited to model.qmax)"),
    PC_BOOL("pump", "fault_reported", pump.fault_reported, "false",
            "true: the drive announces an injected fault (State FAULT, heartbeat fault flag, EMCY); false "
            "(stuck and "
            "dead as docs/contracts.md defines them): it goes on reporting as if it had no fault"),

    PC_SENSOR("level1", level1),
    PC_SENSOR("level2", level2),

    PC_DOUBLE(
        "switch", "trip1", level_switch.trip1_cm, 0.1, 50.0, "cm", "29.3", false,
        "switch point of the independent high-high switch of tank 1 (true level; docs/level_switch.md)"),
    PC_DOUBLE("switch", "trip2", level_switch.trip2_cm, 0.1, 50.0, "cm", "29.3", false,
              "switch point of the high-high switch of tank 2"),
    PC_DOUBLE("switch", "hysteresis", level_switch.hysteresis_cm, 0.0, 10.0, "cm", "0.5", false,
              "a tripped switch releases below its switch point minus this (below both switch points)"),
    PC_DOUBLE("switch", "debounce", level_switch.debounce_s, 0.0, 10.0, "s", "0.02", false,
              "the level must stay at/above the point (below the release point) this long to trip (release)"),
    PC_ENUM("switch", "fault1", level_switch.fault1, plant_config_switch_fault_names, "none", true,
            "injected fault of switch 1: stuck_healthy never trips, spurious_trip trips whatever the level, "
            "wire_break reports FAULT and opens the drive's enable"),
    PC_ENUM("switch", "fault2", level_switch.fault2, plant_config_switch_fault_names, "none", true,
            "injected fault of switch 2 (as switch.fault1)"),
    PC_ENUM("switch", "node_fault", level_switch.node_fault, plant_config_switch_node_names, "none", true,
            "dead: the SWITCH node sends nothing on CAN (no LEVEL_SWITCH, no heartbeat); the hard-wired trip "
            "to the drive still works"),

    PC_DOUBLE(
        "nodes", "heartbeat", nodes.heartbeat_s, 0.001, 60.0, "s", "0.5", false,
        "heartbeat period of PUMP, LEVEL1, LEVEL2, SWITCH (the DBC's cycle; a heartbeat also goes out at "
        "once on every NMT state change)"),
    PC_DOUBLE(
        "nodes", "preop", nodes.preop_s, 0.0, 60.0, "s", "0.1", false,
        "time the nodes stay PRE_OPERATIONAL after boot (sensors say NotReady, the drive ignores commands)"),
    PC_ENUM(
        "nodes", "foreign_info", nodes.foreign_info, plant_config_foreign_info_names, "none", false,
        "for tests of the version handshake only: this node's NODE_INFO announces protocol major + 1 and "
        "another layout hash, as a node built from another DBC would (the controller keeps it out of RUN, "
        "hil commission names it)"),

    PC_ENUM(
        "rig", "profile", rig.profile, plant_config_profile_names, "native", false,
        "how the rig appears on the bus: native = our nodes (DBC frames, E2E); cia401 = one CANopen CiA "
        "401 I/O module with the levels as 4-20 mA inputs and the pump reference as output ([cia401], "
        "docs/real-rig.md); vendor = a vendor's drive and transmitters with frames of their own by its DBC "
        "([vendor], the controller's keys; our LEVEL_SWITCH node stays)"),
    {.section = "cia401",
     .key = "node_id",
     .type = TANK_CONFIG_INT,
     .min = 1.0,
     .max = 127.0,
     .unit = "",
     .default_text = "32",
     .help = "CANopen node id of the emulated module (the controller's cia401.node_id)",
     TANK_CONFIG_FIELD(plant_config_t, cia401.node_id)},
    PC_DOUBLE("cia401", "ai_raw_4ma", cia401.ai_raw_4ma, -32768.0, 32767.0, "", "4000", false,
              "raw analogue input value (0x6401) the module gives at 4 mA (default: 1 count = 1 uA)"),
    PC_DOUBLE("cia401", "ai_raw_20ma", cia401.ai_raw_20ma, -32768.0, 32767.0, "", "20000", false,
              "raw analogue input value at 20 mA (not ai_raw_4ma)"),
    PC_DOUBLE("cia401", "ao_raw_zero", cia401.ao_raw_zero, -32768.0, 32767.0, "", "0", false,
              "raw analogue output value (0x6411) at which the drive delivers 0 cm^3/s"),
    PC_DOUBLE("cia401", "ao_raw_full", cia401.ao_raw_full, -32768.0, 32767.0, "", "30000", false,
              "raw analogue output value at which it delivers ao_flow_full (not ao_raw_zero)"),
    PC_DOUBLE("cia401", "ao_flow_full", cia401.ao_flow_full_cm3s, 0.01, 10000.0, "cm^3/s", "300", false,
              "flow reference at ao_raw_full (the drive's own gain and limit still apply)"),

    VENDOR_MAP_CONFIG_KEYS(plant_config_t, PC_VENDOR_HELP, PC_VENDOR_OK_HELP),

    PC_DOUBLE("disturbance", "qd1", disturbance.qd1_cm3s, -300.0, 300.0, "cm^3/s", "0", true,
              "disturbance flow into tank 1 (negative: out)"),
    PC_DOUBLE("disturbance", "qd2", disturbance.qd2_cm3s, -300.0, 300.0, "cm^3/s", "0", true,
              "disturbance flow into tank 2 (negative: out)"),
    PC_DOUBLE("leak", "a1", leak.a1, 0.0, 1000.0, "cm^(5/2)/s", "0", true,
              "leak of tank 1: a hole at its bottom, outflow leak.a1 * sqrt(H1) to the reservoir (the "
              "orifice law of the outlets; 0: none)"),
    PC_DOUBLE("leak", "a2", leak.a2, 0.0, 1000.0, "cm^(5/2)/s", "0", true,
              "leak of tank 2: outflow leak.a2 * sqrt(H2) to the reservoir"),
    PC_DOUBLE("bus", "loss", bus.loss, 0.0, 1.0, "", "0", true,
              "probability that a frame the plant sends is lost on the wire (each frame drawn on its own, "
              "seeded by run.seed; the sender's E2E counter still advances)"),

    PC_ENUM("time", "mode", time.mode, plant_config_time_names, "realtime", false,
            "realtime: paced by the clock; scaled: time.scale times faster; lockstep: one period per SYNC"),
    PC_ENUM(
        "time", "start", time.start, plant_config_start_names, "immediate", false,
        "realtime/scaled: when plant time starts. immediate: at start-up, as a rig that is already running "
        "(the initial state drifts while the controller starts); first_sync: instant 0 (boot-up, first "
        "samples) goes out at start-up, then the rig holds that state until the controller's first SYNC, "
        "so a run starts from the scenario's initial state as a lockstep run does (hil run uses it)"),
    PC_DOUBLE("time", "period", time.period_s, 0.0005, 1.0, "s", "0.01", false, "plant sample period"),
    PC_DOUBLE("time", "scale", time.scale, 0.01, 1000.0, "", "10", false,
              "speed-up factor of the scaled mode"),
    PC_DOUBLE("time", "duration", time.duration_s, 0.0, 1e7, "s", "0", false,
              "plant time after which the process exits (0: run until a signal)"),

    {.section = "run",
     .key = "seed",
     .type = TANK_CONFIG_INT,
     .min = 0.0,
     .max = 9007199254740991.0,
     .unit = "",
     .default_text = "1",
     .help = "seed of the sensors' noise and spike generators (same seed: same run)",
     TANK_CONFIG_FIELD(plant_config_t, run.seed)},
    {.section = "run",
     .key = "die",
     .type = TANK_CONFIG_BOOL,
     .unit = "",
     .default_text = "false",
     .runtime = true,
     .help = "events file: 'true' kills the plant at that instant as SIGKILL would (no further frame, the "
             "pump is not switched off, exit status 137), in the plant's own time",
     TANK_CONFIG_FIELD(plant_config_t, run.die)},

    {.section = "lcm",
     .key = "url",
     .type = TANK_CONFIG_STRING,
     .unit = "",
     .default_text = "udpm://239.255.76.67:7667?ttl=0",
     .help = "LCM provider URL (" TANK_CHANNEL_PLANT_TRUTH ", " TANK_CHANNEL_BUS_STATS ")",
     TANK_CONFIG_FIELD(plant_config_t, lcm.url)},
    PC_DOUBLE("lcm", "stats_period", lcm.stats_period_s, 0.01, 3600.0, "s", "1", false,
              "plant time between " TANK_CHANNEL_BUS_STATS " messages"),

    {.section = "can",
     .key = "iface",
     .type = TANK_CONFIG_STRING,
     .unit = "",
     .default_text = "vcan0",
     .help = "SocketCAN interface",
     TANK_CONFIG_FIELD(plant_config_t, can.iface)},
};

static const tank_config_schema_t plant_config_schema_value = {
    .program = "tank-plant",
    .intro =
        "Generated by `tank-plant --help-config` from plant_emulator/plant_config.c; do not edit. Every key "
        "can be set in the INI file given with `--config FILE` or with `--set SECTION.KEY=VALUE`; keys "
        "marked "
        "run-time can also change in an events file (`--events FILE`, docs/plant.md). Command-line "
        "shortcuts: "
        "`--iface` = can.iface, `--lcm-url` = lcm.url, `--time` = time.mode, `--scale` = time.scale, "
        "`--period` = time.period, `--duration` = time.duration, `--model` = model.type, `--seed` = "
        "run.seed, "
        "`--h1` = model.h1_init, `--h2` = model.h2_init.",
    .keys = plant_config_keys,
    .n_keys = sizeof(plant_config_keys) / sizeof(plant_config_keys[0]),
};

const tank_config_schema_t *plant_config_schema(void)
{
    return &plant_config_schema_value;
}

tank_config_status_t plant_config_defaults(plant_config_t *cfg, tank_error_t *err)
{
    memset(cfg, 0, sizeof(*cfg));
    return tank_config_defaults(&plant_config_schema_value, cfg, err);
}

const plant_sensor_keys_t *plant_config_sensor_keys(const plant_config_t *cfg, unsigned index)
{
    return index == 0 ? &cfg->level1 : &cfg->level2;
}

static bool plant_config_check_sensor(const plant_config_t *cfg, unsigned index, tank_error_t *err)
{
    const plant_sensor_keys_t *s = plant_config_sensor_keys(cfg, index);
    const unsigned n = index + 1u;
    const double plant_rate_hz = 1.0 / cfg->time.period_s;
    if (s->rate_hz * cfg->time.period_s > 1.0 + 1e-9) {
        tank_error_set(
            err,
            "configuration: [level%u] rate = '%g': faster than the plant sample rate; allowed: 0.01 .. %g Hz "
            "(1/time.period)",
            n, s->rate_hz, plant_rate_hz);
        return false;
    }
    if (!(s->range_min_cm < s->range_max_cm)) {
        tank_error_set(
            err,
            "configuration: [level%u] range_min = '%g': not below range_max = %g; allowed: range_min < "
            "range_max",
            n, s->range_min_cm, s->range_max_cm);
        return false;
    }
    const double max_delay_s = (double)(LEVEL_SENSOR_HISTORY_LEN - 2u) * cfg->time.period_s;
    if (s->delay_s > max_delay_s) {
        tank_error_set(
            err,
            "configuration: [level%u] delay = '%g': longer than the sensor's history; allowed: 0 .. %g s "
            "(8190 * time.period)",
            n, s->delay_s, max_delay_s);
        return false;
    }
    return true;
}

static bool plant_config_check_curve(const plant_config_t *cfg, tank_error_t *err)
{
    const tank_config_list_t *c = &cfg->pump.curve_cmd_cm3s;
    const tank_config_list_t *f = &cfg->pump.curve_flow_cm3s;
    if (c->n != f->n || c->n < 2u) {
        tank_error_set(err,
                       "configuration: [pump] curve_cmd has %zu points, curve_flow %zu; allowed: the same "
                       "number of points, 2 .. %d",
                       c->n, f->n, TANK_CONFIG_LIST_MAX);
        return false;
    }
    for (size_t i = 1; i < c->n; ++i) {
        if (!(c->v[i] > c->v[i - 1])) {
            tank_error_set(err,
                           "configuration: [pump] curve_cmd point %zu = '%g': not above point %zu = %g; "
                           "allowed: strictly increasing commands",
                           i + 1u, c->v[i], i, c->v[i - 1]);
            return false;
        }
        if (!(f->v[i] >= f->v[i - 1])) {
            tank_error_set(
                err,
                "configuration: [pump] curve_flow point %zu = '%g': below point %zu = %g; allowed: "
                "non-decreasing flows (a monotonic pump curve)",
                i + 1u, f->v[i], i, f->v[i - 1]);
            return false;
        }
    }
    return true;
}

/* model.kind = fmu: the keys the FMU needs, and the builtin model's run-time faults that have no FMU
 * equivalent (refused rather than silently ignored). */
static bool plant_config_check_fmu(const plant_config_t *cfg, tank_error_t *err)
{
    const struct {
        const char *key, *value;
        const char *what;
    } required[] = {
        {"fmu", cfg->model.fmu, "path of an FMI 2.0/3.0 co-simulation .fmu"},
        {"fmu_qc", cfg->model.fmu_qc, "the name of the FMU's pump flow input"},
        {"fmu_h1", cfg->model.fmu_h1, "the name of the FMU's output for LEVEL1"},
        {"fmu_h2", cfg->model.fmu_h2, "the name of the FMU's output for LEVEL2"},
    };
    for (size_t i = 0; i < sizeof(required) / sizeof(required[0]); ++i) {
        if (required[i].value[0] == '\0') {
            tank_error_set(err, "configuration: [model] %s = '': required when model.kind = fmu; allowed: %s",
                           required[i].key, required[i].what);
            return false;
        }
    }
    const struct {
        const char *key, *connect;
        double value;
        bool connected;
    } flows[] = {
        {"[disturbance] qd1", "model.fmu_qd1", cfg->disturbance.qd1_cm3s, cfg->model.fmu_qd1[0] != '\0'},
        {"[disturbance] qd2", "model.fmu_qd2", cfg->disturbance.qd2_cm3s, cfg->model.fmu_qd2[0] != '\0'},
        {"[leak] a1", NULL, cfg->leak.a1, false},
        {"[leak] a2", NULL, cfg->leak.a2, false},
    };
    for (size_t i = 0; i < sizeof(flows) / sizeof(flows[0]); ++i) {
        if (!flows[i].connected && fabs(flows[i].value) > 0.0) {
            if (flows[i].connect != NULL) {
                tank_error_set(
                    err,
                    "configuration: %s = '%g': the FMU has no input for it (%s is empty); allowed: 0, "
                    "or name the FMU's input in %s",
                    flows[i].key, flows[i].value, flows[i].connect, flows[i].connect);
            } else {
                tank_error_set(err,
                               "configuration: %s = '%g': a leak acts on the builtin model's outlets only; "
                               "allowed with model.kind = fmu: 0",
                               flows[i].key, flows[i].value);
            }
            return false;
        }
    }
    return true;
}

tank_config_status_t plant_config_check(const plant_config_t *cfg, tank_error_t *err)
{
    tank_error_clear(err);
    if (cfg->rig.profile == PLANT_PROFILE_VENDOR) {
        vendor_map_t map;
        tank_error_t why;
        if (plant_config_vendor(cfg, &map, &why) != VENDOR_MAP_OK) {
            tank_error_set(err, "configuration: %s", why.message);
            return TANK_CONFIG_ERR_CONFLICT;
        }
    }
    if (cfg->rig.profile == PLANT_PROFILE_CIA401) {
        tank_error_t why;
        if (cia401_scaling_check(cfg->cia401.ai_raw_4ma, cfg->cia401.ai_raw_20ma, cfg->cia401.ao_raw_zero,
                                 cfg->cia401.ao_raw_full, &why) != CIA401_SCALING_OK) {
            tank_error_set(err, "configuration: %s", why.message);
            return TANK_CONFIG_ERR_CONFLICT;
        }
    }
    if (!plant_config_check_curve(cfg, err)) {
        return TANK_CONFIG_ERR_CONFLICT;
    }
    for (unsigned i = 0; i < 2u; ++i) {
        if (!plant_config_check_sensor(cfg, i, err)) {
            return TANK_CONFIG_ERR_CONFLICT;
        }
    }
    const double lowest_trip_cm = fmin(cfg->level_switch.trip1_cm, cfg->level_switch.trip2_cm);
    if (!(cfg->level_switch.hysteresis_cm < lowest_trip_cm)) {
        tank_error_set(
            err,
            "configuration: [switch] hysteresis = '%g': not below the switch points; allowed: 0 .. "
            "below %g cm (min of switch.trip1, switch.trip2)",
            cfg->level_switch.hysteresis_cm, lowest_trip_cm);
        return TANK_CONFIG_ERR_CONFLICT;
    }
    /* Keys whose upper end is another key's value (the key table can only hold constants). */
    const bool linear = cfg->model.type == 1;
    const struct {
        bool applies;
        const char *key, *problem, *unit, *limit_key;
        double value, limit;
    } bounded[] = {
        {true, "[model] h1_init", "above the rim", "cm", "model.rim1", cfg->model.h1_init_cm,
         cfg->model.rim1_cm},
        {true, "[model] h2_init", "above the rim", "cm", "model.rim2", cfg->model.h2_init_cm,
         cfg->model.rim2_cm},
        {true, "[model] qp_init", "above the pump limit", "cm^3/s", "model.qmax", cfg->model.qp_init_cm3s,
         cfg->model.qmax_cm3s},
        {linear, "[linear] h1op", "above the rim", "cm", "model.rim1", cfg->linear.h1op_cm,
         cfg->model.rim1_cm},
        {linear, "[linear] h2op", "above the rim", "cm", "model.rim2", cfg->linear.h2op_cm,
         cfg->model.rim2_cm},
        {linear, "[linear] qop", "above the pump limit", "cm^3/s", "model.qmax", cfg->linear.qop_cm3s,
         cfg->model.qmax_cm3s},
    };
    for (size_t i = 0; i < sizeof(bounded) / sizeof(bounded[0]); ++i) {
        if (bounded[i].applies && bounded[i].value > bounded[i].limit) {
            tank_error_set(err, "configuration: %s = '%g': %s; allowed: 0 .. %g %s (%s)", bounded[i].key,
                           bounded[i].value, bounded[i].problem, bounded[i].limit, bounded[i].unit,
                           bounded[i].limit_key);
            return TANK_CONFIG_ERR_CONFLICT;
        }
    }
    if (cfg->model.kind == PLANT_MODEL_FMU) {
        if (!plant_config_check_fmu(cfg, err)) {
            return TANK_CONFIG_ERR_CONFLICT;
        }
    }
    tank_model_config_t model;
    plant_config_model(cfg, &model);
    tank_error_t model_err;
    if (tank_model_config_check(&model, &model_err) != TANK_MODEL_OK) {
        tank_error_set(err, "configuration: model: %s", model_err.message);
        return TANK_CONFIG_ERR_CONFLICT;
    }
    return TANK_CONFIG_OK;
}

void plant_config_model(const plant_config_t *cfg, tank_model_config_t *out)
{
    tank_model_default_config(out);
    out->kind = cfg->model.type == 1 ? TANK_MODEL_LINEAR_PAPER : TANK_MODEL_NONLINEAR;
    out->integrator = cfg->model.integrator == 1 ? TANK_MODEL_ADAMS_FIXED_POINT : TANK_MODEL_BDF_NEWTON_DENSE;
    out->area1_cm2 = cfg->model.area1_cm2;
    out->area2_cm2 = cfg->model.area2_cm2;
    out->a1 = cfg->model.a1;
    out->a2 = cfg->model.a2;
    out->a3 = cfg->model.a3;
    out->tc_s = cfg->model.tc_s;
    out->qmax_cm3s = cfg->model.qmax_cm3s;
    out->rim1_cm = cfg->model.rim1_cm;
    out->rim2_cm = cfg->model.rim2_cm;
    out->h_eps_cm = cfg->model.h_eps_cm;
    out->h1_init_cm = cfg->model.h1_init_cm;
    out->h2_init_cm = cfg->model.h2_init_cm;
    out->qp_init_cm3s = cfg->model.qp_init_cm3s;
    out->rtol = cfg->model.rtol;
    out->atol_cm = cfg->model.atol_cm;
    out->max_steps_per_advance = (long)cfg->model.max_steps;
    out->linear.h1op_cm = cfg->linear.h1op_cm;
    out->linear.h2op_cm = cfg->linear.h2op_cm;
    out->linear.qop_cm3s = cfg->linear.qop_cm3s;
    out->linear.num_cm_s_cm3 = cfg->linear.num;
    out->linear.den2_s2 = cfg->linear.den2_s2;
    out->linear.den1_s = cfg->linear.den1_s;
    out->linear.den0 = cfg->linear.den0;
    out->linear.tau1_s = cfg->linear.tau1_s;
    out->linear.k1_s_cm2 = cfg->linear.k1;
    out->linear.k12 = cfg->linear.k12;
    out->linear.k2_s_cm2 = cfg->linear.k2;
}

void plant_config_fmu(const plant_config_t *cfg, fmu_host_config_t *out)
{
    memset(out, 0, sizeof(*out));
    out->path = cfg->model.fmu;
    out->qc = cfg->model.fmu_qc;
    out->qd1 = cfg->model.fmu_qd1;
    out->qd2 = cfg->model.fmu_qd2;
    out->h1 = cfg->model.fmu_h1;
    out->h2 = cfg->model.fmu_h2;
    out->qp = cfg->model.fmu_qp;
    out->h1_init = cfg->model.fmu_h1_init;
    out->h2_init = cfg->model.fmu_h2_init;
    out->qp_init = cfg->model.fmu_qp_init;
    out->h1_init_cm = cfg->model.h1_init_cm;
    out->h2_init_cm = cfg->model.h2_init_cm;
    out->qp_init_cm3s = cfg->model.qp_init_cm3s;
    out->starts = cfg->model.fmu_start;
    out->step_s = (double)plant_config_period_us(cfg) * 1e-6;
    out->key_prefix = "model.fmu_";
}

void plant_config_sensor(const plant_config_t *cfg, unsigned index, level_sensor_config_t *out)
{
    const plant_sensor_keys_t *s = plant_config_sensor_keys(cfg, index);
    memset(out, 0, sizeof(*out));
    out->step_s = cfg->time.period_s;
    out->rate_hz = s->rate_hz;
    out->noise_std_cm = s->noise_std_cm;
    out->quant_cm = s->quant_cm;
    out->offset_cm = s->offset_cm;
    out->gain = s->gain;
    out->delay_s = s->delay_s;
    out->range_min_cm = s->range_min_cm;
    out->range_max_cm = s->range_max_cm;
    out->spike_probability = s->spike_probability;
    /* level_sensor spreads the seed with splitmix64, so neighbouring seeds give independent streams. */
    out->seed = (uint64_t)cfg->run.seed * 2u + index;
}

void plant_config_pump(const plant_config_t *cfg, pump_node_config_t *out)
{
    out->watchdog_s = cfg->pump.watchdog_s;
    out->qmax_cm3s = cfg->model.qmax_cm3s;
    out->gain = cfg->pump.gain;
    out->dead_band_cm3s = cfg->pump.dead_band_cm3s;
    /* plant_config_check keeps both lists of one length within PUMP_NODE_CURVE_MAX (= TANK_CONFIG_LIST_MAX).
     */
    const size_t n = cfg->pump.curve_cmd_cm3s.n;
    out->curve_n = n <= PUMP_NODE_CURVE_MAX && n == cfg->pump.curve_flow_cm3s.n ? n : 0u;
    for (size_t i = 0; i < out->curve_n; ++i) {
        out->curve_cmd_cm3s[i] = cfg->pump.curve_cmd_cm3s.v[i];
        out->curve_flow_cm3s[i] = cfg->pump.curve_flow_cm3s.v[i];
    }
}

void plant_config_level_switch(const plant_config_t *cfg, level_switch_config_t *out)
{
    out->trip_cm[0] = cfg->level_switch.trip1_cm;
    out->trip_cm[1] = cfg->level_switch.trip2_cm;
    out->hysteresis_cm = cfg->level_switch.hysteresis_cm;
    out->debounce_s = cfg->level_switch.debounce_s;
}

void plant_config_nmt(const plant_config_t *cfg, plant_nmt_config_t *out)
{
    out->heartbeat_s = cfg->nodes.heartbeat_s;
    out->preop_s = cfg->nodes.preop_s;
}

uint64_t plant_config_period_us(const plant_config_t *cfg)
{
    return (uint64_t)llround(cfg->time.period_s * 1e6);
}

void plant_config_cia401(const plant_config_t *cfg, cia401_node_config_t *out)
{
    *out = (cia401_node_config_t){
        .node_id = (uint8_t)cfg->cia401.node_id,
        .ai_raw_4ma = cfg->cia401.ai_raw_4ma,
        .ai_raw_20ma = cfg->cia401.ai_raw_20ma,
        .ao_raw_zero = cfg->cia401.ao_raw_zero,
        .ao_raw_full = cfg->cia401.ao_raw_full,
        .ao_flow_full_cm3s = cfg->cia401.ao_flow_full_cm3s,
    };
}

vendor_map_status_t plant_config_vendor(const plant_config_t *cfg, vendor_map_t *out, tank_error_t *err)
{
    const char *text[VENDOR_MAP_COUNT];
    for (size_t i = 0; i < VENDOR_MAP_COUNT; i++) {
        text[i] = cfg->vendor.text[i];
    }
    return vendor_map_parse(text, cfg->vendor.ok, out, err);
}
