/* The emulated CiA 401 module: NMT, the SDO server's answers and aborts, PDOs, heartbeat consumer, EMCY. */
#include "test_util.h"

#include <string.h>

#include "cia401_node.h"

#define NODE 32u

static cia401_node_t node;

static void setup_node(void)
{
    const cia401_node_config_t cfg = {.node_id = NODE,
                                      .ai_raw_4ma = 4000.0,
                                      .ai_raw_20ma = 20000.0,
                                      .ao_raw_zero = 0.0,
                                      .ao_raw_full = 30000.0,
                                      .ao_flow_full_cm3s = 300.0};
    assert_int_equal(cia401_node_init(&node, &cfg), CIA401_NODE_OK);
    cia401_node_boot(&node, 0);
}

static struct can_frame frame_of(canid_t id, uint8_t dlc, const uint8_t *data)
{
    struct can_frame f;
    memset(&f, 0, sizeof f);
    f.can_id = id;
    f.can_dlc = dlc;
    memcpy(f.data, data, dlc);
    return f;
}

static bool pop(struct can_frame *f)
{
    return cia401_node_pop(&node, f);
}

/* An expedited download; returns the answer's command byte and, for an abort, its code. */
static uint8_t sdo_write(uint16_t index, uint8_t sub, unsigned size, uint32_t value, uint32_t *abort_code)
{
    uint8_t d[8] = {(uint8_t)(0x23u | ((4u - size) << 2)),
                    (uint8_t)index,
                    (uint8_t)(index >> 8),
                    sub,
                    (uint8_t)value,
                    (uint8_t)(value >> 8),
                    (uint8_t)(value >> 16),
                    (uint8_t)(value >> 24)};
    const struct can_frame req = frame_of(0x600u + NODE, 8u, d);
    assert_int_equal(cia401_node_on_frame(&node, &req, 0), CIA401_NODE_FRAME_OTHER);
    struct can_frame ans;
    assert_true(pop(&ans));
    assert_int_equal(ans.can_id, 0x580u + NODE);
    assert_int_equal(ans.data[1] | (ans.data[2] << 8), index);
    assert_int_equal(ans.data[3], sub);
    *abort_code = (uint32_t)ans.data[4] | ((uint32_t)ans.data[5] << 8) | ((uint32_t)ans.data[6] << 16) |
                  ((uint32_t)ans.data[7] << 24);
    return ans.data[0];
}

static void nmt(uint8_t cmd)
{
    const uint8_t d[2] = {cmd, NODE};
    const struct can_frame f = frame_of(0x000u, 2u, d);
    (void)cia401_node_on_frame(&node, &f, 0);
}

static void test_boot_and_sdo_aborts(void **state)
{
    (void)state;
    setup_node();
    struct can_frame f;
    assert_true(pop(&f));
    assert_int_equal(f.can_id, 0x700u + NODE); /* boot-up */
    assert_int_equal(f.can_dlc, 1);
    assert_int_equal(f.data[0], 0);
    uint32_t code = 0;
    assert_int_equal(sdo_write(0x1017, 0, 2, 100, &code), 0x60);
    assert_int_equal(node.heartbeat_ms, 100);
    assert_int_equal(sdo_write(0x2000, 0, 4, 1, &code), 0x80);
    assert_int_equal(code, 0x06020000u); /* object does not exist */
    assert_int_equal(sdo_write(0x1017, 0, 4, 100, &code), 0x80);
    assert_int_equal(code, 0x06070010u); /* length does not match */
    assert_int_equal(sdo_write(0x1017, 3, 2, 100, &code), 0x80);
    assert_int_equal(code, 0x06090011u); /* sub-index does not exist */
    assert_int_equal(sdo_write(0x1A00, 1, 4, 0x64010110u, &code), 0x80);
    assert_int_equal(code, 0x08000022u); /* mapping of a valid PDO */
    assert_int_equal(sdo_write(0x1800, 1, 4, 0x80000000u | (0x180u + NODE), &code), 0x60);
    assert_int_equal(sdo_write(0x1A00, 1, 4, 0x64110110u, &code), 0x80);
    assert_int_equal(code, 0x06040041u); /* an output cannot go into a TPDO */
    assert_int_equal(sdo_write(0x1800, 1, 4, 0x181u, &code), 0x80);
    assert_int_equal(code, 0x06090030u); /* not the predefined COB-ID */
    assert_int_equal(sdo_write(0x1000, 0, 4, 0, &code), 0x80);
    assert_int_equal(code, 0x06010002u); /* read-only */
    assert_int_equal(node.stats.sdo_aborts, 7);
}

/* An expedited upload; returns the answer's command byte and the value (or the abort code). */
static uint8_t sdo_read(uint16_t index, uint8_t sub, uint32_t *value)
{
    const uint8_t d[8] = {0x40u, (uint8_t)index, (uint8_t)(index >> 8), sub, 0, 0, 0, 0};
    const struct can_frame req = frame_of(0x600u + NODE, 8u, d);
    assert_int_equal(cia401_node_on_frame(&node, &req, 0), CIA401_NODE_FRAME_OTHER);
    struct can_frame ans;
    assert_true(pop(&ans));
    assert_int_equal(ans.can_id, 0x580u + NODE);
    assert_int_equal(ans.data[1] | (ans.data[2] << 8), index);
    assert_int_equal(ans.data[3], sub);
    *value = (uint32_t)ans.data[4] | ((uint32_t)ans.data[5] << 8) | ((uint32_t)ans.data[6] << 16) |
             ((uint32_t)ans.data[7] << 24);
    return ans.data[0];
}

