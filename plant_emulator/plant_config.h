/*
 * plant_config: every configuration key of tank-plant (one tank_config table), the cross-key checks the
 * table cannot express, and the translation into the configurations of the libraries it feeds
 * (tank_model, level_sensor, level_switch, pump_node, plant_nmt).
 *
 * docs/config-plant.md is generated from this table (`tank-plant --help-config`); a CTest test fails when
 * the committed file is stale.
 */
#ifndef TANK_PLANT_CONFIG_H
#define TANK_PLANT_CONFIG_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "cia401_node.h"
#include "vendor_map.h"
#include "level_sensor.h"
#include "fmu_host.h"
#include "level_switch.h"
#include "plant_nmt.h"
#include "pump_node.h"
#include "tank_config.h"
#include "tank_model.h"

/* Values of time.mode. */
typedef enum {
    PLANT_TIME_REALTIME = 0,
    PLANT_TIME_SCALED = 1,
    PLANT_TIME_LOCKSTEP = 2,
} plant_time_mode_t;

/* Values of time.start: when plant time starts running in realtime/scaled (lockstep waits for SYNC anyway).
 */
typedef enum {
    PLANT_START_IMMEDIATE = 0, /* at plant_runner_start, like a rig that is already running */
    PLANT_START_FIRST_SYNC =
        1, /* at the first SYNC: the rig holds its initial state until the controller runs */
} plant_time_start_t;

/* Values of model.kind: the plant the runner integrates. */
typedef enum {
    PLANT_MODEL_BUILTIN = 0, /* tank_model (model.type nonlinear or linear) */
    PLANT_MODEL_FMU = 1,     /* an FMI 2.0/3.0 co-simulation FMU (model.fmu, fmu_host, docs/fmi.md) */
} plant_model_kind_t;

/* Length of the FMU variable-name keys (model.fmu_*). */
#define PLANT_CONFIG_FMU_NAME_MAX 96

/* One level sensor's keys ([level1], [level2]). */
typedef struct {
    double rate_hz;
    double noise_std_cm;
    double quant_cm;
    double offset_cm;
    double gain;
    double delay_s;
    double range_min_cm;
    double range_max_cm;
    double spike_probability;
    int fault;              /* level_sensor_fault_t */
    double fault_magnitude; /* cm (spike, noise, offset), cm/s (drift), s (delay), factor (gain) */
    bool fault_reported;    /* self-diagnosis announces the fault (SensorFault bit, heartbeat, EMCY) */
} plant_sensor_keys_t;

typedef struct {
    struct {
        int type;       /* tank_model_kind_t */
        int integrator; /* tank_model_integrator_t */
        double area1_cm2, area2_cm2;
        double a1, a2, a3; /* cm^(5/2)/s (Table I prints cm^(3/2)/s, but a*sqrt(H) is a flow) */
        double tc_s;
        double qmax_cm3s;
        double rim1_cm, rim2_cm;
        double h_eps_cm;
        double h1_init_cm, h2_init_cm;
        double qp_init_cm3s;
        double rtol;
        double atol_cm;
        int64_t max_steps;
        int kind;      /* plant_model_kind_t */
        char fmu[256]; /* path of the .fmu (model.kind = fmu) */
        /* Names of the FMU's variables: inputs, outputs, and the parameters that receive the initial state
         * ("" = not connected, allowed for qd1, qd2, qp and the three init names). */
        char fmu_qc[PLANT_CONFIG_FMU_NAME_MAX], fmu_qd1[PLANT_CONFIG_FMU_NAME_MAX],
            fmu_qd2[PLANT_CONFIG_FMU_NAME_MAX];
        char fmu_h1[PLANT_CONFIG_FMU_NAME_MAX], fmu_h2[PLANT_CONFIG_FMU_NAME_MAX],
            fmu_qp[PLANT_CONFIG_FMU_NAME_MAX];
        char fmu_h1_init[PLANT_CONFIG_FMU_NAME_MAX], fmu_h2_init[PLANT_CONFIG_FMU_NAME_MAX],
            fmu_qp_init[PLANT_CONFIG_FMU_NAME_MAX];
        char fmu_start[512]; /* more start values of the FMU: "NAME=VALUE,NAME=VALUE" */
    } model;
    struct {
        double h1op_cm, h2op_cm, qop_cm3s;
        double num, den2_s2, den1_s, den0;
        double tau1_s, k1, k12, k2;
    } linear;
    struct {
        double watchdog_s;
        double coast_down_s; /* flow time constant after the hard-wired trip (at most model.tc is used) */
        int fault;           /* pump_node_fault_t */
        double fault_magnitude_cm3s;        /* runaway: flow above the command */
        double gain;                        /* flow delivered per unit commanded */
        double dead_band_cm3s;              /* commands below it give no flow */
        tank_config_list_t curve_cmd_cm3s;  /* pump curve: commanded flows, strictly increasing */
        tank_config_list_t curve_flow_cm3s; /* pump curve: flows delivered there, non-decreasing */
        bool fault_reported;
    } pump;
    plant_sensor_keys_t level1;
    plant_sensor_keys_t level2;
    struct {
        double trip1_cm, trip2_cm; /* switch points of the high-high switches */
        double hysteresis_cm;
        double debounce_s;
        int fault1, fault2; /* level_switch_fault_t */
        int node_fault;     /* 0 none, 1 dead (PLANT_SWITCH_NODE_*) */
    } level_switch;
    struct {
        double heartbeat_s;
        double preop_s;
        int foreign_info; /* tests only: 0 none, else PLANT_NODE_* + 1 announces another protocol */
    } nodes;
    struct {
        int profile; /* plant_profile_t */
    } rig;
    struct {
        int64_t node_id;
        double ai_raw_4ma, ai_raw_20ma;
        double ao_raw_zero, ao_raw_full, ao_flow_full_cm3s;
    } cia401;
    struct {
        char text[VENDOR_MAP_COUNT][SIGNAL_CODEC_TEXT_MAX]; /* [vendor], vendor_map_signal_t order */
        int64_t ok[VENDOR_MAP_COUNT];
    } vendor;
    struct {
        double qd1_cm3s, qd2_cm3s;
    } disturbance;
    struct {
        double a1, a2; /* leak coefficients, cm^(5/2)/s: outflow a * sqrt(H) */
    } leak;
    struct {
        double loss; /* probability of losing each frame sent, [0, 1] */
    } bus;
    struct {
        int mode;  /* plant_time_mode_t */
        int start; /* plant_time_start_t */
        double period_s;
        double scale;
        double duration_s;
    } time;
    struct {
        int64_t seed;
        bool die; /* events: the process dies at once (emulated SIGKILL) */
    } run;
    struct {
        char url[256];
        double stats_period_s;
    } lcm;
    struct {
        char iface[16];
    } can;
} plant_config_t;

