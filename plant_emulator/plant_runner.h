/*
 * plant_runner: the emulated rig. Ties the tank model, the pump drive, the two level sensors, the high-high
 * level switch node and their NMT state machines to the bus, the clock and the telemetry, in one of three
 * time modes.
 *
 * Plant time t_n = n * time.period (us, exact integers). What happens at an instant t_n, in this order:
 *   1. events due at t_n are applied (tank_config events: the first period whose start is >= T);
 *   2. the level switches look at the true levels at t_n; their hard-wired trip output sets the drive's
 *      interlock input (not over CAN); the pump drive's watchdog runs (EMCY on a trip or its clearing);
 *   3. EMCY frames of nodes whose announced fault state changed, then the heartbeats due at t_n (a node's
 *      boot-up heartbeat is followed by its NODE_INFO: protocol version and layout hash, rig.h);
 *   4. each sensor samples the true levels at t_n; the LEVEL frames that are due go out (LEVEL1, LEVEL2),
 *      then LEVEL_SWITCH when due (every 20 ms, the DBC cycle) or when what it says changed;
 *   5. TANK_PLANT_TRUTH is published for t_n;
 * then the model integrates t_n -> t_n+1 with the drive's flow command Qc and the disturbances in force.
 * plant_runner_start() handles instant 0 (boot-up heartbeats, first samples).
 *
 * Time modes:
 *   lockstep  each SYNC(k) advances exactly one period and runs the instant t_n+1, then PUMP_FB with
 *             SyncEcho = k goes out last. No clock is read: two runs with the same configuration, seed,
 *             events and received frames give byte-identical frames and telemetry.
 *   realtime  plant_runner_poll() advances one period per deadline of a tank_clock pacer on the wall clock;
 *   scaled    the same with deadlines time.scale times closer. A late tick counts an overrun and runs the
 *             missed periods back to back, so plant time stays locked to the (scaled) wall clock.
 *             SYNC is answered at once with PUMP_FB for the current instant.
 * PUMP_CMD frames are checked with rig_rx (E2E: INITIAL or OK with a good decode counts; CRC errors,
 * repeats and counter jumps do not) and reach the drive only while it is OPERATIONAL. Frames are
 * timestamped with plant time, so E2E timeouts are in plant time too.
 *
 * rig.profile = cia401 (cia401_node.h): steps 3 and 4 are the module's instead: the sensors' loop currents
 * (NAMUR NE 43, level_sensor.h; a DROPOUT transmitter carries 0 mA, BAD_CRC and WRONG_COUNTER change nothing:
 * there is no E2E) and the switches (DI bit set = HEALTHY) are its inputs, its heartbeat and EMCY go out, and
 * its analogue output is the drive's command at every instant. A SYNC applies a synchronous RPDO, advances
 * (lockstep) and is answered by TPDO1 instead of PUMP_FB.
 *
 * rig.profile = vendor (vendor_node.h): the drive and the transmitters are a vendor's, without NMT, EMCY or
 * E2E: step 3 is the LEVEL_SWITCH node's alone (ours stays on the bus), step 4 sends each sample in the
 * vendor's level message (a DROPOUT transmitter sends nothing; BAD_CRC and WRONG_COUNTER change nothing),
 * and the vendor's command message is the drive's command (no NMT: taken at once; the drive's watchdog as
 * for PUMP_CMD). A SYNC advances (lockstep) and is answered by the drive's feedback message instead of
 * PUMP_FB: the vendor's drive has no echo, its frame after the SYNC is the answer.
 *
 * Injected faults beyond the libraries': leak.a1/a2 add a leak coefficient to the model's outlet a1/a2 (so
 * a leak is an outflow leak * sqrt(H); 0 leaves the coefficients bit-identical); a REVERSED pump's flow is
 * an extra outflow of tank 1 (entered with the tank-1 disturbance, so an empty tank gives nothing);
 * bus.loss drops each frame sent with that probability; run.die stops the runner before the instant's
 * frames (PLANT_RUNNER_DIED).
 *
 * A CVODE failure stops the runner: EMCY_PUMP (SOFTWARE, CRITICAL, info = tank_model status) goes out, the
 * truth of the instant reached is published and every later call returns PLANT_RUNNER_ERR_MODEL;
 * the err of the call that failed says what happened (main exits 1).
 *
 * Errors: every call that can fail returns a plant_runner_status_t and fills the caller's tank_error_t
 * (may be NULL) on failure; the runner keeps no message. A call on a stopped runner returns the status
 * that stopped it again, with a message saying so (the reason was in the err of the failing call).
 *
 * Memory: the runner embeds the model and both sensors' delay lines (about 140 KiB): allocate it once
 * (static or heap) before the loop. tank_model_init is the only allocation; nothing allocates afterwards.
 * No global state. Not thread safe.
 */
#ifndef TANK_PLANT_RUNNER_H
#define TANK_PLANT_RUNNER_H

