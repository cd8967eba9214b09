/*
 * Typed CAN frames of the tank rig in physical units, on top of the C that cantools generates from
 * protocol/tank_rig.dbc (tank_rig.h in the build tree) plus E2E (e2e.h).
 *
 * - rig_encode(): range-checks every signal against the DBC (cantools' encoders would wrap an out-of-range
 *   value), packs, and protects E2E frames with the sender's alive counter.
 * - rig_decode(): stateless; rejects an unknown ID, a wrong DLC, a bad CRC, a raw value outside the DBC range
 *   (or not in its value table), each with its own status. Never reads beyond can_dlc or 8 bytes.
 * - the receive path of a node (decode + a per-stream E2E checker + statistics) is rig_rx.h.
 *
 * The enums below are the DBC's value tables: each constant is the cantools choice macro of its signal, so
 * a value is written only in tank_rig.dbc.
 *
 * Nothing here allocates or keeps global mutable state: the caller owns every struct.
 */
#ifndef TANK_PROTOCOL_RIG_H
#define TANK_PROTOCOL_RIG_H

#include <linux/can.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "e2e.h"
#include "tank_error.h"
#include "tank_rig.h"
#include "tank_rig_layout.h"

/* Physical ranges of the DBC (unit test checks them against the generated range checks). */
#define RIG_PUMP_FLOW_MAX_CM3S 300.0 /* PUMP_CMD.FlowCmd and PUMP_FB.FlowAct: 0..300 cm^3/s, 0.01 */
#define RIG_LEVEL_MAX_CM 50.0        /* LEVELx.Level: 0..50 cm, 0.001 cm (sensor span) */
#define RIG_SETPOINT_MAX_CM 30.0     /* SETPOINT_CMD.H2Setpoint, CTRL_STATUS.H2Setpoint: 0..30 cm, 0.01 */
#define RIG_EMCY_INFO_MAX 0xFFFFFFu  /* EMCY_x.Info is 24 bits */

/* Number of frames in the DBC (SYNC, 6 EMCY, LEVEL_SWITCH, PUMP_CMD, 2 LEVEL, PUMP_FB, SETPOINT_CMD,
 * CTRL_CMD, CTRL_STATUS, 6 NODE_INFO, 6 HB). */
#define RIG_NUM_FRAMES 27u

/* The protocol this build speaks, as every node of ours announces it in NODE_INFO_<node>: the DBC's VERSION
 * "major.minor" and the first 32 bits of the hash of its frame layout, both generated from tank_rig.dbc at
 * build time (protocol/tools/dbc_layout.py). Another major or hash: another, incompatible DBC. */
#define RIG_PROTOCOL_MAJOR ((uint8_t)TANK_RIG_PROTOCOL_MAJOR)
#define RIG_PROTOCOL_MINOR ((uint8_t)TANK_RIG_PROTOCOL_MINOR)
#define RIG_LAYOUT_HASH ((uint32_t)TANK_RIG_LAYOUT_HASH)

typedef enum {
    RIG_OK = 0,
    RIG_ERR_NULL,           /* a required pointer argument was NULL */
    RIG_ERR_UNKNOWN_ID,     /* CAN ID not in tank_rig.dbc, or an extended/remote/error frame */
    RIG_ERR_NOT_SUBSCRIBED, /* rig_rx: a DBC frame this receiver was not configured for */
    RIG_ERR_DLC,            /* DLC differs from the DBC length of the frame */
    RIG_ERR_CRC,            /* E2E CRC mismatch */
    RIG_ERR_RANGE,          /* a signal outside its DBC range or value table (decode: msg->bad_signal names
                             * it; encode: err names the signal, its value and what the DBC allows) */
    RIG_ERR_KIND,           /* encode: no frame for this kind/node combination */
    RIG_ERR_CONFIG,         /* rig_rx_init: unknown/duplicate stream ID, too many streams, bad max_delta */
    RIG_STATUS_COUNT
} rig_status_t;

