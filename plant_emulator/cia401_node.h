/*
 * cia401_node: the emulated rig as one CANopen CiA 401 I/O module (tank-plant with rig.profile = cia401;
 * docs/real-rig.md, "CANopen CiA 401 I/O module").
 *
 * The module's inputs are the two 4-20 mA level transmitters (analogue inputs 0x6401 sub 1 and 2, INTEGER16
 * raw values by the two points ai_raw_4ma / ai_raw_20ma) and the two high-high float switches (digital
 * input byte 0x6000 sub 1: bit 0 tank 1, bit 1 tank 2; 1 = contact closed = healthy); its output is the
 * pump drive's flow reference (analogue output 0x6411 sub 1, by ao_raw_zero / ao_raw_full /
 * ao_flow_full_cm3s). As a CiA 301 slave it has:
 *   NMT        boot-up message at power-on and after a reset (then PRE-OPERATIONAL); start, stop,
 *              pre-operational, reset node (every object to its power-on value, output 0), reset
 *              communication (0x1000..0x1FFF to their power-on values);
 *   SDO server expedited download and upload of the objects below; anything else is aborted with its
 *              CiA 301 code (object does not exist, sub-index does not exist, length does not match,
 *              cannot be mapped, invalid value, not in this device state);
 *   TPDO1      synchronous (transmission type 1..240: every n-th SYNC; 0 is taken as every SYNC) with the
 *              mapping written to 0x1A00 (only 0x6401 sub 1/2 16 bit and 0x6000 sub 1 8 bit can be mapped);
 *   RPDO1      with the mapping of 0x1600 (only 0x6411 sub 1 16 bit); synchronous types take effect at the
 *              next SYNC, 254/255 at once;
 *   heartbeat  producer (0x1017) and a consumer of one master (0x1016 sub 1): when the master's heartbeat
 *              stops for longer than its time, the output goes to its error value (0x6443 sub 1 = 1: the
 *              value of 0x6444 sub 1) and an EMCY 0x8130 goes out;
 *   EMCY       0x8130 (heartbeat consumer), 0x5000 with the channel bits in byte 3 for an input whose
 *              current is a NAMUR NE 43 failure (< 3.6 or > 21 mA), 0x0000 when all clear.
 * Objects (power-on values): 0x1000 device type 0x000D0191 (CiA 401: DI, AI, AO), 0x1001 error register,
 * 0x1016 sub 1 = 0, 0x1017 = 0, 0x1018 identity (read only) sub 1 vendor id CIA401_NODE_VENDOR_ID, sub 2
 * product code CIA401_NODE_PRODUCT_CODE, sub 3 revision CIA401_NODE_REVISION, sub 4 serial number
 * CIA401_NODE_SERIAL_BASE + node id, 0x1400/0x1800 sub 1 = 0x200/0x180 + node (valid), sub 2
 * = 255, 0x1600/0x1A00 empty, 0x6000 sub 1, 0x6401 sub 1/2, 0x6411 sub 1 = raw of 0 flow, 0x6443 sub 1 = 1,
 * 0x6444 sub 1 = raw of 0 flow.
 *
 * Pure and deterministic: no I/O, no clock, no allocation; times are plant time in us. Frames to send are
 * queued (cia401_node_pop). The caller owns the cia401_node_t.
 */
#ifndef TANK_CIA401_NODE_H
#define TANK_CIA401_NODE_H

#include <linux/can.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* The emulated module's identity object 0x1018 (what `hil commission` reads with an SDO upload). The vendor
 * id is not one CiA assigned: an emulator must not pretend to be a real vendor's product. */
#define CIA401_NODE_VENDOR_ID 0x00000000u
#define CIA401_NODE_PRODUCT_CODE 0x00000191u /* 401 */
#define CIA401_NODE_REVISION 0x00010000u     /* major 1, minor 0 */
#define CIA401_NODE_SERIAL_BASE 0x54480000u  /* "TH" followed by the node id */

#define CIA401_NODE_MAP_MAX 8u
#define CIA401_NODE_TXQ 16u

typedef struct {
    uint8_t node_id;                 /* 1..127 */
    double ai_raw_4ma, ai_raw_20ma;  /* raw AI values at 4 and 20 mA (distinct) */
    double ao_raw_zero, ao_raw_full; /* raw AO values at 0 flow and at ao_flow_full_cm3s (distinct) */
    double ao_flow_full_cm3s;        /* > 0 */
} cia401_node_config_t;