#include <linux/can.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "cia401_node.h"
#include "vendor_node.h"
#include "fmu_host.h"
#include "level_sensor.h"
#include "level_switch.h"
#include "plant_config.h"
#include "plant_nmt.h"
#include "pump_node.h"
#include "rig.h"
#include "rig_rx.h"
#include "tank_clock.h"
#include "tank_config.h"
#include "tank_config_events.h"
#include "tank_model.h"
#include "tank_timebase.h"
#include "tankhil_bus_stats_t.h"
#include "tankhil_plant_truth_t.h"

/* Largest E2E counter step of PUMP_CMD that still counts as a valid command (one lost frame tolerated). */
#define PLANT_RUNNER_CMD_MAX_DELTA 2u
/* Most CAN IDs plant_runner_rx_ids gives. */
#define PLANT_RUNNER_RX_IDS_MAX 5u
/* Streams in TANK_BUS_STATS: 2 received (SYNC, PUMP_CMD) and 12 sent. */
#define PLANT_RUNNER_STATS_STREAMS 14u

/* Result of sending one frame through plant_bus_t.send. */
typedef enum {
    PLANT_BUS_SENT = 0,
    PLANT_BUS_DROPPED = 1, /* the bus gave up (full TX queue): counted, the run goes on */
    PLANT_BUS_FAILED = 2,  /* the bus is gone: the runner stops with PLANT_RUNNER_ERR_BUS */
} plant_bus_result_t;

/* Counters of the bus itself, for TANK_BUS_STATS. */
typedef struct {
    uint64_t error_frames;
    uint64_t bus_off;
    uint64_t error_passive;
    uint64_t rx_overflow;
} plant_bus_counters_t;

/* The bus as the runner sees it. main.c wraps can_bus; tests pass a fake that records frames. */
typedef struct {
    plant_bus_result_t (*send)(void *user, const struct can_frame *frame);
    void (*counters)(void *user, plant_bus_counters_t *out); /* may be NULL: all zero */
    void *user;
} plant_bus_t;

/* Telemetry sinks; called synchronously, the messages are valid only during the call. Either may be NULL. */
typedef struct {
    void (*truth)(void *user, const tankhil_plant_truth_t *msg);
    void (*bus_stats)(void *user, const tankhil_bus_stats_t *msg);
    void *user;
} plant_telemetry_t;

typedef enum {
    PLANT_RUNNER_OK = 0,
    PLANT_RUNNER_ERR_CONFIG, /* a configuration the libraries refuse (err says which) */
    PLANT_RUNNER_ERR_MODEL,  /* the model failed (CVODE): the runner has stopped */
    PLANT_RUNNER_ERR_BUS,    /* the bus failed to send: the runner has stopped */
    PLANT_RUNNER_ERR_STATE,  /* call not valid in this time mode or before plant_runner_start */
    PLANT_RUNNER_DIED,       /* a run.die event: the runner stopped before sending anything at that instant;
                                main.c exits at once as a killed process would */
} plant_runner_status_t;

typedef struct {
    const plant_config_t *config; /* copied by init (run-time keys then change in the copy) */
    plant_bus_t bus;
    plant_telemetry_t telemetry;
    tank_clock_t clock;           /* wall clock for realtime/scaled; unused in lockstep (may be all NULL) */
    tank_config_events_t *events; /* run-time events (may be NULL); the runner advances it */
} plant_runner_config_t;

/* Node indices of the runner's four nodes. */
typedef enum {
    PLANT_NODE_PUMP = 0,
    PLANT_NODE_LEVEL1 = 1,
    PLANT_NODE_LEVEL2 = 2,
    PLANT_NODE_SWITCH = 3,
    PLANT_NODE_COUNT = 4
} plant_node_index_t;

/* Counters that only grow (beyond those of the libraries). */
typedef struct {
    uint64_t syncs;            /* SYNC frames received */
    uint64_t commands_valid;   /* PUMP_CMD frames passed to the drive */
    uint64_t commands_invalid; /* PUMP_CMD frames rejected (decode, E2E, not operational) */
    uint64_t frames_sent;
    uint64_t frames_dropped;
    uint64_t frames_lost; /* bus.loss: encoded but never put on the bus */
    uint64_t events_applied;
    uint64_t overruns;    /* realtime/scaled: ticks at least one period late */
    uint64_t rx_rejected; /* frames rig_rx refused (unknown, unsubscribed, bad DLC, ...) */
} plant_runner_stats_t;

