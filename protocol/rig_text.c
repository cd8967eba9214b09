#include "rig_text.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

/* Appends to buf at *used, keeping the buffer terminated and *used <= cap - 1 when output is truncated. */
__attribute__((format(printf, 4, 5))) static void append(char *buf, size_t cap, size_t *used, const char *fmt,
                                                         ...)
{
    if (cap == 0u || *used >= cap - 1u) {
        return;
    }
    va_list ap;
    va_start(ap, fmt);
    const int n = vsnprintf(buf + *used, cap - *used, fmt, ap);
    va_end(ap);
    if (n < 0) {
        return;
    }
    *used = (size_t)n >= cap - *used ? cap - 1u : *used + (size_t)n;
}

static const char *pump_mode_name(rig_pump_mode_t mode)
{
    switch (mode) {
    case RIG_PUMP_MODE_AUTO:
        return "AUTO";
    case RIG_PUMP_MODE_SAFE:
        return "SAFE";
    }
    return "?";
}

static const char *pump_state_name(rig_pump_state_t state)
{
    switch (state) {
    case RIG_PUMP_STOPPED:
        return "STOPPED";
    case RIG_PUMP_RUNNING:
        return "RUNNING";
    case RIG_PUMP_FAULT:
        return "FAULT";
    case RIG_PUMP_INTERLOCK:
        return "INTERLOCK";
    }
    return "?";
}

static const char *nmt_name(rig_nmt_state_t state)
{
    switch (state) {
    case RIG_NMT_BOOT:
        return "BOOT";
    case RIG_NMT_STOPPED:
        return "STOPPED";
    case RIG_NMT_OPERATIONAL:
        return "OPERATIONAL";
    case RIG_NMT_PRE_OPERATIONAL:
        return "PRE_OPERATIONAL";
    }
    return "?";
}

static const char *switch_state_name(rig_switch_state_t state)
{
    switch (state) {
    case RIG_SWITCH_HEALTHY:
        return "HEALTHY";
    case RIG_SWITCH_TRIPPED:
        return "TRIPPED";
    case RIG_SWITCH_FAULT:
        return "FAULT";
    }
    return "?";
}

static const char *severity_name(rig_severity_t severity)
{
    switch (severity) {
    case RIG_SEVERITY_INFO:
        return "INFO";
    case RIG_SEVERITY_WARNING:
        return "WARNING";
    case RIG_SEVERITY_ERROR:
        return "ERROR";
    case RIG_SEVERITY_CRITICAL:
        return "CRITICAL";
    }
    return "?";
}

static const char *ctrl_state_name(rig_ctrl_state_t state)
{
    switch (state) {
    case RIG_CTRL_INIT:
        return "INIT";
    case RIG_CTRL_WAIT_FOR_NODES:
        return "WAIT_FOR_NODES";
    case RIG_CTRL_RUN:
        return "RUN";
    case RIG_CTRL_SAFE:
        return "SAFE";
    }
    return "?";
}

static const char *algorithm_name(rig_algorithm_t algorithm)
{
    switch (algorithm) {
    case RIG_ALGO_PID:
        return "PID";
    case RIG_ALGO_FUZZY_PID:
        return "FUZZY_PID";
    case RIG_ALGO_SCHEDULED_PID:
        return "SCHEDULED_PID";
    }
    return "?";
}

