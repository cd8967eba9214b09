#include "rig.h"

#include <string.h>

#include "tank_rig.h"
#include "tank_rig_allowed.h"

const char *rig_strerror(rig_status_t status)
{
    switch (status) {
    case RIG_OK:
        return "ok";
    case RIG_ERR_NULL:
        return "a required argument is NULL";
    case RIG_ERR_UNKNOWN_ID:
        return "CAN ID not in tank_rig.dbc (or an extended, remote or error frame)";
    case RIG_ERR_NOT_SUBSCRIBED:
        return "frame of tank_rig.dbc that this receiver is not configured for";
    case RIG_ERR_DLC:
        return "DLC differs from the frame's length in tank_rig.dbc";
    case RIG_ERR_CRC:
        return "E2E CRC mismatch (corrupted frame or wrong data ID)";
    case RIG_ERR_RANGE:
        return "signal value outside its range or value table in tank_rig.dbc";
    case RIG_ERR_KIND:
        return "no frame in tank_rig.dbc for this message kind and sender node";
    case RIG_ERR_CONFIG:
        return "receiver configuration: stream ID not in tank_rig.dbc, duplicate, or too many streams";
    case RIG_STATUS_COUNT:
        break;
    }
    return "unknown rig status";
}

const char *rig_node_name(rig_node_t node)
{
    switch (node) {
    case RIG_NODE_CONTROLLER:
        return "CONTROLLER";
    case RIG_NODE_PUMP:
        return "PUMP";
    case RIG_NODE_LEVEL1:
        return "LEVEL1";
    case RIG_NODE_LEVEL2:
        return "LEVEL2";
    case RIG_NODE_HMI:
        return "HMI";
    case RIG_NODE_SWITCH:
        return "SWITCH";
    case RIG_NODE_NONE:
        break;
    }
    return "?";
}

/* ---- encode ---- */

/* RIG_ERR_RANGE with "FRAME.Signal = value: ...; allowed: <from the DBC>" in err. */
static rig_status_t range_error(tank_error_t *err, const rig_msg_t *msg, const char *signal, double value,
                                const char *allowed)
{
    const rig_frame_info_t *info = rig_frame_info(rig_can_id(msg->kind, msg->node));
    tank_error_set(err, "%s.%s = %.10g: outside its range or value table in tank_rig.dbc; allowed: %s",
                   info != NULL ? info->name : "?", signal, value, allowed);
    return RIG_ERR_RANGE;
}

/* RIG_ERR_RANGE for a flags byte with bits that no signal of the frame carries. */
static rig_status_t flags_error(tank_error_t *err, const rig_msg_t *msg, const char *signal, unsigned value,
                                unsigned mask)
{
    const rig_frame_info_t *info = rig_frame_info(rig_can_id(msg->kind, msg->node));
    tank_error_set(
        err, "%s.%s: flags 0x%02X have bits that no signal of the frame carries; allowed: bits of 0x%02X",
        info != NULL ? info->name : "?", signal, value, mask);
    return RIG_ERR_RANGE;
}