typedef enum {
    CIA401_NODE_OK = 0,
    CIA401_NODE_ERR_CONFIG, /* node id not 1..127, equal calibration points, flow not > 0 */
} cia401_node_status_t;

/* What a received frame was for the runner. */
typedef enum {
    CIA401_NODE_FRAME_OTHER = 0, /* handled (or ignored) by the node */
    CIA401_NODE_FRAME_SYNC,      /* a SYNC: the runner advances (lockstep), then calls cia401_node_sync */
} cia401_node_frame_t;

typedef struct {
    uint64_t sdo_writes, sdo_reads, sdo_aborts;
    uint64_t nmt_commands;
    uint64_t tpdos, rpdos;
    uint64_t consumer_timeouts;
    uint64_t tx_dropped;
    uint32_t last_abort_code;
} cia401_node_stats_t;

typedef struct {
    uint32_t cob;  /* sub 1 */
    uint8_t type;  /* sub 2 */
    uint8_t count; /* mapping sub 0 */
    uint32_t map[CIA401_NODE_MAP_MAX];
} cia401_node_pdo_t;

typedef struct {
    cia401_node_config_t cfg;
    uint8_t nmt_state; /* CiA 301 heartbeat values: 0x7F pre-operational, 0x05 operational, 0x04 stopped */
    uint16_t heartbeat_ms;
    uint64_t next_heartbeat_us;
    uint32_t consumer; /* 0x1016 sub 1: node << 16 | ms */
    bool consumer_seen;
    uint64_t consumer_last_us;
    bool consumer_timed_out;
    cia401_node_pdo_t tpdo, rpdo;
    uint8_t ao_error_mode;
    int32_t ao_error_value;
    int16_t ai[2];
    uint8_t di;
    int16_t ao;
    bool ao_pending; /* a synchronous RPDO waits for the next SYNC */
    int16_t ao_next;
    uint8_t sync_seen;     /* SYNCs since the last TPDO */
    uint8_t failed_inputs; /* bit per channel: NE 43 failure current */
    uint8_t error_register;
    uint64_t now_us;
    struct can_frame txq[CIA401_NODE_TXQ];
    size_t tx_head, tx_len;
    cia401_node_stats_t stats;
} cia401_node_t;

cia401_node_status_t cia401_node_init(cia401_node_t *self, const cia401_node_config_t *cfg);

/* Power-on at plant time now_us: every object to its power-on value, boot-up message, PRE-OPERATIONAL. */
void cia401_node_boot(cia401_node_t *self, uint64_t now_us);

/* A received frame (NMT, SDO request, RPDO1, the consumed heartbeat, SYNC) at plant time now_us. */
cia401_node_frame_t cia401_node_on_frame(cia401_node_t *self, const struct can_frame *frame, uint64_t now_us);

/* The inputs at this instant: loop currents in mA (NE 43 failures raise the EMCY) and the digital byte. */
void cia401_node_set_inputs(cia401_node_t *self, const double current_ma[2], uint8_t di);

/* Heartbeat when due, the consumer's timeout. Once per plant instant. */
void cia401_node_tick(cia401_node_t *self, uint64_t now_us);

/* After a SYNC (and the plant's step on it): TPDO1 when due. */
void cia401_node_sync(cia401_node_t *self);

/* A pending synchronous RPDO takes effect (call on SYNC, before the plant steps). */
void cia401_node_apply_sync_output(cia401_node_t *self);

/* The flow (cm^3/s, >= 0) the analogue output stands for now. */
double cia401_node_flow_cm3s(const cia401_node_t *self);

/* Raw AI value of a current by the input calibration, rounded and held to -32768..32767. */
int16_t cia401_node_raw_of_ma(const cia401_node_config_t *cfg, double current_ma);

bool cia401_node_pop(cia401_node_t *self, struct can_frame *out);

/* The CAN IDs the module receives (NMT, SYNC, RPDO1, SDO request, the master's heartbeat); <= cap written,
 * returns 5. master_node: the node whose heartbeat it may consume. */
size_t cia401_node_rx_ids(uint8_t node_id, uint8_t master_node, canid_t *ids, size_t cap);

#endif