/* The DBC's NodeId table (EMCY Node signal); HEARTBEAT_<node> is 0x700 + node. */
typedef enum {
    RIG_NODE_NONE = 0, /* not a node: no frame */
    RIG_NODE_CONTROLLER = TANK_RIG_EMCY_CONTROLLER_NODE_CONTROLLER_CHOICE,
    RIG_NODE_PUMP = TANK_RIG_EMCY_CONTROLLER_NODE_PUMP_CHOICE,
    RIG_NODE_LEVEL1 = TANK_RIG_EMCY_CONTROLLER_NODE_LEVEL1_CHOICE,
    RIG_NODE_LEVEL2 = TANK_RIG_EMCY_CONTROLLER_NODE_LEVEL2_CHOICE,
    RIG_NODE_HMI = TANK_RIG_EMCY_CONTROLLER_NODE_HMI_CHOICE,
    /* the independent high-high level switches of both tanks (one discrete I/O node) */
    RIG_NODE_SWITCH = TANK_RIG_EMCY_CONTROLLER_NODE_SWITCH_CHOICE
} rig_node_t;

typedef enum {
    RIG_MSG_NONE = 0,
    RIG_MSG_SYNC,         /* node: CONTROLLER */
    RIG_MSG_EMCY,         /* node: the sender, any */
    RIG_MSG_PUMP_CMD,     /* node: CONTROLLER */
    RIG_MSG_LEVEL,        /* node: LEVEL1 or LEVEL2 */
    RIG_MSG_PUMP_FB,      /* node: PUMP */
    RIG_MSG_SETPOINT,     /* node: HMI */
    RIG_MSG_CTRL_CMD,     /* node: HMI */
    RIG_MSG_CTRL_STATUS,  /* node: CONTROLLER */
    RIG_MSG_HEARTBEAT,    /* node: the sender, any */
    RIG_MSG_LEVEL_SWITCH, /* node: SWITCH */
    RIG_MSG_NODE_INFO     /* node: the sender, any */
} rig_msg_kind_t;

/* SYNC: starts control period `counter` (wraps 255 -> 0). */
typedef struct {
    uint8_t counter;
} rig_sync_t;

/* LEVELx status bits. */
#define RIG_LEVEL_UNDER_RANGE 0x01u  /* below the span; level_cm clamped to 0 */
#define RIG_LEVEL_OVER_RANGE 0x02u   /* above the span; level_cm clamped to RIG_LEVEL_MAX_CM */
#define RIG_LEVEL_SENSOR_FAULT 0x04u /* self-diagnosis failed; do not use level_cm */
#define RIG_LEVEL_NOT_READY 0x08u    /* starting up; do not use level_cm */
#define RIG_LEVEL_STATUS_MASK 0x0Fu

typedef struct {
    double level_cm; /* 0..50 cm, resolution 0.001 cm */
    uint8_t status;  /* RIG_LEVEL_* bits */
} rig_level_t;

typedef enum {
    RIG_PUMP_MODE_AUTO = TANK_RIG_PUMP_CMD_MODE_AUTO_CHOICE, /* follow flow_cm3s */
    /* controller in SAFE: drive ramps to 0, ignores flow */
    RIG_PUMP_MODE_SAFE = TANK_RIG_PUMP_CMD_MODE_SAFE_CHOICE
} rig_pump_mode_t;

typedef struct {
    double flow_cm3s; /* 0..300 cm^3/s, resolution 0.01 */
    bool enable;      /* false: drive off */
    rig_pump_mode_t mode;
} rig_pump_cmd_t;

typedef enum {
    RIG_PUMP_STOPPED = TANK_RIG_PUMP_FB_STATE_STOPPED_CHOICE,
    RIG_PUMP_RUNNING = TANK_RIG_PUMP_FB_STATE_RUNNING_CHOICE,
    RIG_PUMP_FAULT = TANK_RIG_PUMP_FB_STATE_FAULT_CHOICE,
    /* the hard-wired high-high trip holds the drive off (docs/level_switch.md) */
    RIG_PUMP_INTERLOCK = TANK_RIG_PUMP_FB_STATE_INTERLOCK_CHOICE
} rig_pump_state_t;

/* PUMP_FB fault bits. */
#define RIG_PUMP_FAULT_WATCHDOG 0x01u /* no valid PUMP_CMD within the drive's watchdog time */
#define RIG_PUMP_FAULT_OVER_CURRENT 0x02u
#define RIG_PUMP_FAULT_OVER_TEMP 0x04u
#define RIG_PUMP_FAULT_DRY_RUN 0x08u
#define RIG_PUMP_FAULT_MASK 0x0Fu

typedef struct {
    double flow_cm3s; /* actual flow, 0..300 cm^3/s */
    rig_pump_state_t status;
    uint8_t faults;    /* RIG_PUMP_FAULT_* bits */
    uint8_t sync_echo; /* counter of the SYNC this frame answers */
} rig_pump_fb_t;

