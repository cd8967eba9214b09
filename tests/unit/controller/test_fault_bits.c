/* CTRL_FAULT_* bits as the controller compiles them from the LCM constants of controller_status_t.lcm: one
 * distinct bit each, CTRL_FAULT_TRIP_MASK exactly the trips, and supervisor_fault_names() naming every bit
 * by its LCM name. tests/python/protocol/test_generated_sources.py checks the .lcm file and the docs
 * table. */
#include "supervisor.h"

#include "../test_util.h"

typedef struct {
    uint32_t bit;
    const char *name;
    bool trip;
} fault_row_t;

#define TRIP(name)                                                                                           \
    {                                                                                                        \
        CTRL_FAULT_##name, #name, true                                                                       \
    }
#define WARN(name)                                                                                           \
    {                                                                                                        \
        CTRL_FAULT_##name, #name, false                                                                      \
    }
static const fault_row_t FAULTS[] = {
    TRIP(LEVEL1_TIMEOUT),     TRIP(LEVEL2_TIMEOUT),     TRIP(PUMP_FB_TIMEOUT), TRIP(E2E_LEVEL1),
    TRIP(E2E_LEVEL2),         TRIP(E2E_PUMP_FB),        TRIP(HB_PUMP),         TRIP(HB_LEVEL1),
    TRIP(HB_LEVEL2),          TRIP(PUMP_FEEDBACK),      TRIP(PUMP_FAULT),      TRIP(SENSOR1_FAULT),
    TRIP(SENSOR2_FAULT),      TRIP(HIGH_HIGH_PERSIST),  TRIP(ALGORITHM),       WARN(HIGH_HIGH),
    WARN(LOW_LOW1),           WARN(SETPOINT_REJECTED),  WARN(NODE_FLAG),       WARN(E2E_ERRORS),
    WARN(LOCKSTEP_TIMEOUT),   WARN(TX_ERROR),           TRIP(STALL),           TRIP(OUTPUT_INVALID),
    TRIP(LEVEL1_IMPLAUSIBLE), TRIP(LEVEL2_IMPLAUSIBLE), TRIP(MODEL_RESIDUAL),  TRIP(DUPLICATE_NODE),
    WARN(REMOTE_REFUSED),     TRIP(HH_SWITCH),
};
#define N_FAULTS (sizeof FAULTS / sizeof FAULTS[0])

static void test_each_fault_is_one_distinct_bit(void **state)
{
    (void)state;
    uint32_t seen = 0;
    for (size_t i = 0; i < N_FAULTS; ++i) {
        const uint32_t bit = FAULTS[i].bit;
        if (bit == 0u || (bit & (bit - 1u)) != 0u) {
            fail_msg("CTRL_FAULT_%s = 0x%x is not a single bit", FAULTS[i].name, (unsigned)bit);
        }
        if ((seen & bit) != 0u) {
            fail_msg("CTRL_FAULT_%s = 0x%x is used twice", FAULTS[i].name, (unsigned)bit);
        }
        seen |= bit;
    }
}

static void test_trip_mask_is_exactly_the_trips(void **state)
{
    (void)state;
    uint32_t trips = 0;
    for (size_t i = 0; i < N_FAULTS; ++i) {
        if (FAULTS[i].trip) {
            trips |= FAULTS[i].bit;
        } else if ((FAULTS[i].bit & CTRL_FAULT_TRIP_MASK) != 0u) {
            fail_msg("warning CTRL_FAULT_%s lies inside CTRL_FAULT_TRIP_MASK", FAULTS[i].name);
        }
    }
    assert_int_equal(trips, CTRL_FAULT_TRIP_MASK);
}

static void test_every_bit_has_its_lcm_name(void **state)
{
    (void)state;
    char buf[64];
    for (size_t i = 0; i < N_FAULTS; ++i) {
        assert_string_equal(supervisor_fault_names(FAULTS[i].bit, buf, sizeof buf), FAULTS[i].name);
    }
    /* A bit without a constant is reported, not dropped. */
    assert_string_equal(supervisor_fault_names(1u << 31, buf, sizeof buf), "UNKNOWN");
    const uint32_t two = CTRL_FAULT_LEVEL1_TIMEOUT | CTRL_FAULT_HB_PUMP;
    assert_string_equal(supervisor_fault_names(two, buf, sizeof buf), "LEVEL1_TIMEOUT, HB_PUMP");
}

/* The supervisor's states and the codes it sends are the DBC's value tables, as rig_encode checks them. */
static void test_supervisor_values_encode(void **state)
{
    (void)state;
    rig_tx_state_t tx;
    rig_tx_init(&tx);
    struct can_frame f;
    const supervisor_state_t states[] = {SUPERVISOR_INIT, SUPERVISOR_WAIT_FOR_NODES, SUPERVISOR_RUN,
                                         SUPERVISOR_SAFE};
    for (size_t i = 0; i < sizeof states / sizeof states[0]; ++i) {
        const rig_msg_t msg = {.kind = RIG_MSG_CTRL_STATUS,
                               .node = RIG_NODE_CONTROLLER,
                               .ctrl_status = {.state = (rig_ctrl_state_t)states[i]}};
        assert_int_equal(rig_encode(&msg, &tx, &f, NULL), RIG_OK);
        rig_msg_t back;
        assert_int_equal(rig_decode(&f, &back), RIG_OK);
        assert_int_equal(back.ctrl_status.state, states[i]);
    }
    const rig_msg_t hb = {.kind = RIG_MSG_HEARTBEAT,
                          .node = RIG_NODE_CONTROLLER,
                          .heartbeat = {.state = (rig_nmt_state_t)SUPERVISOR_NMT_OPERATIONAL}};
    assert_int_equal(rig_encode(&hb, &tx, &f, NULL), RIG_OK);
    const rig_msg_t emcy = {.kind = RIG_MSG_EMCY,
                            .node = RIG_NODE_CONTROLLER,
                            .emcy = {.code = SUPERVISOR_EMCY_E2E_FAILURE,
                                     .severity = (rig_severity_t)SUPERVISOR_EMCY_SEVERITY_CRITICAL}};
    assert_int_equal(rig_encode(&emcy, &tx, &f, NULL), RIG_OK);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_each_fault_is_one_distinct_bit),
        cmocka_unit_test(test_trip_mask_is_exactly_the_trips),
        cmocka_unit_test(test_every_bit_has_its_lcm_name),
        cmocka_unit_test(test_supervisor_values_encode),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
