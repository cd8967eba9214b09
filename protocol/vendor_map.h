/*
 * vendor_map: our rig signals on a user's own DBC (rig.profile = vendor; docs/real-rig.md "A vendor DBC").
 * The [vendor] section `scripts/hil vendor-map` writes gives one signal_codec layout per rig signal; the
 * controller (controller/vendor_io.h) and the emulator (plant_emulator/vendor_node.h) read the same keys
 * into a vendor_map_t, checked here once for both.
 *
 * Besides each layout (signal_codec_check) the map must make sense as a whole:
 *   h1, h2, flow_fb, flow_cmd, enable are required; h1_status, h2_status, pump_fault are optional;
 *   flow_cmd and enable are in one message (one pump command frame per period);
 *   a status travels with its value: h1_status in h1's message, h2_status in h2's, pump_fault in flow_fb's;
 *   the pump feedback's message carries no level and is not the command's (it is the period's last frame,
 *   the lockstep echo), and no received message is the command's;
 *   the signals of one message agree on its DLC and cycle time and do not share bits;
 *   no ID is a frame of protocol/tank_rig.dbc (SYNC, LEVEL_SWITCH, the HMI frames stay on the bus);
 *   each status's healthy raw value (`<key>_ok`) fits its bits.
 *
 * Pure: no allocation, no global state.
 */
#ifndef TANK_PROTOCOL_VENDOR_MAP_H
#define TANK_PROTOCOL_VENDOR_MAP_H

#include <stdbool.h>
#include <stdint.h>

#include "signal_codec.h"
#include "tank_error.h"

typedef enum {
    VENDOR_MAP_H1 = 0,     /* level of tank 1, cm */
    VENDOR_MAP_H2,         /* level of tank 2, cm */
    VENDOR_MAP_FLOW_FB,    /* pump flow feedback, cm^3/s */
    VENDOR_MAP_FLOW_CMD,   /* pump flow command, cm^3/s (sent by the controller) */
    VENDOR_MAP_ENABLE,     /* pump enable, 1 = run (sent by the controller) */
    VENDOR_MAP_H1_STATUS,  /* optional: transmitter 1's diagnosis, raw == ok[] is healthy */
    VENDOR_MAP_H2_STATUS,  /* optional */
    VENDOR_MAP_PUMP_FAULT, /* optional: the drive's fault indication, raw == ok[] is healthy */
    VENDOR_MAP_COUNT
} vendor_map_signal_t;

typedef enum {
    VENDOR_MAP_OK = 0,
    VENDOR_MAP_ERR_CONFIG, /* a layout refused, a required key empty, or the map inconsistent (err says) */
} vendor_map_status_t;

typedef struct {
    signal_codec_t sig[VENDOR_MAP_COUNT];
    bool mapped[VENDOR_MAP_COUNT];
    int64_t ok[VENDOR_MAP_COUNT]; /* healthy raw value of the status signals; 0 for the others */
} vendor_map_t;

/* The 11 [vendor] keys of a process's tank_config table (common/tank_config.h, which the includer brings):
 * one generator for the controller's and the emulator's tables, so both read the same keys into the same
 * places. cfg_type is the process's config struct, with a member `vendor` holding
 * char text[VENDOR_MAP_COUNT][SIGNAL_CODEC_TEXT_MAX] and int64_t ok[VENDOR_MAP_COUNT] (vendor_map_signal_t
 * order, the arguments of vendor_map_parse). HELP(key, role) makes a layout key's help text (a string
 * literal) from its key and the signal's role; OK_HELP(key) that of a status's healthy raw value `<key>_ok`.
 * Expands to comma-separated initialisers, no trailing comma. */
#define VENDOR_MAP_TEXT_KEY(cfg_type, signal, name, help_text)                                               \
    {                                                                                                        \
        .section = "vendor", .key = name, .type = TANK_CONFIG_STRING, .unit = "", .default_text = "",        \
        .help = help_text, TANK_CONFIG_FIELD(cfg_type, vendor.text[signal])                                  \
    }