/* LEVEL_SWITCH.Tank1 / Tank2: the DBC's SwitchState table. */
typedef enum {
    RIG_SWITCH_HEALTHY = TANK_RIG_LEVEL_SWITCH_TANK1_HEALTHY_CHOICE, /* level below the switch point */
    RIG_SWITCH_TRIPPED = TANK_RIG_LEVEL_SWITCH_TANK1_TRIPPED_CHOICE, /* at or above it: drive disabled */
    RIG_SWITCH_FAULT = TANK_RIG_LEVEL_SWITCH_TANK1_FAULT_CHOICE /* self-diagnosis failed: drive disabled */
} rig_switch_state_t;

/* LEVEL_SWITCH: the high-high switches of tank 1 (tank[0]) and tank 2 (tank[1]). */
typedef struct {
    rig_switch_state_t tank[2];
    bool not_ready; /* node starting up: do not use tank[] */
} rig_level_switch_t;

/* The DBC's NmtState table (the State signal of every HEARTBEAT_<node>). */
typedef enum {
    RIG_NMT_BOOT = TANK_RIG_HEARTBEAT_PUMP_STATE_BOOT_CHOICE,
    RIG_NMT_STOPPED = TANK_RIG_HEARTBEAT_PUMP_STATE_STOPPED_CHOICE,
    RIG_NMT_OPERATIONAL = TANK_RIG_HEARTBEAT_PUMP_STATE_OPERATIONAL_CHOICE,
    RIG_NMT_PRE_OPERATIONAL = TANK_RIG_HEARTBEAT_PUMP_STATE_PRE_OPERATIONAL_CHOICE
} rig_nmt_state_t;

/* HEARTBEAT_<node>; the node is rig_msg_t.node. */
typedef struct {
    rig_nmt_state_t state;
    bool fault; /* the node has an active fault (see its EMCY) */
} rig_heartbeat_t;

typedef enum {
    RIG_SEVERITY_INFO = TANK_RIG_EMCY_CONTROLLER_SEVERITY_INFO_CHOICE,
    RIG_SEVERITY_WARNING = TANK_RIG_EMCY_CONTROLLER_SEVERITY_WARNING_CHOICE,
    RIG_SEVERITY_ERROR = TANK_RIG_EMCY_CONTROLLER_SEVERITY_ERROR_CHOICE,
    RIG_SEVERITY_CRITICAL = TANK_RIG_EMCY_CONTROLLER_SEVERITY_CRITICAL_CHOICE
} rig_severity_t;

/* EMCY error codes (the DBC's value table; any 16-bit code decodes, these are the ones we send). */
typedef enum {
    /* error reset: all errors of the node are gone */
    RIG_EMCY_NO_ERROR = TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_NO_ERROR_CHOICE,
    RIG_EMCY_GENERIC = TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_GENERIC_CHOICE,
    RIG_EMCY_OVER_CURRENT = TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_OVER_CURRENT_CHOICE,
    RIG_EMCY_OVER_TEMPERATURE = TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_OVER_TEMPERATURE_CHOICE,
    RIG_EMCY_HARDWARE = TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_HARDWARE_CHOICE,
    RIG_EMCY_SOFTWARE = TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_SOFTWARE_CHOICE,
    RIG_EMCY_SENSOR = TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_SENSOR_CHOICE,
    RIG_EMCY_CAN_OVERRUN = TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_CAN_OVERRUN_CHOICE,
    RIG_EMCY_CAN_ERROR_PASSIVE = TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_CAN_ERROR_PASSIVE_CHOICE,
    /* info: node number whose heartbeat is missing */
    RIG_EMCY_HEARTBEAT_TIMEOUT = TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_HEARTBEAT_TIMEOUT_CHOICE,
    RIG_EMCY_CAN_BUS_OFF_RECOVERED = TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_CAN_BUS_OFF_RECOVERED_CHOICE,
    /* info: CAN ID of the failing stream */
    RIG_EMCY_E2E_FAILURE = TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_E2_E_FAILURE_CHOICE,
    /* info: CAN ID of the command stream that timed out */
    RIG_EMCY_COMMAND_TIMEOUT = TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_COMMAND_TIMEOUT_CHOICE,
    RIG_EMCY_LEVEL_HIGH_HIGH = TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_LEVEL_HIGH_HIGH_CHOICE,
    RIG_EMCY_DRY_RUN = TANK_RIG_EMCY_CONTROLLER_ERROR_CODE_DRY_RUN_CHOICE
} rig_emcy_code_t;

