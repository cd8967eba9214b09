/*
 * canopen_master: the small CANopen master (CiA 301) tank-controller needs to run the rig through one CiA 401
 * I/O module (rig.profile = cia401; docs/real-rig.md, "CANopen CiA 401 I/O module").
 *
 * The module has two analogue inputs (the 4-20 mA level transmitters of tank 1 and tank 2, object 0x6401
 * sub 1 and 2, INTEGER16), one digital input byte (0x6000 sub 1: bit 0 the tank-1 high-high float switch, bit
 * 1 tank 2; a closed (normally closed) contact = 1 = HEALTHY, open or a broken wire = 0 = TRIPPED) and one
 * analogue output (0x6411 sub 1, INTEGER16: the pump drive's flow reference). The master:
 *   NMT       resets the module's communication at start-up (0x82), configures it, starts it (0x01);
 *             a module seen PRE-OPERATIONAL or STOPPED while it should be OPERATIONAL, a boot-up message,
 *             or a failed configuration (after canopen_master_config_t.retry_us) is reset and configured
 *             again ("reset on fault");
 *   SDO       expedited downloads of the start-up sequence (canopen_master_sdo_sequence), one at a time,
 *             the next as soon as the previous one is confirmed; an abort (code and its CiA 301 text) or no
 *             answer within sdo_timeout_us ends the attempt (logged, counted);
 *   SYNC      the controller sends it (0x080, the DBC's SYNC); canopen_master_on_sync notes its counter;
 *   TPDO1     (0x180 + node, synchronous, every SYNC): AI1, AI2, DI -> levels in cm with NE 43 flags and
 *             the switch states; the TPDO after SYNC n stands for the pump feedback answering n;
 *   RPDO1     (0x200 + node, synchronous): the flow command as a raw AO value, once per period;
 *   heartbeat consumer of the module (0x700 + node): canopen_input_t.heartbeat for the supervisor (the one
 *             module is the PUMP, LEVEL1, LEVEL2 and SWITCH node at once), the master's own loss detection;
 *   EMCY      consumer (0x080 + node): logged; a non-zero error register sets the heartbeat fault flag.
 *
 * Calibration: raw -> mA by two points (ai_raw_4ma, ai_raw_20ma); mA -> cm by a two-point calibration per
 * sensor; NAMUR NE 43 on the current: below CANOPEN_NE43_FAIL_LOW_MA or above CANOPEN_NE43_FAIL_HIGH_MA the
 * transmitter has failed (SensorFault: the sensor's fault path, SENSORn_FAULT); below 4 mA UnderRange and
 * above 20 mA OverRange with the level held at the 4 / 20 mA value (the transmitter saturates at 3.8 and
 * 20.5 mA; 3.6..3.8 and 20.5..21 mA cannot come from a working transmitter and are read as saturated too).
 * Flow -> raw AO by two points (0 -> ao_raw_zero, ao_flow_full_cm3s -> ao_raw_full).
 *
 * No E2E: a CiA 401 module has none, so every input is E2E_UNPROTECTED (e2e.h): usable, guarded only by
 * the supervisor's timeouts and the plausibility checks. No flow feedback either: the pump feedback this
 * module gives is the command through the nominal pump lag (pump.lag), so PUMP_FEEDBACK cannot trip; a
 * dead pump is left to the level monitor (consistency, residual).
 *
 * Pure: no I/O, no clock, no allocation. Frames to send are queued (canopen_master_pop); times are
 * controller time in us. Not thread safe.
 */
#ifndef TANK_CANOPEN_MASTER_H
#define TANK_CANOPEN_MASTER_H

#include <linux/can.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "tank_error.h"

/* COB-IDs of the CiA 301 predefined connection set. */
#define CANOPEN_NMT_ID 0x000u
#define CANOPEN_SYNC_ID 0x080u
#define CANOPEN_EMCY_BASE 0x080u
#define CANOPEN_TPDO1_BASE 0x180u
#define CANOPEN_RPDO1_BASE 0x200u
#define CANOPEN_SDO_TX_BASE 0x580u /* server (module) -> client (master) */
#define CANOPEN_SDO_RX_BASE 0x600u /* client -> server */
#define CANOPEN_HEARTBEAT_BASE 0x700u