/* rig.profile: how the emulated rig appears on the bus. */
typedef enum {
    PLANT_PROFILE_NATIVE = 0, /* our nodes with the DBC's frames and E2E (docs/contracts.md) */
    PLANT_PROFILE_CIA401 = 1, /* one CANopen CiA 401 I/O module (cia401_node.h, [cia401]) */
    PLANT_PROFILE_VENDOR = 2, /* a vendor's drive and transmitters by its DBC (vendor_node.h, [vendor]) */
} plant_profile_t;

/* The key table of tank-plant. */
const tank_config_schema_t *plant_config_schema(void);

/* Stores every default. Fails (TANK_CONFIG_ERR_SCHEMA or a value error) only for a bug in the table; err
 * says what. */
tank_config_status_t plant_config_defaults(plant_config_t *cfg, tank_error_t *err);

/* Checks what single keys cannot: sensor rates against the sample period, measuring ranges, the pump curve
 * (pump.curve_cmd and pump.curve_flow of one length, at least 2 points, commands strictly increasing, flows
 * non-decreasing), initial
 * levels against the rims, delays against the history, and the model as tank_model_config_check sees
 * it. On a problem returns TANK_CONFIG_ERR_CONFLICT and err's message names the key(s), the value and what
 * is allowed. */
tank_config_status_t plant_config_check(const plant_config_t *cfg, tank_error_t *err);

/* The model configuration the keys describe. */
void plant_config_model(const plant_config_t *cfg, tank_model_config_t *out);

/* The FMU importer's configuration the model.fmu* keys describe (model.kind = fmu): names and path point
 * into cfg, the initial state is model.h1_init/h2_init/qp_init, the step time.period. */
void plant_config_fmu(const plant_config_t *cfg, fmu_host_config_t *out);

/* Sensor index 0 (LEVEL1) or 1 (LEVEL2). The seed is derived from run.seed and the index. */
void plant_config_sensor(const plant_config_t *cfg, unsigned index, level_sensor_config_t *out);

const plant_sensor_keys_t *plant_config_sensor_keys(const plant_config_t *cfg, unsigned index);

void plant_config_pump(const plant_config_t *cfg, pump_node_config_t *out);

/* Values of switch.node_fault. */
#define PLANT_SWITCH_NODE_OK 0
#define PLANT_SWITCH_NODE_DEAD 1

void plant_config_level_switch(const plant_config_t *cfg, level_switch_config_t *out);

void plant_config_nmt(const plant_config_t *cfg, plant_nmt_config_t *out);

/* The CiA 401 module of rig.profile = cia401. */
void plant_config_cia401(const plant_config_t *cfg, cia401_node_config_t *out);
/* The map of rig.profile = vendor from [vendor] (the controller's keys; err names the key). */
vendor_map_status_t plant_config_vendor(const plant_config_t *cfg, vendor_map_t *out, tank_error_t *err);

/* Sample period in us (time.period rounded). */
uint64_t plant_config_period_us(const plant_config_t *cfg);

#endif