/* EMCY_<node>; the node is rig_msg_t.node (the frame's Node signal is written from it and checked on decode).
 */
typedef struct {
    uint16_t code; /* rig_emcy_code_t or another CANopen-style code */
    rig_severity_t severity;
    uint32_t info; /* 0..0xFFFFFF, meaning depends on code */
} rig_emcy_t;

/* NODE_INFO_<node> (0x690 + node, E2E, sent once after boot): the protocol the sender was built from. The
 * node is rig_msg_t.node (the frame's Node signal is written from it and checked on decode). */
typedef struct {
    uint8_t protocol_major; /* the DBC VERSION's major number, 0..255 */
    uint8_t protocol_minor; /* its minor number, 0..255 */
    uint32_t layout_hash;   /* first 32 bits of the frame-layout hash (RIG_LAYOUT_HASH for this build) */
} rig_node_info_t;

typedef struct {
    double h2_cm; /* requested H2 level, 0..30 cm, resolution 0.01 */
} rig_setpoint_t;

typedef enum {
    RIG_CTRL_INIT = TANK_RIG_CTRL_STATUS_STATE_INIT_CHOICE,
    RIG_CTRL_WAIT_FOR_NODES = TANK_RIG_CTRL_STATUS_STATE_WAIT_FOR_NODES_CHOICE,
    RIG_CTRL_RUN = TANK_RIG_CTRL_STATUS_STATE_RUN_CHOICE,
    RIG_CTRL_SAFE = TANK_RIG_CTRL_STATUS_STATE_SAFE_CHOICE
} rig_ctrl_state_t;

/* CTRL_STATUS.Algorithm; CTRL_CMD.Algorithm has the same table (tests/python/protocol checks that). */
typedef enum {
    RIG_ALGO_PID = TANK_RIG_CTRL_STATUS_ALGORITHM_PID_CHOICE,
    RIG_ALGO_FUZZY_PID = TANK_RIG_CTRL_STATUS_ALGORITHM_FUZZY_PID_CHOICE,
    RIG_ALGO_SCHEDULED_PID = TANK_RIG_CTRL_STATUS_ALGORITHM_SCHEDULED_PID_CHOICE
} rig_algorithm_t;

/* CTRL_CMD.Command (the DBC's value table). */
typedef enum {
    /* leave SAFE if no trip condition persists */
    RIG_CTRL_CMD_RESET = TANK_RIG_CTRL_CMD_COMMAND_RESET_CHOICE,
    /* switch to rig_ctrl_cmd_t.algorithm (bumpless in RUN) */
    RIG_CTRL_CMD_SET_ALGORITHM = TANK_RIG_CTRL_CMD_COMMAND_SET_ALGORITHM_CHOICE
} rig_ctrl_command_t;

/* CTRL_CMD: an operator command to the controller (HMI -> CONTROLLER, E2E, on demand). */
typedef struct {
    rig_ctrl_command_t command;
    rig_algorithm_t
        algorithm; /* SET_ALGORITHM: the algorithm to use; RESET: ignored, encode sends it as is */
} rig_ctrl_cmd_t;

typedef struct {
    rig_ctrl_state_t state;
    rig_algorithm_t algorithm;
    double h2_setpoint_cm; /* setpoint in use, 0..30 cm */
    uint32_t faults;       /* CTRL_FAULT_* bits (docs/controller.md) */
} rig_ctrl_status_t;

typedef struct {
    rig_msg_kind_t kind;
    rig_node_t node; /* sender */
    uint8_t
        e2e_counter; /* decode: the received alive counter of an E2E frame (0 otherwise); ignored by encode */
    /* decode with RIG_ERR_RANGE: DBC name of the offending signal; NULL otherwise. Static storage. */
    const char *bad_signal;
    union {
        rig_sync_t sync;
        rig_emcy_t emcy;
        rig_pump_cmd_t pump_cmd;
        rig_level_t level;
        rig_pump_fb_t pump_fb;
        rig_setpoint_t setpoint;
        rig_ctrl_cmd_t ctrl_cmd;
        rig_ctrl_status_t ctrl_status;
        rig_heartbeat_t heartbeat;
        rig_level_switch_t level_switch;
        rig_node_info_t node_info;
    };
} rig_msg_t;