/* NMT states as a heartbeat carries them, and NMT commands (byte 0 of 0x000). */
#define CANOPEN_NMT_BOOTUP 0x00u
#define CANOPEN_NMT_STOPPED 0x04u
#define CANOPEN_NMT_OPERATIONAL 0x05u
#define CANOPEN_NMT_PRE_OPERATIONAL 0x7Fu
#define CANOPEN_NMT_CMD_START 0x01u
#define CANOPEN_NMT_CMD_STOP 0x02u
#define CANOPEN_NMT_CMD_PRE_OPERATIONAL 0x80u
#define CANOPEN_NMT_CMD_RESET_NODE 0x81u
#define CANOPEN_NMT_CMD_RESET_COMMUNICATION 0x82u

/* CiA 401 objects and the mapping the master writes (index << 16 | sub << 8 | bits). */
#define CANOPEN_OBJ_DI_8 0x6000u  /* read digital input 8-bit */
#define CANOPEN_OBJ_AI_16 0x6401u /* read analogue input 16-bit */
#define CANOPEN_OBJ_AO_16 0x6411u /* write analogue output 16-bit */
#define CANOPEN_OBJ_AO_ERROR_MODE 0x6443u
#define CANOPEN_OBJ_AO_ERROR_VALUE 0x6444u
#define CANOPEN_MAP(index, sub, bits) (((uint32_t)(index) << 16) | ((uint32_t)(sub) << 8) | (uint32_t)(bits))
/* DI bits of the high-high switches. */
#define CANOPEN_DI_SWITCH1 0x01u
#define CANOPEN_DI_SWITCH2 0x02u
/* TPDO1: AI1 (2 bytes), AI2 (2), DI (1), little-endian. */
#define CANOPEN_TPDO1_DLC 5u
#define CANOPEN_RPDO1_DLC 2u

/* NAMUR NE 43 limits, mA. */
#define CANOPEN_NE43_FAIL_LOW_MA 3.6
#define CANOPEN_NE43_FAIL_HIGH_MA 21.0
#define CANOPEN_NE43_RANGE_LOW_MA 4.0
#define CANOPEN_NE43_RANGE_HIGH_MA 20.0

/* The module's consumer time of our heartbeat must span this many of our heartbeat periods: one period
 * of scheduling and bus jitter on top of the period itself. Shorter, the module times out between two
 * heartbeats that are on time, raises EMCY 0x8130 and sets its output to 0 flow. */
#define CANOPEN_CONSUMER_PERIODS 2u

/* Start-up SDO writes at most (canopen_master_sdo_sequence). */
#define CANOPEN_MASTER_SDO_MAX 24u
/* Frames the queue holds; more are dropped (counted): a period queues at most a few. */
#define CANOPEN_MASTER_TXQ 16u
/* Longest log line, NUL included. */
#define CANOPEN_MASTER_LOG_MAX 256u

/* A two-point line: x1 -> y1, x2 -> y2 (x1 != x2). */
typedef struct {
    double x1, y1, x2, y2;
} canopen_two_point_t;

typedef struct canopen_master_config_s {
    uint8_t node_id;        /* module, 1..127, its COB-IDs free in the DBC (canopen_master_check_node_id) */
    uint8_t master_node_id; /* our own node (its heartbeat 0x700 + id is what the module consumes) */
    uint16_t heartbeat_ms;  /* module heartbeat producer time written to 0x1017, 1..65535 ms */
    uint16_t consumer_ms;   /* module's consumer time of our heartbeat (0x1016 sub 1); 0: not written,
                             * else at least CANOPEN_CONSUMER_PERIODS master_heartbeat_us */
    uint64_t master_heartbeat_us;  /* > 0: period of our own heartbeat, the one the module consumes */
    uint64_t heartbeat_timeout_us; /* > 0: the master's own loss detection (the supervisor has its own) */
    uint64_t sdo_timeout_us;       /* > 0: one SDO request without an answer */
    uint64_t boot_wait_us; /* > 0: after the reset, configuration starts at the boot-up or after this */
    uint64_t retry_us;     /* > 0: a failed configuration is tried again after this */
    double ai_raw_4ma;     /* raw AI value at 4 mA */
    double ai_raw_20ma;    /* raw AI value at 20 mA (!= ai_raw_4ma) */
    canopen_two_point_t level[2];              /* per sensor: mA -> cm */
    double ao_raw_zero;                        /* raw AO value for 0 cm^3/s, -32768..32767 */
    double ao_raw_full;                        /* raw AO value for ao_flow_full_cm3s */
    double ao_flow_full_cm3s;                  /* > 0 */
    double pump_lag_s;                         /* >= 0: nominal pump lag of the flow estimate */
    double period_s;                           /* > 0: control period (the estimate's step) */
    void (*log)(void *user, const char *line); /* may be NULL */
    void *log_user;
} canopen_master_config_t;