#define VENDOR_MAP_OK_KEY(cfg_type, signal, name, help_text)                                                 \
    {                                                                                                        \
        .section = "vendor", .key = name "_ok", .type = TANK_CONFIG_INT, .min = -2147483648.0,               \
        .max = 4294967295.0, .unit = "", .default_text = "0", .help = help_text,                             \
        TANK_CONFIG_FIELD(cfg_type, vendor.ok[signal])                                                       \
    }
#define VENDOR_MAP_CONFIG_KEYS(cfg_type, HELP, OK_HELP)                                                      \
    VENDOR_MAP_TEXT_KEY(cfg_type, VENDOR_MAP_H1, "h1",                                                       \
                        HELP("h1", "level of tank 1, cm: its place in the vendor's frame (required)")),      \
        VENDOR_MAP_TEXT_KEY(cfg_type, VENDOR_MAP_H2, "h2",                                                   \
                            HELP("h2", "level of tank 2 (the controlled level), cm (required)")),            \
        VENDOR_MAP_TEXT_KEY(                                                                                 \
            cfg_type, VENDOR_MAP_FLOW_FB, "flow_fb",                                                         \
            HELP("flow_fb", "pump flow feedback, cm^3/s, in a message of its own (required)")),              \
        VENDOR_MAP_TEXT_KEY(                                                                                 \
            cfg_type, VENDOR_MAP_FLOW_CMD, "flow_cmd",                                                       \
            HELP("flow_cmd", "pump flow command, cm^3/s, sent by the controller each period (required)")),   \
        VENDOR_MAP_TEXT_KEY(cfg_type, VENDOR_MAP_ENABLE, "enable",                                           \
                            HELP("enable", "pump enable, 1 = run, in flow_cmd's message (required)")),       \
        VENDOR_MAP_TEXT_KEY(cfg_type, VENDOR_MAP_H1_STATUS, "h1_status",                                     \
                            HELP("h1_status",                                                                \
                                 "transmitter 1's diagnosis in h1's message; not h1_status_ok: "             \
                                 "SENSOR1_FAULT (optional)")),                                               \
        VENDOR_MAP_TEXT_KEY(cfg_type, VENDOR_MAP_H2_STATUS, "h2_status",                                     \
                            HELP("h2_status",                                                                \
                                 "transmitter 2's diagnosis in h2's message; not h2_status_ok: "             \
                                 "SENSOR2_FAULT (optional)")),                                               \
        VENDOR_MAP_TEXT_KEY(cfg_type, VENDOR_MAP_PUMP_FAULT, "pump_fault",                                   \
                            HELP("pump_fault", "the drive's fault indication in flow_fb's message; not "     \
                                               "pump_fault_ok: PUMP_FAULT (optional)")),                     \
        VENDOR_MAP_OK_KEY(cfg_type, VENDOR_MAP_H1_STATUS, "h1_status", OK_HELP("h1_status")),                \
        VENDOR_MAP_OK_KEY(cfg_type, VENDOR_MAP_H2_STATUS, "h2_status", OK_HELP("h2_status")),                \
        VENDOR_MAP_OK_KEY(cfg_type, VENDOR_MAP_PUMP_FAULT, "pump_fault", OK_HELP("pump_fault"))

/* Config key of a rig signal ("h1", ..., "pump_fault"); NULL outside the enum. */
const char *vendor_map_key(vendor_map_signal_t signal);

/* Builds the map from the [vendor] texts (text[i]: signal_codec_parse's format; "" = not mapped) and the
 * healthy raw values ok[i] (read for the status signals only). On failure err names the key
 * ("vendor.h1: ...", "vendor.enable: ...") and what is allowed; *out is then unspecified. */
vendor_map_status_t vendor_map_parse(const char *const text[VENDOR_MAP_COUNT],
                                     const int64_t ok[VENDOR_MAP_COUNT], vendor_map_t *out,
                                     tank_error_t *err);

/* Whether a decoded status raw value is the healthy one (true when the status is not mapped). */
bool vendor_map_status_ok(const vendor_map_t *map, vendor_map_signal_t status, int64_t raw);

#endif
