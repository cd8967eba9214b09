/*
 * plant_fake: the fake bus, telemetry sink and clock that drive a plant_runner in process (the plant and
 * FMU runner unit tests), and the controller's frames those tests feed it (SYNC, PUMP_CMD).
 *
 * The bus records every frame sent while `result` is PLANT_BUS_SENT and answers `result` (set it to make
 * sends fail or drop); the truth sink keeps each PLANT_TRUTH message LCM-encoded (byte-for-byte
 * comparisons of two runs) and the last one decoded; the stats sink counts the bus statistics and checks
 * their layout; the clock reads `now_us`, which the test sets.
 *
 * Test support only (no process uses it): failures are CMocka failures of the test that calls (a full
 * record, a refused start). No global state and no allocation: the caller owns the plant_fake_t (large:
 * static storage, not the stack), and it outlives the runner it is given to.
 */
#ifndef PLANT_FAKE_H
#define PLANT_FAKE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "plant_runner.h"

#define PLANT_FAKE_MAX_FRAMES 40000u
#define PLANT_FAKE_MAX_TRUTH 4000u
#define PLANT_FAKE_TRUTH_BYTES 512u

typedef struct {
    struct can_frame frames[PLANT_FAKE_MAX_FRAMES];
    size_t n_frames;
    unsigned char truth[PLANT_FAKE_MAX_TRUTH][PLANT_FAKE_TRUTH_BYTES]; /* LCM encoding, truth_len bytes */
    int truth_len[PLANT_FAKE_MAX_TRUTH];
    tankhil_plant_truth_t last_truth;
    size_t n_truth;
    size_t n_stats;
    plant_bus_result_t result; /* what send answers; PLANT_BUS_SENT (0) after plant_fake_start */
    uint64_t now_us;           /* fake clock */
} plant_fake_t;

/* tank-plant's defaults in time mode `mode`, started at the operating point (13.6 cm, 9 cm) with sensors
 * without noise: the base of the runner tests' configurations. */
void plant_fake_config(plant_config_t *cfg, plant_time_mode_t mode);

/* The runner configuration with f as bus (no counters), telemetry (truth and stats) and clock, on cfg and
 * events (NULL for none); f is not emptied. A test that leaves a part out clears it in the copy. */
plant_runner_config_t plant_fake_runner_config(plant_fake_t *f, const plant_config_t *cfg,
                                               tank_config_events_t *events);

/* Empties f, then plant_runner_init and plant_runner_start of r on cfg with f as bus, telemetry and clock
 * (events: NULL for none). A refusal fails the test with err's message; err is the caller's record the
 * runner's calls fill. */
void plant_fake_start(plant_runner_t *r, plant_fake_t *f, const plant_config_t *cfg,
                      tank_config_events_t *events, tank_error_t *err);

/* A SYNC with counter n (0x080, DLC 1), as the controller sends it. */
struct can_frame plant_fake_sync(uint8_t n);

/* The controller's PUMP_CMD (AUTO mode) for flow_cm3s, E2E-protected by tx (the caller's sender state). */
struct can_frame plant_fake_cmd(rig_tx_state_t *tx, double flow_cm3s, bool enable);

#endif