static const char *emcy_code_name(uint16_t code)
{
    switch (code) {
    case RIG_EMCY_NO_ERROR:
        return "NO_ERROR";
    case RIG_EMCY_GENERIC:
        return "GENERIC";
    case RIG_EMCY_OVER_CURRENT:
        return "OVER_CURRENT";
    case RIG_EMCY_OVER_TEMPERATURE:
        return "OVER_TEMPERATURE";
    case RIG_EMCY_HARDWARE:
        return "HARDWARE";
    case RIG_EMCY_SOFTWARE:
        return "SOFTWARE";
    case RIG_EMCY_SENSOR:
        return "SENSOR";
    case RIG_EMCY_CAN_OVERRUN:
        return "CAN_OVERRUN";
    case RIG_EMCY_CAN_ERROR_PASSIVE:
        return "CAN_ERROR_PASSIVE";
    case RIG_EMCY_HEARTBEAT_TIMEOUT:
        return "HEARTBEAT_TIMEOUT";
    case RIG_EMCY_CAN_BUS_OFF_RECOVERED:
        return "CAN_BUS_OFF_RECOVERED";
    case RIG_EMCY_E2E_FAILURE:
        return "E2E_FAILURE";
    case RIG_EMCY_COMMAND_TIMEOUT:
        return "COMMAND_TIMEOUT";
    case RIG_EMCY_LEVEL_HIGH_HIGH:
        return "LEVEL_HIGH_HIGH";
    case RIG_EMCY_DRY_RUN:
        return "DRY_RUN";
    default:
        break;
    }
    return "unlisted";
}

static void append_bits(char *buf, size_t cap, size_t *used, unsigned bits, const char *const names[],
                        size_t n_names, const char *none)
{
    if (bits == 0u) {
        append(buf, cap, used, "%s", none);
        return;
    }
    bool first = true;
    for (size_t i = 0; i < n_names; ++i) {
        if ((bits & (1u << i)) != 0u) {
            append(buf, cap, used, "%s%s", first ? "" : "|", names[i]);
            first = false;
        }
    }
}

size_t rig_text_signals(const rig_msg_t *msg, char *buf, size_t cap)
{
    static const char *const level_bits[] = {"UNDER_RANGE", "OVER_RANGE", "SENSOR_FAULT", "NOT_READY"};
    static const char *const pump_bits[] = {"WATCHDOG", "OVER_CURRENT", "OVER_TEMP", "DRY_RUN"};
    size_t used = 0;
    if (buf == NULL || cap == 0u) {
        return 0u;
    }
    buf[0] = '\0';
    switch (msg->kind) {
    case RIG_MSG_SYNC:
        append(buf, cap, &used, "counter=%u", (unsigned)msg->sync.counter);
        break;
    case RIG_MSG_EMCY:
        append(buf, cap, &used, "code=0x%04X (%s) severity=%s info=0x%06X", (unsigned)msg->emcy.code,
               emcy_code_name(msg->emcy.code), severity_name(msg->emcy.severity), (unsigned)msg->emcy.info);
        break;
    case RIG_MSG_PUMP_CMD:
        append(buf, cap, &used, "flow=%.2f cm^3/s enable=%s mode=%s", msg->pump_cmd.flow_cm3s,
               msg->pump_cmd.enable ? "ON" : "OFF", pump_mode_name(msg->pump_cmd.mode));
        break;
    case RIG_MSG_LEVEL:
        append(buf, cap, &used, "level=%.3f cm status=", msg->level.level_cm);
        append_bits(buf, cap, &used, msg->level.status, level_bits, 4u, "OK");
        break;
    case RIG_MSG_PUMP_FB:
        append(buf, cap, &used, "flow=%.2f cm^3/s state=%s faults=", msg->pump_fb.flow_cm3s,
               pump_state_name(msg->pump_fb.status));
        append_bits(buf, cap, &used, msg->pump_fb.faults, pump_bits, 4u, "none");
        append(buf, cap, &used, " sync_echo=%u", (unsigned)msg->pump_fb.sync_echo);
        break;
    case RIG_MSG_SETPOINT:
        append(buf, cap, &used, "h2=%.2f cm", msg->setpoint.h2_cm);
        break;
    case RIG_MSG_CTRL_CMD:
        if (msg->ctrl_cmd.command == RIG_CTRL_CMD_RESET) {
            append(buf, cap, &used, "command=RESET");
        } else {
            append(buf, cap, &used, "command=SET_ALGORITHM algorithm=%s",
                   algorithm_name(msg->ctrl_cmd.algorithm));
        }
        break;
    case RIG_MSG_CTRL_STATUS:
        append(buf, cap, &used, "state=%s algorithm=%s h2_setpoint=%.2f cm faults=0x%08X",
               ctrl_state_name(msg->ctrl_status.state), algorithm_name(msg->ctrl_status.algorithm),
               msg->ctrl_status.h2_setpoint_cm, (unsigned)msg->ctrl_status.faults);
        break;
    case RIG_MSG_HEARTBEAT:
        append(buf, cap, &used, "state=%s fault=%s", nmt_name(msg->heartbeat.state),
               msg->heartbeat.fault ? "YES" : "no");
        break;
    case RIG_MSG_LEVEL_SWITCH:
        append(buf, cap, &used, "tank1=%s tank2=%s%s", switch_state_name(msg->level_switch.tank[0]),
               switch_state_name(msg->level_switch.tank[1]), msg->level_switch.not_ready ? " NOT_READY" : "");
        break;
    case RIG_MSG_NODE_INFO:
        append(buf, cap, &used, "protocol=%u.%u layout=%08X", (unsigned)msg->node_info.protocol_major,
               (unsigned)msg->node_info.protocol_minor, (unsigned)msg->node_info.layout_hash);
        break;
    case RIG_MSG_NONE:
        append(buf, cap, &used, "-");
        break;
    }
    return used;
}

