/*
 * supervisor_fixture: the supervisor configuration of the supervisor-level unit tests (test_supervisor,
 * test_vendor_io), so that they watch with the same limits: 10 ms periods, level and pump feedback
 * timeouts of 100 ms, the switch's of 200 ms, heartbeats of 350 ms, high-high at 28 cm, a 1 s pump lag.
 * A test that needs other limits changes its copy.
 *
 * Test support only (no process uses it); pure, no state.
 */
#ifndef SUPERVISOR_FIXTURE_H
#define SUPERVISOR_FIXTURE_H

#include "supervisor.h"

/* The tests' configuration (supervisor_init accepts it). */
supervisor_config_t supervisor_fixture_config(void);

#endif