/* The identity object 0x1018 answers an expedited upload of each sub-index (hil commission reads it). */
static void test_identity_upload(void **state)
{
    (void)state;
    setup_node();
    struct can_frame f;
    assert_true(pop(&f)); /* boot-up */
    uint32_t v = 0;
    assert_int_equal(sdo_read(0x1018, 0, &v), 0x4F); /* 1 byte */
    assert_int_equal(v, 4);
    const uint32_t want[4] = {CIA401_NODE_VENDOR_ID, CIA401_NODE_PRODUCT_CODE, CIA401_NODE_REVISION,
                              CIA401_NODE_SERIAL_BASE + NODE};
    for (uint8_t sub = 1; sub <= 4u; sub++) {
        assert_int_equal(sdo_read(0x1018, sub, &v), 0x43); /* 4 bytes */
        assert_int_equal(v, want[sub - 1u]);
    }
    assert_int_equal(sdo_read(0x1018, 5, &v), 0x80);
    assert_int_equal(v, 0x06090011u); /* sub-index does not exist */
}

/* Maps TPDO1 = AI1, AI2, DI and RPDO1 = AO, both synchronous, and starts the node. */
static void configure(void)
{
    uint32_t code = 0;
    const struct {
        uint16_t index;
        uint8_t sub;
        unsigned size;
        uint32_t value;
    } w[] = {{0x1800, 1, 4, 0x80000000u | (0x180u + NODE)},
             {0x1A00, 1, 4, 0x64010110u},
             {0x1A00, 2, 4, 0x64010210u},
             {0x1A00, 3, 4, 0x60000108u},
             {0x1A00, 0, 1, 3},
             {0x1800, 2, 1, 1},
             {0x1800, 1, 4, 0x180u + NODE},
             {0x1400, 1, 4, 0x80000000u | (0x200u + NODE)},
             {0x1600, 1, 4, 0x64110110u},
             {0x1600, 0, 1, 1},
             {0x1400, 2, 1, 1},
             {0x1400, 1, 4, 0x200u + NODE},
             {0x1016, 1, 4, (1u << 16) | 300u}};
    for (size_t i = 0; i < sizeof w / sizeof w[0]; i++) {
        assert_int_equal(sdo_write(w[i].index, w[i].sub, w[i].size, w[i].value, &code), 0x60);
    }
    nmt(0x01);
    assert_int_equal(node.nmt_state, 0x05);
}

static void test_pdos_on_sync(void **state)
{
    (void)state;
    setup_node();
    struct can_frame f;
    (void)pop(&f);
    const double ma[2] = {12.0, 3.5}; /* tank 2: an NE 43 failure current */
    cia401_node_set_inputs(&node, ma, 0x01);
    assert_true(pop(&f)); /* EMCY 0x5000, channel bit 1 */
    assert_int_equal(f.can_id, 0x080u + NODE);
    assert_int_equal(f.data[0] | (f.data[1] << 8), 0x5000);
    assert_int_equal(f.data[3], 0x02);
    /* Pre-operational: no TPDO on SYNC. */
    cia401_node_sync(&node);
    assert_false(pop(&f));
    configure();
    cia401_node_sync(&node);
    assert_true(pop(&f));
    assert_int_equal(f.can_id, 0x180u + NODE);
    assert_int_equal(f.can_dlc, 5);
    assert_int_equal((int16_t)(f.data[0] | (f.data[1] << 8)), 12000);
    assert_int_equal((int16_t)(f.data[2] | (f.data[3] << 8)), 3500);
    assert_int_equal(f.data[4], 0x01);
    /* A synchronous RPDO takes effect at the next SYNC. */
    const uint8_t ao[2] = {0x10, 0x27}; /* 10000 = 100 cm^3/s */
    const struct can_frame rpdo = frame_of(0x200u + NODE, 2u, ao);
    (void)cia401_node_on_frame(&node, &rpdo, 0);
    assert_double_near(cia401_node_flow_cm3s(&node), 0.0, 1e-12);
    cia401_node_apply_sync_output(&node);
    assert_double_near(cia401_node_flow_cm3s(&node), 100.0, 1e-9);
}

static void test_consumer_timeout_stops_the_output(void **state)
{
    (void)state;
    setup_node();
    struct can_frame f;
    (void)pop(&f);
    configure();
    const uint8_t ao[2] = {0x10, 0x27};
    const struct can_frame rpdo = frame_of(0x200u + NODE, 2u, ao);
    (void)cia401_node_on_frame(&node, &rpdo, 0);
    cia401_node_apply_sync_output(&node);
    const uint8_t hb = 0x05;
    const struct can_frame master_hb = frame_of(0x701u, 1u, &hb);
    (void)cia401_node_on_frame(&node, &master_hb, 1000000u);
    cia401_node_tick(&node, 1300000u); /* 300 ms: not yet */
    assert_double_near(cia401_node_flow_cm3s(&node), 100.0, 1e-9);
    while (pop(&f)) {
    }
    cia401_node_tick(&node, 1300001u);
    assert_double_near(cia401_node_flow_cm3s(&node), 0.0, 1e-12);
    assert_true(pop(&f));
    assert_int_equal(f.data[0] | (f.data[1] << 8), 0x8130);
    assert_int_equal(node.stats.consumer_timeouts, 1);
    /* Reset node: boot-up, pre-operational, power-on values. */
    nmt(0x81);
    assert_true(pop(&f));
    assert_int_equal(f.can_id, 0x700u + NODE);
    assert_int_equal(node.nmt_state, 0x7F);
    assert_int_equal(node.heartbeat_ms, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_boot_and_sdo_aborts),
        cmocka_unit_test(test_identity_upload),
        cmocka_unit_test(test_pdos_on_sync),
        cmocka_unit_test(test_consumer_timeout_stops_the_output),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