size_t rig_text_frame_line(char *buf, size_t cap, uint64_t ts_us, const struct can_frame *frame,
                           rig_status_t status, const rig_msg_t *msg, e2e_verdict_t verdict)
{
    size_t used = 0;
    if (buf == NULL || cap == 0u) {
        return 0u;
    }
    buf[0] = '\0';
    if (ts_us > 0u) {
        append(buf, cap, &used, "%llu.%06llu ", (unsigned long long)(ts_us / 1000000u),
               (unsigned long long)(ts_us % 1000000u));
    } else {
        append(buf, cap, &used, "-                 ");
    }
    if ((frame->can_id & CAN_EFF_FLAG) != 0u) {
        append(buf, cap, &used, "0x%08X ", (unsigned)(frame->can_id & CAN_EFF_MASK));
    } else {
        append(buf, cap, &used, "0x%03X ", (unsigned)(frame->can_id & CAN_SFF_MASK));
    }
    const rig_frame_info_t *info = status == RIG_ERR_UNKNOWN_ID ? NULL : rig_frame_info(frame->can_id);
    append(buf, cap, &used, "%-20s ", info != NULL ? info->name : "?");
    if (status == RIG_OK || status == RIG_ERR_NOT_SUBSCRIBED) {
        if (info != NULL && info->e2e) {
            append(buf, cap, &used, "cnt=%-2u ", (unsigned)msg->e2e_counter);
        }
    }
    if (status == RIG_OK) {
        char sig[160];
        (void)rig_text_signals(msg, sig, sizeof sig);
        append(buf, cap, &used, "%s", sig);
    } else {
        const unsigned dlc = frame->can_dlc <= CAN_MAX_DLEN ? frame->can_dlc : CAN_MAX_DLEN;
        append(buf, cap, &used, "[%u]", (unsigned)frame->can_dlc);
        for (unsigned i = 0; i < dlc; ++i) {
            append(buf, cap, &used, " %02X", (unsigned)frame->data[i]);
        }
        append(buf, cap, &used, "  BAD: %s", rig_strerror(status));
        if (status == RIG_ERR_RANGE && msg->bad_signal != NULL) {
            append(buf, cap, &used, " (%s)", msg->bad_signal);
        }
        if (status == RIG_ERR_DLC && info != NULL) {
            append(buf, cap, &used, " (expected %u)", (unsigned)info->dlc);
        }
    }
    if (verdict != E2E_NONE) {
        append(buf, cap, &used, "  E2E=%s", e2e_verdict_name(verdict));
    }
    return used;
}