/* Physical value -> raw, refusing what cantools' encoder would wrap (NaN fails the range check too). */
#define ENC_PHYS(M, S, NAME, dst, value)                                                                     \
    do {                                                                                                     \
        if (!tank_rig_##M##_##S##_is_in_phys_range(value)) {                                                 \
            return range_error(err, msg, NAME, (value), TANK_RIG_ALLOWED_##M##_##S);                         \
        }                                                                                                    \
        (dst) = tank_rig_##M##_##S##_encode(value);                                                          \
    } while (0)

/* Integer/enum value -> raw; checked against the raw DBC range before the narrowing cast. */
#define ENC_INT(M, S, NAME, dst, value, type)                                                                \
    do {                                                                                                     \
        const long long enc_v_ = (long long)(value);                                                         \
        if (enc_v_ < 0 || (unsigned long long)enc_v_ > (unsigned long long)(type) ~(type)0 ||                \
            !tank_rig_##M##_##S##_is_in_range((type)enc_v_)) {                                               \
            return range_error(err, msg, NAME, (double)enc_v_, TANK_RIG_ALLOWED_##M##_##S);                  \
        }                                                                                                    \
        (dst) = (type)enc_v_;                                                                                \
    } while (0)

/* Decode: a raw value outside its DBC range or value table is RIG_ERR_RANGE naming the signal. */
#define DEC_CHECK(ok, NAME)                                                                                  \
    do {                                                                                                     \
        if (!(ok)) {                                                                                         \
            out->bad_signal = (NAME);                                                                        \
            return RIG_ERR_RANGE;                                                                            \
        }                                                                                                    \
    } while (0)

#define PACK(M, U, data, src)                                                                                \
    (tank_rig_##M##_pack((data), (src), 8u) == (int)TANK_RIG_##U##_LENGTH ? RIG_OK : RIG_ERR_DLC)

static bool nmt_state_valid(long long state)
{
    return state == RIG_NMT_BOOT || state == RIG_NMT_STOPPED || state == RIG_NMT_OPERATIONAL ||
           state == RIG_NMT_PRE_OPERATIONAL;
}

#define DEFINE_EMCY_CODEC(M, U)                                                                              \
    static rig_status_t pack_##M(const rig_msg_t *msg, uint8_t *data, tank_error_t *err)                     \
    {                                                                                                        \
        struct tank_rig_##M##_t s;                                                                           \
        memset(&s, 0, sizeof s);                                                                             \
        ENC_INT(M, severity, TANK_RIG_##U##_SEVERITY_NAME, s.severity, msg->emcy.severity, uint8_t);         \
        ENC_INT(M, node, TANK_RIG_##U##_NODE_NAME, s.node, msg->node, uint8_t);                              \
        ENC_INT(M, error_code, TANK_RIG_##U##_ERROR_CODE_NAME, s.error_code, msg->emcy.code, uint16_t);      \
        if (msg->emcy.info > RIG_EMCY_INFO_MAX) {                                                            \
            return range_error(err, msg, TANK_RIG_##U##_INFO_NAME, (double)msg->emcy.info,                   \
                               TANK_RIG_ALLOWED_##M##_info);                                                 \
        }                                                                                                    \
        s.info = msg->emcy.info;                                                                             \
        return PACK(M, U, data, &s);                                                                         \
    }                                                                                                        \
    static rig_status_t unpack_##M(const uint8_t *data, rig_msg_t *out)                                      \
    {                                                                                                        \
        struct tank_rig_##M##_t s;                                                                           \
        if (tank_rig_##M##_unpack(&s, data, TANK_RIG_##U##_LENGTH) != 0) {                                   \
            return RIG_ERR_DLC;                                                                              \
        }                                                                                                    \
        DEC_CHECK(tank_rig_##M##_counter_is_in_range(s.counter), TANK_RIG_##U##_COUNTER_NAME);               \
        DEC_CHECK(tank_rig_##M##_severity_is_in_range(s.severity), TANK_RIG_##U##_SEVERITY_NAME);            \
        DEC_CHECK(s.node == (uint8_t)out->node, TANK_RIG_##U##_NODE_NAME);                                   \
        out->emcy.severity = (rig_severity_t)s.severity;                                                     \
        out->emcy.code = s.error_code;                                                                       \
        out->emcy.info = s.info;                                                                             \
        return RIG_OK;                                                                                       \
    }

#define DEFINE_HEARTBEAT_CODEC(M, U)                                                                         \
    static rig_status_t pack_##M(const rig_msg_t *msg, uint8_t *data, tank_error_t *err)                     \
    {                                                                                                        \
        struct tank_rig_##M##_t s;                                                                           \
        memset(&s, 0, sizeof s);                                                                             \
        if (!nmt_state_valid((long long)msg->heartbeat.state)) {                                             \
            return range_error(err, msg, TANK_RIG_##U##_STATE_NAME, (double)msg->heartbeat.state,            \
                               TANK_RIG_ALLOWED_##M##_state);                                                \
        }                                                                                                    \
        s.state = (uint8_t)msg->heartbeat.state;                                                             \
        s.fault = msg->heartbeat.fault ? 1u : 0u;                                                            \
        return PACK(M, U, data, &s);                                                                         \
    }                                                                                                        \
    static rig_status_t unpack_##M(const uint8_t *data, rig_msg_t *out)                                      \
    {                                                                                                        \
        struct tank_rig_##M##_t s;                                                                           \
        if (tank_rig_##M##_unpack(&s, data, TANK_RIG_##U##_LENGTH) != 0) {                                   \
            return RIG_ERR_DLC;                                                                              \
        }                                                                                                    \
        DEC_CHECK(nmt_state_valid(s.state), TANK_RIG_##U##_STATE_NAME);                                      \
        out->heartbeat.state = (rig_nmt_state_t)s.state;                                                     \
        out->heartbeat.fault = s.fault != 0u;                                                                \
        return RIG_OK;                                                                                       \
    }

#define DEFINE_LEVEL_CODEC(M, U)                                                                             \
    static rig_status_t pack_##M(const rig_msg_t *msg, uint8_t *data, tank_error_t *err)                     \
    {                                                                                                        \
        struct tank_rig_##M##_t s;                                                                           \
        memset(&s, 0, sizeof s);                                                                             \
        if ((msg->level.status & (uint8_t)~RIG_LEVEL_STATUS_MASK) != 0u) {                                   \
            return flags_error(err, msg, TANK_RIG_##U##_SENSOR_FAULT_NAME, msg->level.status,                \
                               RIG_LEVEL_STATUS_MASK);                                                       \
        }                                                                                                    \
        ENC_PHYS(M, level, TANK_RIG_##U##_LEVEL_NAME, s.level, msg->level.level_cm);                         \
        s.under_range = (msg->level.status & RIG_LEVEL_UNDER_RANGE) != 0u;                                   \
        s.over_range = (msg->level.status & RIG_LEVEL_OVER_RANGE) != 0u;                                     \
        s.sensor_fault = (msg->level.status & RIG_LEVEL_SENSOR_FAULT) != 0u;                                 \
        s.not_ready = (msg->level.status & RIG_LEVEL_NOT_READY) != 0u;                                       \
        return PACK(M, U, data, &s);                                                                         \
    }                                                                                                        \
    static rig_status_t unpack_##M(const uint8_t *data, rig_msg_t *out)                                      \
    {                                                                                                        \
        struct tank_rig_##M##_t s;                                                                           \
        if (tank_rig_##M##_unpack(&s, data, TANK_RIG_##U##_LENGTH) != 0) {                                   \
            return RIG_ERR_DLC;                                                                              \
        }                                                                                                    \
        DEC_CHECK(tank_rig_##M##_counter_is_in_range(s.counter), TANK_RIG_##U##_COUNTER_NAME);               \
        DEC_CHECK(tank_rig_##M##_level_is_in_range(s.level), TANK_RIG_##U##_LEVEL_NAME);                     \
        out->level.level_cm = tank_rig_##M##_level_decode(s.level);                                          \
        out->level.status = (uint8_t)((s.under_range ? RIG_LEVEL_UNDER_RANGE : 0u) |                         \
                                      (s.over_range ? RIG_LEVEL_OVER_RANGE : 0u) |                           \
                                      (s.sensor_fault ? RIG_LEVEL_SENSOR_FAULT : 0u) |                       \
                                      (s.not_ready ? RIG_LEVEL_NOT_READY : 0u));                             \
        return RIG_OK;                                                                                       \
    }

#define DEFINE_NODE_INFO_CODEC(M, U)                                                                         \
    static rig_status_t pack_##M(const rig_msg_t *msg, uint8_t *data, tank_error_t *err)                     \
    {                                                                                                        \
        struct tank_rig_##M##_t s;                                                                           \
        memset(&s, 0, sizeof s);                                                                             \
        ENC_INT(M, node, TANK_RIG_##U##_NODE_NAME, s.node, msg->node, uint8_t);                              \
        s.protocol_major = msg->node_info.protocol_major;                                                    \
        s.protocol_minor = msg->node_info.protocol_minor;                                                    \
        s.layout_hash = msg->node_info.layout_hash;                                                          \
        return PACK(M, U, data, &s);                                                                         \
    }                                                                                                        \
    static rig_status_t unpack_##M(const uint8_t *data, rig_msg_t *out)                                      \
    {                                                                                                        \
        struct tank_rig_##M##_t s;                                                                           \
        if (tank_rig_##M##_unpack(&s, data, TANK_RIG_##U##_LENGTH) != 0) {                                   \
            return RIG_ERR_DLC;                                                                              \
        }                                                                                                    \
        DEC_CHECK(tank_rig_##M##_counter_is_in_range(s.counter), TANK_RIG_##U##_COUNTER_NAME);               \
        DEC_CHECK(s.node == (uint8_t)out->node, TANK_RIG_##U##_NODE_NAME);                                   \
        out->node_info.protocol_major = s.protocol_major;                                                    \
        out->node_info.protocol_minor = s.protocol_minor;                                                    \
        out->node_info.layout_hash = s.layout_hash;                                                          \
        return RIG_OK;                                                                                       \
    }

DEFINE_EMCY_CODEC(emcy_controller, EMCY_CONTROLLER)
DEFINE_EMCY_CODEC(emcy_pump, EMCY_PUMP)
DEFINE_EMCY_CODEC(emcy_level1, EMCY_LEVEL1)
DEFINE_EMCY_CODEC(emcy_level2, EMCY_LEVEL2)
DEFINE_EMCY_CODEC(emcy_hmi, EMCY_HMI)
DEFINE_EMCY_CODEC(emcy_switch, EMCY_SWITCH)
DEFINE_HEARTBEAT_CODEC(heartbeat_controller, HEARTBEAT_CONTROLLER)
DEFINE_HEARTBEAT_CODEC(heartbeat_pump, HEARTBEAT_PUMP)
DEFINE_HEARTBEAT_CODEC(heartbeat_level1, HEARTBEAT_LEVEL1)
DEFINE_HEARTBEAT_CODEC(heartbeat_level2, HEARTBEAT_LEVEL2)
DEFINE_HEARTBEAT_CODEC(heartbeat_hmi, HEARTBEAT_HMI)
DEFINE_HEARTBEAT_CODEC(heartbeat_switch, HEARTBEAT_SWITCH)
DEFINE_NODE_INFO_CODEC(node_info_controller, NODE_INFO_CONTROLLER)
DEFINE_NODE_INFO_CODEC(node_info_pump, NODE_INFO_PUMP)
DEFINE_NODE_INFO_CODEC(node_info_level1, NODE_INFO_LEVEL1)
DEFINE_NODE_INFO_CODEC(node_info_level2, NODE_INFO_LEVEL2)
DEFINE_NODE_INFO_CODEC(node_info_hmi, NODE_INFO_HMI)
DEFINE_NODE_INFO_CODEC(node_info_switch, NODE_INFO_SWITCH)
DEFINE_LEVEL_CODEC(level1, LEVEL1)
DEFINE_LEVEL_CODEC(level2, LEVEL2)

static rig_status_t pack_sync(const rig_msg_t *msg, uint8_t *data, tank_error_t *err)
{
    struct tank_rig_sync_t s;
    memset(&s, 0, sizeof s);
    ENC_INT(sync, counter, TANK_RIG_SYNC_COUNTER_NAME, s.counter, msg->sync.counter, uint8_t);
    return PACK(sync, SYNC, data, &s);
}

static rig_status_t unpack_sync(const uint8_t *data, rig_msg_t *out)
{
    struct tank_rig_sync_t s;
    if (tank_rig_sync_unpack(&s, data, TANK_RIG_SYNC_LENGTH) != 0) {
        return RIG_ERR_DLC;
    }
    out->sync.counter = s.counter;
    return RIG_OK;
}

static rig_status_t pack_level_switch(const rig_msg_t *msg, uint8_t *data, tank_error_t *err)
{
    struct tank_rig_level_switch_t s;
    memset(&s, 0, sizeof s);
    ENC_INT(level_switch, tank1, TANK_RIG_LEVEL_SWITCH_TANK1_NAME, s.tank1, msg->level_switch.tank[0],
            uint8_t);
    ENC_INT(level_switch, tank2, TANK_RIG_LEVEL_SWITCH_TANK2_NAME, s.tank2, msg->level_switch.tank[1],
            uint8_t);
    s.not_ready = msg->level_switch.not_ready ? 1u : 0u;
    return PACK(level_switch, LEVEL_SWITCH, data, &s);
}

static rig_status_t unpack_level_switch(const uint8_t *data, rig_msg_t *out)
{
    struct tank_rig_level_switch_t s;
    if (tank_rig_level_switch_unpack(&s, data, TANK_RIG_LEVEL_SWITCH_LENGTH) != 0) {
        return RIG_ERR_DLC;
    }
    DEC_CHECK(tank_rig_level_switch_counter_is_in_range(s.counter), TANK_RIG_LEVEL_SWITCH_COUNTER_NAME);
    DEC_CHECK(tank_rig_level_switch_tank1_is_in_range(s.tank1), TANK_RIG_LEVEL_SWITCH_TANK1_NAME);
    DEC_CHECK(tank_rig_level_switch_tank2_is_in_range(s.tank2), TANK_RIG_LEVEL_SWITCH_TANK2_NAME);
    out->level_switch.tank[0] = (rig_switch_state_t)s.tank1;
    out->level_switch.tank[1] = (rig_switch_state_t)s.tank2;
    out->level_switch.not_ready = s.not_ready != 0u;
    return RIG_OK;
}

static rig_status_t pack_pump_cmd(const rig_msg_t *msg, uint8_t *data, tank_error_t *err)
{
    struct tank_rig_pump_cmd_t s;
    memset(&s, 0, sizeof s);
    ENC_PHYS(pump_cmd, flow_cmd, TANK_RIG_PUMP_CMD_FLOW_CMD_NAME, s.flow_cmd, msg->pump_cmd.flow_cm3s);
    ENC_INT(pump_cmd, mode, TANK_RIG_PUMP_CMD_MODE_NAME, s.mode, msg->pump_cmd.mode, uint8_t);
    s.enable = msg->pump_cmd.enable ? 1u : 0u;
    return PACK(pump_cmd, PUMP_CMD, data, &s);
}

static rig_status_t unpack_pump_cmd(const uint8_t *data, rig_msg_t *out)
{
    struct tank_rig_pump_cmd_t s;
    if (tank_rig_pump_cmd_unpack(&s, data, TANK_RIG_PUMP_CMD_LENGTH) != 0) {
        return RIG_ERR_DLC;
    }
    DEC_CHECK(tank_rig_pump_cmd_counter_is_in_range(s.counter), TANK_RIG_PUMP_CMD_COUNTER_NAME);
    DEC_CHECK(tank_rig_pump_cmd_mode_is_in_range(s.mode), TANK_RIG_PUMP_CMD_MODE_NAME);
    DEC_CHECK(tank_rig_pump_cmd_flow_cmd_is_in_range(s.flow_cmd), TANK_RIG_PUMP_CMD_FLOW_CMD_NAME);
    out->pump_cmd.flow_cm3s = tank_rig_pump_cmd_flow_cmd_decode(s.flow_cmd);
    out->pump_cmd.enable = s.enable != 0u;
    out->pump_cmd.mode = (rig_pump_mode_t)s.mode;
    return RIG_OK;
}

static rig_status_t pack_pump_fb(const rig_msg_t *msg, uint8_t *data, tank_error_t *err)
{
    struct tank_rig_pump_fb_t s;
    memset(&s, 0, sizeof s);
    ENC_PHYS(pump_fb, flow_act, TANK_RIG_PUMP_FB_FLOW_ACT_NAME, s.flow_act, msg->pump_fb.flow_cm3s);
    ENC_INT(pump_fb, state, TANK_RIG_PUMP_FB_STATE_NAME, s.state, msg->pump_fb.status, uint8_t);
    if ((msg->pump_fb.faults & (uint8_t)~RIG_PUMP_FAULT_MASK) != 0u) {
        return flags_error(err, msg, TANK_RIG_PUMP_FB_FAULT_WATCHDOG_NAME, msg->pump_fb.faults,
                           RIG_PUMP_FAULT_MASK);
    }
    s.fault_watchdog = (msg->pump_fb.faults & RIG_PUMP_FAULT_WATCHDOG) != 0u;
    s.fault_over_current = (msg->pump_fb.faults & RIG_PUMP_FAULT_OVER_CURRENT) != 0u;
    s.fault_over_temp = (msg->pump_fb.faults & RIG_PUMP_FAULT_OVER_TEMP) != 0u;
    s.fault_dry_run = (msg->pump_fb.faults & RIG_PUMP_FAULT_DRY_RUN) != 0u;
    s.sync_echo = msg->pump_fb.sync_echo;
    return PACK(pump_fb, PUMP_FB, data, &s);
}

static rig_status_t unpack_pump_fb(const uint8_t *data, rig_msg_t *out)
{
    struct tank_rig_pump_fb_t s;
    if (tank_rig_pump_fb_unpack(&s, data, TANK_RIG_PUMP_FB_LENGTH) != 0) {
        return RIG_ERR_DLC;
    }
    DEC_CHECK(tank_rig_pump_fb_counter_is_in_range(s.counter), TANK_RIG_PUMP_FB_COUNTER_NAME);
    DEC_CHECK(tank_rig_pump_fb_state_is_in_range(s.state), TANK_RIG_PUMP_FB_STATE_NAME);
    DEC_CHECK(tank_rig_pump_fb_flow_act_is_in_range(s.flow_act), TANK_RIG_PUMP_FB_FLOW_ACT_NAME);
    out->pump_fb.flow_cm3s = tank_rig_pump_fb_flow_act_decode(s.flow_act);
    out->pump_fb.status = (rig_pump_state_t)s.state;
    out->pump_fb.faults = (uint8_t)((s.fault_watchdog ? RIG_PUMP_FAULT_WATCHDOG : 0u) |
                                    (s.fault_over_current ? RIG_PUMP_FAULT_OVER_CURRENT : 0u) |
                                    (s.fault_over_temp ? RIG_PUMP_FAULT_OVER_TEMP : 0u) |
                                    (s.fault_dry_run ? RIG_PUMP_FAULT_DRY_RUN : 0u));
    out->pump_fb.sync_echo = s.sync_echo;
    return RIG_OK;
}

static rig_status_t pack_setpoint_cmd(const rig_msg_t *msg, uint8_t *data, tank_error_t *err)
{
    struct tank_rig_setpoint_cmd_t s;
    memset(&s, 0, sizeof s);
    ENC_PHYS(setpoint_cmd, h2_setpoint, TANK_RIG_SETPOINT_CMD_H2_SETPOINT_NAME, s.h2_setpoint,
             msg->setpoint.h2_cm);
    return PACK(setpoint_cmd, SETPOINT_CMD, data, &s);
}

static rig_status_t unpack_setpoint_cmd(const uint8_t *data, rig_msg_t *out)
{
    struct tank_rig_setpoint_cmd_t s;
    if (tank_rig_setpoint_cmd_unpack(&s, data, TANK_RIG_SETPOINT_CMD_LENGTH) != 0) {
        return RIG_ERR_DLC;
    }
    DEC_CHECK(tank_rig_setpoint_cmd_counter_is_in_range(s.counter), TANK_RIG_SETPOINT_CMD_COUNTER_NAME);
    DEC_CHECK(tank_rig_setpoint_cmd_h2_setpoint_is_in_range(s.h2_setpoint),
              TANK_RIG_SETPOINT_CMD_H2_SETPOINT_NAME);
    out->setpoint.h2_cm = tank_rig_setpoint_cmd_h2_setpoint_decode(s.h2_setpoint);
    return RIG_OK;
}

static rig_status_t pack_ctrl_cmd(const rig_msg_t *msg, uint8_t *data, tank_error_t *err)
{
    struct tank_rig_ctrl_cmd_t s;
    memset(&s, 0, sizeof s);
    ENC_INT(ctrl_cmd, command, TANK_RIG_CTRL_CMD_COMMAND_NAME, s.command, msg->ctrl_cmd.command, uint8_t);
    ENC_INT(ctrl_cmd, algorithm, TANK_RIG_CTRL_CMD_ALGORITHM_NAME, s.algorithm, msg->ctrl_cmd.algorithm,
            uint8_t);
    return PACK(ctrl_cmd, CTRL_CMD, data, &s);
}

static rig_status_t unpack_ctrl_cmd(const uint8_t *data, rig_msg_t *out)
{
    struct tank_rig_ctrl_cmd_t s;
    if (tank_rig_ctrl_cmd_unpack(&s, data, TANK_RIG_CTRL_CMD_LENGTH) != 0) {
        return RIG_ERR_DLC;
    }
    DEC_CHECK(tank_rig_ctrl_cmd_counter_is_in_range(s.counter), TANK_RIG_CTRL_CMD_COUNTER_NAME);
    DEC_CHECK(tank_rig_ctrl_cmd_command_is_in_range(s.command), TANK_RIG_CTRL_CMD_COMMAND_NAME);
    DEC_CHECK(tank_rig_ctrl_cmd_algorithm_is_in_range(s.algorithm), TANK_RIG_CTRL_CMD_ALGORITHM_NAME);
    out->ctrl_cmd.command = (rig_ctrl_command_t)s.command;
    out->ctrl_cmd.algorithm = (rig_algorithm_t)s.algorithm;
    return RIG_OK;
}

static rig_status_t pack_ctrl_status(const rig_msg_t *msg, uint8_t *data, tank_error_t *err)
{
    struct tank_rig_ctrl_status_t s;
    memset(&s, 0, sizeof s);
    ENC_INT(ctrl_status, state, TANK_RIG_CTRL_STATUS_STATE_NAME, s.state, msg->ctrl_status.state, uint8_t);
    ENC_INT(ctrl_status, algorithm, TANK_RIG_CTRL_STATUS_ALGORITHM_NAME, s.algorithm,
            msg->ctrl_status.algorithm, uint8_t);
    ENC_PHYS(ctrl_status, h2_setpoint, TANK_RIG_CTRL_STATUS_H2_SETPOINT_NAME, s.h2_setpoint,
             msg->ctrl_status.h2_setpoint_cm);
    s.faults = msg->ctrl_status.faults;
    return PACK(ctrl_status, CTRL_STATUS, data, &s);
}

static rig_status_t unpack_ctrl_status(const uint8_t *data, rig_msg_t *out)
{
    struct tank_rig_ctrl_status_t s;
    if (tank_rig_ctrl_status_unpack(&s, data, TANK_RIG_CTRL_STATUS_LENGTH) != 0) {
        return RIG_ERR_DLC;
    }
    DEC_CHECK(tank_rig_ctrl_status_state_is_in_range(s.state), TANK_RIG_CTRL_STATUS_STATE_NAME);
    DEC_CHECK(tank_rig_ctrl_status_algorithm_is_in_range(s.algorithm), TANK_RIG_CTRL_STATUS_ALGORITHM_NAME);
    DEC_CHECK(tank_rig_ctrl_status_h2_setpoint_is_in_range(s.h2_setpoint),
              TANK_RIG_CTRL_STATUS_H2_SETPOINT_NAME);
    out->ctrl_status.state = (rig_ctrl_state_t)s.state;
    out->ctrl_status.algorithm = (rig_algorithm_t)s.algorithm;
    out->ctrl_status.h2_setpoint_cm = tank_rig_ctrl_status_h2_setpoint_decode(s.h2_setpoint);
    out->ctrl_status.faults = s.faults;
    return RIG_OK;
}

typedef rig_status_t (*pack_fn)(const rig_msg_t *msg, uint8_t *data, tank_error_t *err);
typedef rig_status_t (*unpack_fn)(const uint8_t *data, rig_msg_t *out);

/* One frame of the DBC: what rig_frame_info() shows, and its codec. */
typedef struct {
    rig_frame_info_t info;
    pack_fn pack;     /* msg -> payload (E2E bytes left 0); RIG_ERR_RANGE fills err */
    unpack_fn unpack; /* payload of DLC bytes, zero-padded to 8 -> msg payload */
} frame_row_t;

#define FRAME(M, m, kind, node, e2e, cycle)                                                                  \
    {                                                                                                        \
        {TANK_RIG_##M##_FRAME_ID, TANK_RIG_##M##_NAME, kind, node, TANK_RIG_##M##_LENGTH, e2e, cycle},       \
            pack_##m, unpack_##m                                                                             \
    }

/* Ordered by ID; the E2E flags follow the DBC's E2EProfile attribute (tests/python/protocol checks that). */
static const frame_row_t FRAMES[RIG_NUM_FRAMES] = {
    FRAME(SYNC, sync, RIG_MSG_SYNC, RIG_NODE_CONTROLLER, false, TANK_RIG_SYNC_CYCLE_TIME_MS),
    FRAME(EMCY_CONTROLLER, emcy_controller, RIG_MSG_EMCY, RIG_NODE_CONTROLLER, true, 0u),
    FRAME(EMCY_PUMP, emcy_pump, RIG_MSG_EMCY, RIG_NODE_PUMP, true, 0u),
    FRAME(EMCY_LEVEL1, emcy_level1, RIG_MSG_EMCY, RIG_NODE_LEVEL1, true, 0u),
    FRAME(EMCY_LEVEL2, emcy_level2, RIG_MSG_EMCY, RIG_NODE_LEVEL2, true, 0u),
    FRAME(EMCY_HMI, emcy_hmi, RIG_MSG_EMCY, RIG_NODE_HMI, true, 0u),
    FRAME(EMCY_SWITCH, emcy_switch, RIG_MSG_EMCY, RIG_NODE_SWITCH, true, 0u),
    FRAME(LEVEL_SWITCH, level_switch, RIG_MSG_LEVEL_SWITCH, RIG_NODE_SWITCH, true,
          TANK_RIG_LEVEL_SWITCH_CYCLE_TIME_MS),
    FRAME(PUMP_CMD, pump_cmd, RIG_MSG_PUMP_CMD, RIG_NODE_CONTROLLER, true, TANK_RIG_PUMP_CMD_CYCLE_TIME_MS),
    FRAME(LEVEL1, level1, RIG_MSG_LEVEL, RIG_NODE_LEVEL1, true, TANK_RIG_LEVEL1_CYCLE_TIME_MS),
    FRAME(LEVEL2, level2, RIG_MSG_LEVEL, RIG_NODE_LEVEL2, true, TANK_RIG_LEVEL2_CYCLE_TIME_MS),
    FRAME(PUMP_FB, pump_fb, RIG_MSG_PUMP_FB, RIG_NODE_PUMP, true, TANK_RIG_PUMP_FB_CYCLE_TIME_MS),
    FRAME(SETPOINT_CMD, setpoint_cmd, RIG_MSG_SETPOINT, RIG_NODE_HMI, true, 0u),
    FRAME(CTRL_CMD, ctrl_cmd, RIG_MSG_CTRL_CMD, RIG_NODE_HMI, true, 0u),
    FRAME(CTRL_STATUS, ctrl_status, RIG_MSG_CTRL_STATUS, RIG_NODE_CONTROLLER, false,
          TANK_RIG_CTRL_STATUS_CYCLE_TIME_MS),
    FRAME(NODE_INFO_CONTROLLER, node_info_controller, RIG_MSG_NODE_INFO, RIG_NODE_CONTROLLER, true, 0u),
    FRAME(NODE_INFO_PUMP, node_info_pump, RIG_MSG_NODE_INFO, RIG_NODE_PUMP, true, 0u),
    FRAME(NODE_INFO_LEVEL1, node_info_level1, RIG_MSG_NODE_INFO, RIG_NODE_LEVEL1, true, 0u),
    FRAME(NODE_INFO_LEVEL2, node_info_level2, RIG_MSG_NODE_INFO, RIG_NODE_LEVEL2, true, 0u),
    FRAME(NODE_INFO_HMI, node_info_hmi, RIG_MSG_NODE_INFO, RIG_NODE_HMI, true, 0u),
    FRAME(NODE_INFO_SWITCH, node_info_switch, RIG_MSG_NODE_INFO, RIG_NODE_SWITCH, true, 0u),
    FRAME(HEARTBEAT_CONTROLLER, heartbeat_controller, RIG_MSG_HEARTBEAT, RIG_NODE_CONTROLLER, false,
          TANK_RIG_HEARTBEAT_CONTROLLER_CYCLE_TIME_MS),
    FRAME(HEARTBEAT_PUMP, heartbeat_pump, RIG_MSG_HEARTBEAT, RIG_NODE_PUMP, false,
          TANK_RIG_HEARTBEAT_PUMP_CYCLE_TIME_MS),
    FRAME(HEARTBEAT_LEVEL1, heartbeat_level1, RIG_MSG_HEARTBEAT, RIG_NODE_LEVEL1, false,
          TANK_RIG_HEARTBEAT_LEVEL1_CYCLE_TIME_MS),
    FRAME(HEARTBEAT_LEVEL2, heartbeat_level2, RIG_MSG_HEARTBEAT, RIG_NODE_LEVEL2, false,
          TANK_RIG_HEARTBEAT_LEVEL2_CYCLE_TIME_MS),
    FRAME(HEARTBEAT_HMI, heartbeat_hmi, RIG_MSG_HEARTBEAT, RIG_NODE_HMI, false,
          TANK_RIG_HEARTBEAT_HMI_CYCLE_TIME_MS),
    FRAME(HEARTBEAT_SWITCH, heartbeat_switch, RIG_MSG_HEARTBEAT, RIG_NODE_SWITCH, false,
          TANK_RIG_HEARTBEAT_SWITCH_CYCLE_TIME_MS),
};

size_t rig_frame_count(void)
{
    return RIG_NUM_FRAMES;
}

const rig_frame_info_t *rig_frame_at(size_t index)
{
    return index < RIG_NUM_FRAMES ? &FRAMES[index].info : NULL;
}

static int frame_index(canid_t id)
{
    for (size_t i = 0; i < RIG_NUM_FRAMES; ++i) {
        if (FRAMES[i].info.id == id) {
            return (int)i;
        }
    }
    return -1;
}

const rig_frame_info_t *rig_frame_info(canid_t id)
{
    const int i = frame_index(id);
    return i < 0 ? NULL : &FRAMES[i].info;
}

canid_t rig_can_id(rig_msg_kind_t kind, rig_node_t node)
{
    for (size_t i = 0; i < RIG_NUM_FRAMES; ++i) {
        if (FRAMES[i].info.kind == kind && FRAMES[i].info.node == node) {
            return FRAMES[i].info.id;
        }
    }
    return 0u;
}

void rig_tx_init(rig_tx_state_t *tx)
{
    memset(tx, 0, sizeof *tx);
    for (size_t i = 0; i < RIG_NUM_FRAMES; ++i) {
        e2e_tx_init(&tx->e2e[i]);
    }
}

rig_msg_t rig_node_info_ours(rig_node_t node)
{
    rig_msg_t m;
    memset(&m, 0, sizeof m);
    m.kind = RIG_MSG_NODE_INFO;
    m.node = node;
    m.node_info.protocol_major = RIG_PROTOCOL_MAJOR;
    m.node_info.protocol_minor = RIG_PROTOCOL_MINOR;
    m.node_info.layout_hash = RIG_LAYOUT_HASH;
    return m;
}

rig_status_t rig_encode(const rig_msg_t *msg, rig_tx_state_t *tx, struct can_frame *out, tank_error_t *err)
{
    if (msg == NULL || tx == NULL || out == NULL) {
        tank_error_set(err, "%s", rig_strerror(RIG_ERR_NULL));
        return RIG_ERR_NULL;
    }
    const int idx = frame_index(rig_can_id(msg->kind, msg->node));
    if (idx < 0) {
        tank_error_set(err, "%s (kind %d, node %s)", rig_strerror(RIG_ERR_KIND), (int)msg->kind,
                       rig_node_name(msg->node));
        return RIG_ERR_KIND;
    }
    const rig_frame_info_t *info = &FRAMES[idx].info;
    uint8_t data[8] = {0};
    rig_status_t st = FRAMES[idx].pack(msg, data, err);
    if (st == RIG_OK && info->e2e && !e2e_protect(&tx->e2e[idx], (uint16_t)info->id, data, info->dlc)) {
        st = RIG_ERR_DLC;
    }
    if (st == RIG_ERR_DLC) {
        /* cantools' pack and e2e_protect refuse only a length the frame table does not match: a build bug. */
        tank_error_set(err, "%s: %s", info->name, rig_strerror(st));
    }
    if (st != RIG_OK) {
        return st;
    }
    memset(out, 0, sizeof *out);
    out->can_id = info->id;
    out->can_dlc = info->dlc;
    memcpy(out->data, data, sizeof data);
    tx->stats[idx].frames++;
    tx->stats[idx].bytes += info->dlc;
    return RIG_OK;
}

bool rig_tx_set_counter(rig_tx_state_t *tx, canid_t id, uint8_t counter)
{
    const int idx = frame_index(id);
    if (idx < 0 || !FRAMES[idx].info.e2e || counter > E2E_COUNTER_MAX) {
        return false;
    }
    tx->e2e[idx].counter = counter;
    return true;
}

void rig_tx_record_drop(rig_tx_state_t *tx, canid_t id)
{
    const int idx = frame_index(id);
    if (idx >= 0) {
        tx->stats[idx].drops++;
    }
}

const rig_stream_stats_t *rig_tx_stats(const rig_tx_state_t *tx, canid_t id)
{
    const int idx = frame_index(id);
    return idx < 0 ? NULL : &tx->stats[idx];
}

/* ---- decode ---- */

static int lookup(const struct can_frame *in)
{
    if ((in->can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG)) != 0u) {
        return -1;
    }
    return frame_index(in->can_id);
}

const rig_frame_info_t *rig_frame_of(const struct can_frame *frame)
{
    const int idx = lookup(frame);
    return idx < 0 ? NULL : &FRAMES[idx].info;
}

rig_status_t rig_decode(const struct can_frame *in, rig_msg_t *out)
{
    if (in == NULL || out == NULL) {
        return RIG_ERR_NULL;
    }
    memset(out, 0, sizeof *out);
    const int idx = lookup(in);
    if (idx < 0) {
        return RIG_ERR_UNKNOWN_ID;
    }
    const rig_frame_info_t *info = &FRAMES[idx].info;
    out->kind = info->kind;
    out->node = info->node;
    if (in->can_dlc != info->dlc) {
        return RIG_ERR_DLC;
    }
    if (info->e2e) {
        out->e2e_counter = (uint8_t)(in->data[1] & 0x0Fu);
        if (in->data[0] != e2e_payload_crc((uint16_t)info->id, in->data, info->dlc)) {
            return RIG_ERR_CRC;
        }
    }
    /* The generated unpackers read a full 8 bytes; bytes past the DLC are zero, never the caller's garbage.
     */
    uint8_t data[8] = {0};
    memcpy(data, in->data, info->dlc);
    return FRAMES[idx].unpack(data, out);
}