typedef struct {
    plant_config_t cfg;
    plant_bus_t bus;
    plant_telemetry_t telemetry;
    tank_clock_t clock;
    tank_config_events_t *events;
    tank_timebase_t timebase; /* current instant n = tank_timebase_periods: plant time n * period */
    uint64_t t_us;
    bool started;
    bool awaiting_sync; /* time.start = first_sync: realtime/scaled plant time waits for the first SYNC */
    bool stopped;       /* model or bus failure */
    plant_runner_status_t stop_status;
    tank_model_status_t model_status; /* TANK_MODEL_OK, or the status of the failure that stopped the run */
    tank_model_t model;               /* model.kind = builtin */
    fmu_host_t *fmu; /* model.kind = fmu: the FMU plant (opened by init, closed by destroy), else NULL */
    tank_model_state_t state; /* at t_us */
    level_sensor_t sensors[2];
    pump_node_t pump;
    level_switch_t level_switch;
    uint64_t next_switch_us;        /* next periodic LEVEL_SWITCH */
    bool switch_sent;               /* a LEVEL_SWITCH went out (switch_last is what it said) */
    rig_level_switch_t switch_last; /* content of the last LEVEL_SWITCH sent */
    plant_nmt_t nmt[PLANT_NODE_COUNT];
    bool fault_announced[PLANT_NODE_COUNT]; /* last fault state sent by EMCY (and in heartbeats) */
    uint16_t fault_code[PLANT_NODE_COUNT];  /* EMCY code of the announced fault */
    rig_tx_state_t tx;
    rig_rx_t rx;
    uint8_t last_sync;
    /* Inputs and coefficients last given to the model, to call it only on change. */
    double model_qc, model_qd1, model_qd2;
    double model_a[3];
    uint64_t loss_rng; /* splitmix64 state of the bus.loss draws (advanced only while bus.loss > 0) */
    double model_tc_s; /* pump time constant in the model: model.tc, or the coast-down while interlocked */
    uint64_t next_stats_us;
    plant_runner_stats_t stats;
    tankhil_bus_stream_t stream_msgs[PLANT_RUNNER_STATS_STREAMS];
    char stream_names[PLANT_RUNNER_STATS_STREAMS][24];
    char node_name[8];
    /* rig.profile = cia401: the rig is one CiA 401 module instead of the four nodes' frames. */
    bool cia401;
    cia401_node_t module;
    double module_ma[2]; /* loop currents the module's inputs see (the sensors' last samples) */
    /* rig.profile = vendor: the drive and the transmitters send the vendor's frames; the switch node is ours.
     */
    bool vendor;
    vendor_node_t vnode;
} plant_runner_t;

/* Initialises the model, the nodes and the receiver from cfg->config. On PLANT_RUNNER_ERR_CONFIG err
 * ("what: problem", e.g. "model: rtol = 1: allowed [1e-12, 0.01]") names the problem; plant_runner_destroy
 * is still safe to call. */
plant_runner_status_t plant_runner_init(plant_runner_t *self, const plant_runner_config_t *cfg,
                                        tank_error_t *err);

/* The CAN IDs the plant receives for cfg's rig.profile (the socket's filter): native SYNC, PUMP_CMD and
 * NODE_INFO_CONTROLLER (a request: every node that is not silent answers with its NODE_INFO);
 * cia401 the module's (cia401_node_rx_ids); vendor SYNC and the vendor's command message. Writes up to cap
 * and returns their number. */
size_t plant_runner_rx_ids(const plant_config_t *cfg, canid_t *ids, size_t cap);

/* Frees the model's memory. Safe on a failed or destroyed runner. */
void plant_runner_destroy(plant_runner_t *self);

/* Runs instant 0 (boot-up heartbeats, first samples, first truth). In realtime/scaled the pacer starts at
 * the clock's current time, or with time.start = first_sync at the first SYNC received (until then plant
 * time stays at instant 0: poll runs nothing and the first SYNC is answered for instant 0). ERR_STATE when
 * called twice; ERR_CONFIG for a fault code the sensors or the pump refuse; ERR_BUS (err names the frame). */
plant_runner_status_t plant_runner_start(plant_runner_t *self, tank_error_t *err);

/* Processes one received frame (SYNC, PUMP_CMD; anything else is counted and ignored). In lockstep a SYNC
 * advances the plant one period. ERR_MODEL: err has the plant time, the step and the model's detail
 * ("plant model failed at t = 1.230000 s (advance): TANK_MODEL_ERR_SOLVER: ...: CV_TOO_MUCH_WORK ..."). */
plant_runner_status_t plant_runner_on_frame(plant_runner_t *self, const struct can_frame *frame,
                                            tank_error_t *err);

/* Realtime/scaled: runs every period whose deadline has passed. Returns PLANT_RUNNER_ERR_STATE in lockstep.
 */
plant_runner_status_t plant_runner_poll(plant_runner_t *self, tank_error_t *err);

/* Realtime/scaled: the wall-clock time (us, the clock's base) of the next deadline; while waiting for the
 * first SYNC, one period from now (a wake-up that runs nothing). */
uint64_t plant_runner_next_deadline_us(const plant_runner_t *self);

/* Advances one period and runs the next instant, exactly as a lockstep SYNC does but without PUMP_FB.
 * For tests and for `simulate`-style drivers; the time modes use it internally. */
plant_runner_status_t plant_runner_step(plant_runner_t *self, tank_error_t *err);

/* True once plant time has reached time.duration (> 0). */
bool plant_runner_done(const plant_runner_t *self);

/* Plant time of the current instant, us. */
uint64_t plant_runner_time_us(const plant_runner_t *self);

/* Fills the truth message of the current instant (what plant_runner publishes). */
void plant_runner_truth(const plant_runner_t *self, tankhil_plant_truth_t *out);

#endif