typedef enum {
    CANOPEN_MASTER_OK = 0,
    CANOPEN_MASTER_ERR_CONFIG, /* a value out of range or a COB-ID collision; err names the key */
} canopen_master_status_t;

/* Where the module is. */
typedef enum {
    CANOPEN_MASTER_RESETTING = 0, /* reset sent, waiting for boot-up (or boot_wait_us) */
    CANOPEN_MASTER_CONFIGURING,   /* SDO downloads in progress */
    CANOPEN_MASTER_OPERATIONAL,   /* started: PDOs flow */
    CANOPEN_MASTER_LOST,          /* heartbeat lost while operational: waiting for it to come back */
    CANOPEN_MASTER_FAILED,        /* configuration failed: retry at retry_us */
} canopen_master_state_t;

/* What a received frame meant. */
typedef enum {
    CANOPEN_INPUT_NONE = 0,  /* nothing for the controller (SDO answers, a frame in the wrong state) */
    CANOPEN_INPUT_PDO,       /* levels, switches and the pump feedback of one SYNC */
    CANOPEN_INPUT_BAD_PDO,   /* a TPDO of the wrong length: an error on every stream it carries */
    CANOPEN_INPUT_HEARTBEAT, /* the module's heartbeat (every supervised node's) */
    CANOPEN_INPUT_EMCY,      /* logged by the master; nothing to do for the supervisor */
} canopen_input_kind_t;

typedef struct {
    canopen_input_kind_t kind;
    /* PDO */
    int16_t raw[2];
    double current_ma[2];
    double level_cm[2];      /* calibrated, held at the 4 / 20 mA value outside the range, within 0..50 */
    uint8_t level_flags[2];  /* RIG_LEVEL_* bits (UnderRange, OverRange, SensorFault) */
    uint8_t switch_state[2]; /* RIG_SWITCH_HEALTHY or RIG_SWITCH_TRIPPED */
    double flow_cm3s;        /* the command through the nominal lag (not measured) */
    uint8_t pump_state;      /* RIG_PUMP_RUNNING when the estimate is above 0, else RIG_PUMP_STOPPED */
    uint8_t sync_echo;       /* counter of the last SYNC sent */
    /* HEARTBEAT */
    uint8_t nmt_state;
    bool fault; /* the module's last EMCY had a non-zero error register */
    /* EMCY */
    uint16_t emcy_code;
    uint8_t error_register;
} canopen_input_t;

typedef struct {
    uint64_t sdo_writes; /* confirmed */
    uint64_t sdo_aborts; /* abort answers */
    uint64_t sdo_timeouts;
    uint64_t configurations;   /* completed (module started) */
    uint64_t resets;           /* NMT resets sent */
    uint64_t heartbeat_losses; /* the master's own detection */
    uint64_t tpdos;            /* used */
    uint64_t tpdos_ignored;    /* outside OPERATIONAL */
    uint64_t bad_frames;       /* wrong DLC (TPDO, SDO, heartbeat, EMCY) */
    uint64_t emcys;
    uint64_t tx_dropped; /* queue full */
    uint32_t last_abort_code;
} canopen_master_stats_t;

/* One expedited SDO download of the start-up sequence. */
typedef struct {
    uint16_t index;
    uint8_t sub;
    uint8_t size; /* 1, 2 or 4 bytes */
    uint32_t value;
} canopen_sdo_write_t;

typedef struct {
    canopen_master_config_t cfg;
    canopen_master_state_t state;
    uint64_t state_since_us;
    uint64_t now_us;
    canopen_sdo_write_t sdo[CANOPEN_MASTER_SDO_MAX];
    size_t n_sdo;
    size_t sdo_next;  /* index of the write in flight (CONFIGURING) */
    bool sdo_pending; /* a request is in flight */
    uint64_t sdo_sent_us;
    bool have_heartbeat;
    uint64_t heartbeat_us; /* last heartbeat */
    uint8_t error_register;
    uint8_t sync_counter;
    double q_cmd_cm3s; /* last command */
    double q_est_cm3s; /* through the lag */
    struct can_frame txq[CANOPEN_MASTER_TXQ];
    size_t tx_head, tx_len;
    canopen_master_stats_t stats;
} canopen_master_t;

