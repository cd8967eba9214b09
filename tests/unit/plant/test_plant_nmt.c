/* Boot-up, pre-operational, operational and the heartbeat grid of plant_nmt. */
#include "test_util.h"

#include "plant_nmt.h"

#define MS 1000u

static void test_boot_sequence(void **state)
{
    (void)state;
    plant_nmt_t n;
    const plant_nmt_config_t cfg = {.heartbeat_s = 0.1, .preop_s = 0.25};
    assert_int_equal(plant_nmt_init(&n, &cfg), PLANT_NMT_OK);
    plant_nmt_state_t s = PLANT_NMT_STOPPED;
    assert_int_equal(plant_nmt_state(&n, 0), PLANT_NMT_BOOT);
    assert_true(plant_nmt_heartbeat_due(&n, 0, false, &s));
    assert_int_equal(s, PLANT_NMT_BOOT);
    assert_int_equal(plant_nmt_state(&n, 10 * MS), PLANT_NMT_PRE_OPERATIONAL);
    unsigned beats = 0;
    for (unsigned k = 1; k < 100; ++k) {
        const uint64_t t = (uint64_t)k * 10u * MS;
        if (plant_nmt_heartbeat_due(&n, t, false, &s)) {
            ++beats;
            /* On the 100 ms grid, and at once on each NMT change: PRE_OPERATIONAL at the first step after
             * the boot-up, OPERATIONAL at 250 ms. */
            assert_true(t % (100 * MS) == 0 || t == 10 * MS || t == 250 * MS);
            assert_int_equal(s, t < 250 * MS ? PLANT_NMT_PRE_OPERATIONAL : PLANT_NMT_OPERATIONAL);
        }
    }
    assert_int_equal(beats, 11);
}

static void test_silent_node_skips_heartbeats(void **state)
{
    (void)state;
    plant_nmt_t n;
    const plant_nmt_config_t cfg = {.heartbeat_s = 0.1, .preop_s = 0.0};
    assert_int_equal(plant_nmt_init(&n, &cfg), PLANT_NMT_OK);
    plant_nmt_state_t s;
    assert_true(plant_nmt_heartbeat_due(&n, 0, false, &s));
    assert_int_equal(plant_nmt_state(&n, 0), PLANT_NMT_OPERATIONAL);
    assert_false(plant_nmt_heartbeat_due(&n, 100 * MS, true, &s));
    assert_false(plant_nmt_heartbeat_due(&n, 150 * MS, false, &s));
    assert_true(plant_nmt_heartbeat_due(&n, 200 * MS, false, &s));
    assert_int_equal(s, PLANT_NMT_OPERATIONAL);
}

static void test_config_errors(void **state)
{
    (void)state;
    plant_nmt_t n;
    plant_nmt_config_t cfg = {.heartbeat_s = 0.0, .preop_s = 0.0};
    assert_int_equal(plant_nmt_init(&n, &cfg), PLANT_NMT_ERR_HEARTBEAT);
    cfg.heartbeat_s = 0.1;
    cfg.preop_s = -1.0;
    assert_int_equal(plant_nmt_init(&n, &cfg), PLANT_NMT_ERR_PREOP);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_boot_sequence),
        cmocka_unit_test(test_silent_node_skips_heartbeats),
        cmocka_unit_test(test_config_errors),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
