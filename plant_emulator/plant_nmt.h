/*
 * plant_nmt: NMT state and heartbeat schedule of one emulated node (PUMP, LEVEL1, LEVEL2).
 *
 * CANopen-style start-up without an NMT master: the node sends its boot-up heartbeat (state BOOT) at plant
 * time 0, is PRE_OPERATIONAL until preop_s, then OPERATIONAL. A node sends its process data (LEVEL frames,
 * following PUMP_CMD) only while OPERATIONAL. Heartbeats go out at t = 0, every heartbeat_s after, and at
 * once when the NMT state changes (as CANopen stacks do, so that a slow heartbeat, the DBC's 500 ms, does
 * not delay the master's start by a whole cycle), each carrying the state and a fault flag. A silent node (a
 * sensor in DROPOUT: unplugged cable) sends no heartbeat; its schedule keeps running, so heartbeats resume on
 * the grid when it comes back.
 *
 * Pure: no allocation, no I/O, no global state.
 */
#ifndef TANK_PLANT_NMT_H
#define TANK_PLANT_NMT_H

#include <stdbool.h>
#include <stdint.h>

/* Values of the HEARTBEAT frame's state signal (CANopen NMT). */
typedef enum {
    PLANT_NMT_BOOT = 0,
    PLANT_NMT_STOPPED = 4,
    PLANT_NMT_OPERATIONAL = 5,
    PLANT_NMT_PRE_OPERATIONAL = 127,
} plant_nmt_state_t;

typedef enum {
    PLANT_NMT_OK = 0,
    PLANT_NMT_ERR_HEARTBEAT, /* heartbeat_s not in [0.001, 60] s */
    PLANT_NMT_ERR_PREOP,     /* preop_s not in [0, 60] s */
} plant_nmt_status_t;

typedef struct {
    double heartbeat_s; /* heartbeat period, [0.001, 60] s (the DBC's GenMsgCycleTime: 0.5 s) */
    double preop_s;     /* time spent PRE_OPERATIONAL after boot, [0, 60] s */
} plant_nmt_config_t;

typedef struct {
    plant_nmt_config_t cfg;
    uint64_t heartbeat_us;
    uint64_t preop_us;
    uint64_t next_heartbeat_us;
    bool booted;                 /* the boot-up heartbeat is behind us */
    plant_nmt_state_t last_sent; /* state of the last heartbeat produced (silent or not) */
} plant_nmt_t;

plant_nmt_status_t plant_nmt_init(plant_nmt_t *self, const plant_nmt_config_t *cfg);

/* The NMT state at plant time now_us (BOOT until the boot-up heartbeat was produced). */
plant_nmt_state_t plant_nmt_state(const plant_nmt_t *self, uint64_t now_us);

/* Call once per plant step. Returns true when a heartbeat is due now (its cycle, or a state change since the
 * last one) and the node is not silent; then *state is the state to send. A silent node's due heartbeats
 * are skipped, not delayed. */
bool plant_nmt_heartbeat_due(plant_nmt_t *self, uint64_t now_us, bool silent, plant_nmt_state_t *state);

const char *plant_nmt_strerror(plant_nmt_status_t status);

#endif
