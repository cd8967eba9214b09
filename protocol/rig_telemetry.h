/*
 * Bus statistics for telemetry: fills a tankhil_bus_stats_t (LCM channel TANK_BUS_STATS) from the counters of
 * can_bus_t, rig_rx_t and rig_tx_state_t, without allocating. The LCM struct points into the
 * rig_telemetry_t that holds it (stream array, strings), so publish it before the next fill and do not copy
 * the struct while the LCM message is in use.
 */
#ifndef TANK_RIG_TELEMETRY_H
#define TANK_RIG_TELEMETRY_H

#include <net/if.h>
#include <stdint.h>

#include "can_bus.h"
#include "rig.h"
#include "rig_rx.h"
#include "tankhil_bus_stats_t.h"

/* Every DBC frame once as received and once as sent. */
#define RIG_TELEMETRY_MAX_STREAMS (2u * RIG_NUM_FRAMES)
#define RIG_TELEMETRY_NAME_LEN 32u

typedef struct {
    tankhil_bus_stats_t msg; /* publish this */
    tankhil_bus_stream_t streams[RIG_TELEMETRY_MAX_STREAMS];
    char names[RIG_TELEMETRY_MAX_STREAMS][RIG_TELEMETRY_NAME_LEN];
    char node[RIG_TELEMETRY_NAME_LEN];
    char iface[IFNAMSIZ];
} rig_telemetry_t;

/* Fills self->msg: utime (us), node ("CONTROLLER", "PLANT"; truncated to 31 characters), iface, the bus
 * counters (bus may be NULL: zeros), one stream per configured receive stream of rx (rx = true) and one per
 * frame that tx sent at least once or dropped (rx = false). rx and tx may be NULL. */
void rig_telemetry_fill(rig_telemetry_t *self, int64_t utime_us, const char *node, const char *iface,
                        const can_bus_stats_t *bus, const rig_rx_t *rx, const rig_tx_state_t *tx);

#endif