/* One frame of the DBC, as compiled into the library. */
typedef struct {
    canid_t id;
    const char *name; /* DBC message name, e.g. "LEVEL1" */
    rig_msg_kind_t kind;
    rig_node_t node; /* sender */
    uint8_t dlc;
    bool e2e;          /* E2E Profile 11 protected (data ID = id) */
    uint32_t cycle_ms; /* DBC GenMsgCycleTime, 0 for event frames */
} rig_frame_info_t;

/* Per-stream statistics; they only grow. */
typedef struct {
    uint64_t frames; /* rx: frames with this ID; tx: frames encoded */
    uint64_t bytes;  /* payload bytes (sum of DLCs) */
    uint64_t drops;  /* rx: frames rejected (any status but RIG_OK); tx: rig_tx_record_drop() calls */
    uint64_t e2e[E2E_VERDICT_COUNT]; /* rx: verdicts (TIMEOUT counts episodes) */
    uint64_t lost_frames;            /* rx: frames missed according to the alive counter */
    uint64_t decode_errors;          /* rx: wrong DLC or out-of-range signal */
} rig_stream_stats_t;

/* Sender state: one alive counter and statistics per frame of the DBC. */
typedef struct {
    e2e_tx_t e2e[RIG_NUM_FRAMES];
    rig_stream_stats_t stats[RIG_NUM_FRAMES];
} rig_tx_state_t;

/* Readable one-line message for a status ("CAN ID not in tank_rig.dbc", ...). Never NULL. */
const char *rig_strerror(rig_status_t status);

/* Frame table access. rig_frame_info() returns NULL for an ID that is not in the DBC. */
size_t rig_frame_count(void);
const rig_frame_info_t *rig_frame_at(size_t index);
const rig_frame_info_t *rig_frame_info(canid_t id);
/* The frame of the DBC a received frame is; NULL for an unknown ID and for an extended, remote or error
 * frame. */
const rig_frame_info_t *rig_frame_of(const struct can_frame *frame);
/* CAN ID of the frame (kind, node) or 0 if there is none (e.g. LEVEL from PUMP). */
canid_t rig_can_id(rig_msg_kind_t kind, rig_node_t node);
/* "CONTROLLER", "PUMP", ... or "?" */
const char *rig_node_name(rig_node_t node);

void rig_tx_init(rig_tx_state_t *tx);

/* The NODE_INFO_<node> message of this build (RIG_PROTOCOL_MAJOR/MINOR, RIG_LAYOUT_HASH) for node. */
rig_msg_t rig_node_info_ours(rig_node_t node);

/* Encodes msg (kind and node select the frame) into out (can_id, can_dlc, data; unused bytes zero).
 * Checks every signal first: RIG_ERR_RANGE for a value outside the DBC range or value table, or NaN (out
 * untouched, counter not advanced). RIG_ERR_KIND when there is no such frame. E2E frames get CRC and the
 * next alive counter of that stream in tx.
 * On failure err (caller-owned, may be NULL) says which signal and what is allowed, e.g.
 *   "LEVEL1.Level = 55: outside its range or value table in tank_rig.dbc; allowed: 0 .. 50 cm"
 * (the allowed text is generated from the DBC). Why an err and not an out field naming the signal, like
 * rig_decode's msg->bad_signal: a sender's failure goes straight to a person (a log line, a tool's
 * stderr) who needs the value and the range, while a receiver's bad_signal is data it counts and may log;
 * and the detail then lives in the call's own record, not in the long-lived tx state. */
rig_status_t rig_encode(const rig_msg_t *msg, rig_tx_state_t *tx, struct can_frame *out, tank_error_t *err);

/* Sets the next alive counter (0..14) of E2E stream id; false for another ID or counter. For a tool that
 * starts a fresh sender process and must not repeat the previous process's counter. */
bool rig_tx_set_counter(rig_tx_state_t *tx, canid_t id, uint8_t counter);

/* Counts a frame of stream `id` that the bus layer dropped (can_bus_send returned CAN_BUS_DROPPED). */
void rig_tx_record_drop(rig_tx_state_t *tx, canid_t id);

/* Statistics of one sent stream, NULL for an ID not in the DBC. */
const rig_stream_stats_t *rig_tx_stats(const rig_tx_state_t *tx, canid_t id);

/* Decodes one frame. On RIG_OK out holds everything. On RIG_ERR_DLC/CRC/RANGE out->kind and out->node
 * identify the frame (and out->bad_signal the signal for RANGE); the payload fields are unspecified. */
rig_status_t rig_decode(const struct can_frame *in, rig_msg_t *out);

#endif