/* Fixed text of a status. Never NULL. */
const char *canopen_master_strerror(canopen_master_status_t status);

/* Text of a CiA 301 SDO abort code ("object does not exist in the object dictionary", ...); never NULL
 * ("unknown abort code" for one it does not know). */
const char *canopen_sdo_abort_text(uint32_t code);

/* Name of a master state ("RESETTING", ...). Never NULL. */
const char *canopen_master_state_name(canopen_master_state_t state);

/* Whether node_id's COB-IDs (EMCY, TPDO1, RPDO1, SDO both ways, heartbeat) are free of every frame of
 * protocol/tank_rig.dbc; node_id must be 1..127. On failure err (may be NULL) names the key
 * cia401.node_id, the colliding COB-ID and frame (e.g. EMCY 0x090 = LEVEL_SWITCH for node 16). */
canopen_master_status_t canopen_master_check_node_id(unsigned node_id, tank_error_t *err);

/* Checks every value of cfg (node id as canopen_master_check_node_id, heartbeat below its timeout, a
 * consumer time of 0 or at least CANOPEN_CONSUMER_PERIODS of our heartbeat periods, calibrations with two
 * distinct points, times > 0); err names the [cia401] key. */
canopen_master_status_t canopen_master_check_config(const canopen_master_config_t *cfg, tank_error_t *err);

/* The start-up SDO writes for cfg (heartbeat producer, TPDO1/RPDO1 communication and mapping,
 * synchronous transmission, AO error value, heartbeat consumer); returns their number (<= cap). */
size_t canopen_master_sdo_sequence(const canopen_master_config_t *cfg, canopen_sdo_write_t *out, size_t cap);

/* Checks cfg and starts: queues the NMT reset communication (RESETTING). now_us: controller time. */
canopen_master_status_t canopen_master_init(canopen_master_t *self, const canopen_master_config_t *cfg,
                                            uint64_t now_us, tank_error_t *err);

/* True for the COB-IDs the master receives (its module's EMCY, TPDO1, SDO answer, heartbeat). */
bool canopen_master_owns(const canopen_master_t *self, canid_t id);

/* Writes the COB-IDs canopen_master_owns accepts (4); returns their number (<= cap). */
size_t canopen_master_rx_ids(const canopen_master_t *self, canid_t *ids, size_t cap);

/* A received frame at controller time now_us; *out says what it meant for the controller. May queue
 * frames (the next SDO request, an NMT start or reset). */
void canopen_master_on_frame(canopen_master_t *self, const struct can_frame *frame, uint64_t now_us,
                             canopen_input_t *out);

/* Once per period before the step: timeouts (boot wait, SDO, heartbeat, retry). May queue frames. */
void canopen_master_tick(canopen_master_t *self, uint64_t now_us);

/* The period's pump command (cm^3/s; enable off or a non-finite value sends 0): queues RPDO1 while the
 * module is OPERATIONAL (0 flow while it is LOST) and advances the flow estimate. */
void canopen_master_output(canopen_master_t *self, double flow_cm3s, bool enable);

/* The SYNC just sent (its counter is the echo of the next TPDO). */
void canopen_master_on_sync(canopen_master_t *self, uint8_t counter);

/* Takes the oldest queued frame; false when the queue is empty. */
bool canopen_master_pop(canopen_master_t *self, struct can_frame *out);

/* Raw AO value of a flow (cm^3/s) by the output calibration, rounded and held to -32768..32767. */
int16_t canopen_master_flow_to_raw(const canopen_master_config_t *cfg, double flow_cm3s);

/* Current (mA) of a raw AI value by the input calibration. */
double canopen_master_raw_to_ma(const canopen_master_config_t *cfg, int16_t raw);

/* Level (cm, within 0..50) and RIG_LEVEL_* flags of sensor (0, 1) at current_ma, NE 43 applied. */
double canopen_master_ma_to_level(const canopen_master_config_t *cfg, int sensor, double current_ma,
                                  uint8_t *flags);

static inline canopen_master_state_t canopen_master_state(const canopen_master_t *self)
{
    return self->state;
}

static inline const canopen_master_stats_t *canopen_master_stats(const canopen_master_t *self)
{
    return &self->stats;
}

#endif
