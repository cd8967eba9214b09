/* E2E Profile 11 style protection: CRC, alive counter, every receiver verdict, timeout with a fake clock. */
#include "test_util.h"

#include <string.h>

#include "e2e.h"

#define DATA_ID 0x110u
#define TIMEOUT_US 50000u

static void test_crc_check_value(void **state)
{
    (void)state;
    const uint8_t check[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
    assert_int_equal(e2e_crc8_j1850(check, sizeof check), 0x4B);
    /* SAE J1850 reference vectors (AUTOSAR CRC library specification). */
    const uint8_t zeros[4] = {0, 0, 0, 0};
    assert_int_equal(e2e_crc8_j1850(zeros, sizeof zeros), 0x59);
    const uint8_t v2[3] = {0xF2, 0x01, 0x83};
    assert_int_equal(e2e_crc8_j1850(v2, sizeof v2), 0x37);
    const uint8_t ff[4] = {0xFF, 0xFF, 0xFF, 0xFF};
    assert_int_equal(e2e_crc8_j1850(ff, sizeof ff), 0x74);
    assert_int_equal(e2e_crc8_j1850(NULL, 0), 0x00);
}

/* Independent bitwise reference (MSB first, poly 0x1D) for the table-driven implementation. */
static uint8_t ref_crc8(const uint8_t *data, size_t len)
{
    uint8_t crc = 0xFFu;
    for (size_t i = 0; i < len; i++) {
        crc = (uint8_t)(crc ^ data[i]);
        for (int bit = 0; bit < 8; bit++) {
            const unsigned shifted = ((unsigned)crc << 1) & 0xFFu;
            crc = (uint8_t)((crc & 0x80u) != 0u ? shifted ^ 0x1Du : shifted);
        }
    }
    return (uint8_t)(crc ^ 0xFFu);
}

static void test_crc_autosar_check_values(void **state)
{
    (void)state;
    /* The full AUTOSAR SWS CRC Library table for CRC-8 SAE J1850. */
    const uint8_t a[4] = {0x0F, 0xAA, 0x00, 0x55};
    assert_int_equal(e2e_crc8_j1850(a, sizeof a), 0x79);
    const uint8_t b[4] = {0x00, 0xFF, 0x55, 0x11};
    assert_int_equal(e2e_crc8_j1850(b, sizeof b), 0xB8);
    const uint8_t c[9] = {0x33, 0x22, 0x55, 0xAA, 0xBB, 0xCC, 0xDD, 0xEE, 0xFF};
    assert_int_equal(e2e_crc8_j1850(c, sizeof c), 0xCB);
    const uint8_t d[3] = {0x92, 0x6B, 0x55};
    assert_int_equal(e2e_crc8_j1850(d, sizeof d), 0x8C);
}

static void test_crc_matches_bitwise_reference_on_all_short_messages(void **state)
{
    (void)state;
    for (unsigned x = 0; x < 65536u; x++) {
        const uint8_t m[2] = {(uint8_t)(x & 0xFFu), (uint8_t)(x >> 8)};
        assert_int_equal(e2e_crc8_j1850(m, 2), ref_crc8(m, 2));
        if (x < 256u) {
            assert_int_equal(e2e_crc8_j1850(m, 1), ref_crc8(m, 1));
        }
    }
    /* Every frame length with a pseudo-random fill, through the payload CRC as the frames use it. */
    uint32_t seed = 12345u;
    for (int n = 0; n < 2000; n++) {
        uint8_t payload[8];
        for (size_t i = 0; i < sizeof payload; i++) {
            seed = seed * 1103515245u + 12345u;
            payload[i] = (uint8_t)(seed >> 16);
        }
        const uint16_t id = (uint16_t)(seed >> 8);
        for (size_t len = 1; len <= 8; len++) {
            uint8_t manual[9] = {(uint8_t)(id & 0xFFu), (uint8_t)(id >> 8)};
            memcpy(manual + 2, payload + 1, len - 1);
            assert_int_equal(e2e_payload_crc(id, payload, len), ref_crc8(manual, len + 1));
        }
    }
}

static void test_payload_crc_covers_data_id_then_bytes(void **state)
{
    (void)state;
    const uint8_t payload[8] = {0x00, 0x13, 0x37, 0x42, 0, 0, 0, 0xA5};
    const uint8_t manual[9] = {DATA_ID & 0xFF, DATA_ID >> 8, 0x13, 0x37, 0x42, 0, 0, 0, 0xA5};
    assert_int_equal(e2e_payload_crc(DATA_ID, payload, sizeof payload),
                     e2e_crc8_j1850(manual, sizeof manual));
    /* A different data ID (a frame on the wrong ID) gives a different CRC. */
    assert_int_not_equal(e2e_payload_crc(DATA_ID, payload, 8), e2e_payload_crc(DATA_ID + 1u, payload, 8));
}

static void test_protect_writes_counter_and_crc_and_keeps_high_nibble(void **state)
{
    (void)state;
    e2e_tx_t tx;
    e2e_tx_init(&tx);
    uint8_t p[8] = {0xEE, 0xA0, 1, 2, 3, 4, 5, 6};
    assert_true(e2e_protect(&tx, DATA_ID, p, sizeof p));
    assert_int_equal(p[1], 0xA0);
    assert_int_equal(p[0], e2e_payload_crc(DATA_ID, p, sizeof p));
    assert_true(e2e_protect(&tx, DATA_ID, p, sizeof p));
    assert_int_equal(p[1], 0xA1);
}

static void test_protect_counter_wraps_14_to_0(void **state)
{
    (void)state;
    e2e_tx_t tx;
    e2e_tx_init(&tx);
    uint8_t p[4] = {0};
    for (unsigned i = 0; i <= 14u; ++i) {
        assert_true(e2e_protect(&tx, DATA_ID, p, sizeof p));
        assert_int_equal(p[1] & 0x0F, i);
    }
    assert_true(e2e_protect(&tx, DATA_ID, p, sizeof p));
    assert_int_equal(p[1] & 0x0F, 0);
}

static void test_protect_rejects_bad_length(void **state)
{
    (void)state;
    e2e_tx_t tx;
    e2e_tx_init(&tx);
    uint8_t p[9] = {0x11, 0x22};
    assert_false(e2e_protect(&tx, DATA_ID, p, 1));
    assert_false(e2e_protect(&tx, DATA_ID, p, 9));
    assert_false(e2e_protect(&tx, DATA_ID, NULL, 8));
    assert_int_equal(p[0], 0x11);
    assert_int_equal(tx.counter, 0);
}

static e2e_checker_t make_checker(uint8_t max_delta)
{
    e2e_checker_t c;
    const e2e_checker_config_t cfg = {.data_id = DATA_ID, .timeout_us = TIMEOUT_US, .max_delta = max_delta};
    assert_true(e2e_checker_init(&c, &cfg));
    return c;
}

/* A valid frame with the given counter. */
static void frame_with_counter(uint8_t *p, uint8_t counter)
{
    memset(p, 0, 8);
    p[1] = (uint8_t)(0x50u | counter);
    p[2] = 0x77;
    p[0] = e2e_payload_crc(DATA_ID, p, 8);
}

static void test_checker_init_rejects_bad_config(void **state)
{
    (void)state;
    e2e_checker_t c;
    e2e_checker_config_t cfg = {.data_id = DATA_ID, .timeout_us = 0, .max_delta = 0};
    assert_false(e2e_checker_init(&c, &cfg));
    cfg.max_delta = 15;
    assert_false(e2e_checker_init(&c, &cfg));
    assert_false(e2e_checker_init(&c, NULL));
}

static void test_verdicts_initial_ok_repeated(void **state)
{
    (void)state;
    e2e_checker_t c = make_checker(1);
    uint8_t p[8];
    e2e_result_t r;
    frame_with_counter(p, 7);
    assert_int_equal(e2e_check(&c, p, 8, 0, &r), E2E_INITIAL);
    assert_int_equal(r.counter, 7);
    frame_with_counter(p, 8);
    assert_int_equal(e2e_check(&c, p, 8, 10, &r), E2E_OK);
    assert_int_equal(r.lost_frames, 0);
    assert_int_equal(e2e_check(&c, p, 8, 20, &r), E2E_REPEATED);
    const e2e_counters_t *n = e2e_checker_counters(&c);
    assert_int_equal(n->verdicts[E2E_INITIAL], 1);
    assert_int_equal(n->verdicts[E2E_OK], 1);
    assert_int_equal(n->verdicts[E2E_REPEATED], 1);
}

static void test_counter_wrap_14_to_0_is_ok(void **state)
{
    (void)state;
    e2e_checker_t c = make_checker(1);
    uint8_t p[8];
    frame_with_counter(p, 14);
    assert_int_equal(e2e_check(&c, p, 8, 0, NULL), E2E_INITIAL);
    frame_with_counter(p, 0);
    assert_int_equal(e2e_check(&c, p, 8, 10, NULL), E2E_OK);
}

static void test_wrong_sequence_counts_lost_frames(void **state)
{
    (void)state;
    e2e_checker_t c = make_checker(1);
    uint8_t p[8];
    e2e_result_t r;
    frame_with_counter(p, 12);
    assert_int_equal(e2e_check(&c, p, 8, 0, &r), E2E_INITIAL);
    /* 12 -> 2 across the wrap: 13, 14, 0, 1 lost. */
    frame_with_counter(p, 2);
    assert_int_equal(e2e_check(&c, p, 8, 10, &r), E2E_WRONG_SEQUENCE);
    assert_int_equal(r.lost_frames, 4);
    assert_int_equal(e2e_checker_counters(&c)->lost_frames, 4);
    /* The jump became the new reference. */
    frame_with_counter(p, 3);
    assert_int_equal(e2e_check(&c, p, 8, 20, &r), E2E_OK);
}

static void test_lost_frames_within_max_delta_are_ok(void **state)
{
    (void)state;
    e2e_checker_t c = make_checker(3);
    uint8_t p[8];
    e2e_result_t r;
    frame_with_counter(p, 0);
    assert_int_equal(e2e_check(&c, p, 8, 0, &r), E2E_INITIAL);
    frame_with_counter(p, 3);
    assert_int_equal(e2e_check(&c, p, 8, 10, &r), E2E_OK);
    assert_int_equal(r.lost_frames, 2);
    frame_with_counter(p, 7);
    assert_int_equal(e2e_check(&c, p, 8, 20, &r), E2E_WRONG_SEQUENCE);
    assert_int_equal(r.lost_frames, 3);
    assert_int_equal(e2e_checker_counters(&c)->lost_frames, 5);
}

static void test_crc_error_keeps_reference(void **state)
{
    (void)state;
    e2e_checker_t c = make_checker(1);
    uint8_t p[8];
    frame_with_counter(p, 4);
    assert_int_equal(e2e_check(&c, p, 8, 0, NULL), E2E_INITIAL);
    frame_with_counter(p, 5);
    p[5] ^= 0x01; /* one flipped bit */
    assert_int_equal(e2e_check(&c, p, 8, 10, NULL), E2E_CRC_ERROR);
    frame_with_counter(p, 5);
    assert_int_equal(e2e_check(&c, p, 8, 20, NULL), E2E_OK);
    assert_int_equal(e2e_checker_counters(&c)->verdicts[E2E_CRC_ERROR], 1);
}

static void test_short_payload_is_crc_error(void **state)
{
    (void)state;
    e2e_checker_t c = make_checker(1);
    uint8_t p[8] = {0};
    assert_int_equal(e2e_check(&c, p, 1, 0, NULL), E2E_CRC_ERROR);
    assert_int_equal(e2e_check(&c, NULL, 8, 0, NULL), E2E_CRC_ERROR);
}

static void test_counter_15_is_wrong_sequence(void **state)
{
    (void)state;
    e2e_checker_t c = make_checker(1);
    uint8_t p[8];
    frame_with_counter(p, 3);
    assert_int_equal(e2e_check(&c, p, 8, 0, NULL), E2E_INITIAL);
    frame_with_counter(p, 15);
    assert_int_equal(e2e_check(&c, p, 8, 10, NULL), E2E_WRONG_SEQUENCE);
    frame_with_counter(p, 4);
    assert_int_equal(e2e_check(&c, p, 8, 20, NULL), E2E_OK);
}

static void test_timeout_with_fake_clock(void **state)
{
    (void)state;
    e2e_checker_t c = make_checker(1);
    uint8_t p[8];
    uint64_t now_us = 1000000u;
    /* Never-seen stream: supervision starts at the first poll. */
    assert_int_equal(e2e_poll_timeout(&c, now_us), E2E_OK);
    now_us += TIMEOUT_US;
    assert_int_equal(e2e_poll_timeout(&c, now_us), E2E_OK);
    now_us += 1u;
    assert_int_equal(e2e_poll_timeout(&c, now_us), E2E_TIMEOUT);
    assert_int_equal(e2e_poll_timeout(&c, now_us + 10u), E2E_TIMEOUT);
    assert_true(e2e_checker_timed_out(&c));
    assert_int_equal(e2e_checker_counters(&c)->verdicts[E2E_TIMEOUT], 1); /* one episode */

    frame_with_counter(p, 9);
    assert_int_equal(e2e_check(&c, p, 8, now_us, NULL), E2E_INITIAL);
    assert_false(e2e_checker_timed_out(&c));
    assert_int_equal(e2e_poll_timeout(&c, now_us + TIMEOUT_US), E2E_OK);
    /* A repeated frame is not new data: it does not refresh the timeout. */
    assert_int_equal(e2e_check(&c, p, 8, now_us + TIMEOUT_US, NULL), E2E_REPEATED);
    assert_int_equal(e2e_poll_timeout(&c, now_us + TIMEOUT_US + 1u), E2E_TIMEOUT);
    assert_int_equal(e2e_checker_counters(&c)->verdicts[E2E_TIMEOUT], 2);
    /* After a timeout the next frame re-synchronises, even if its counter follows on. */
    frame_with_counter(p, 10);
    assert_int_equal(e2e_check(&c, p, 8, now_us + TIMEOUT_US + 2u, NULL), E2E_INITIAL);
}

static void test_gap_without_poll_resyncs_and_counts(void **state)
{
    (void)state;
    e2e_checker_t c = make_checker(1);
    uint8_t p[8];
    frame_with_counter(p, 3);
    assert_int_equal(e2e_check(&c, p, 8, 0, NULL), E2E_INITIAL);
    /* 16 frames later the counter looks like a step of 1; only the time shows the gap. */
    frame_with_counter(p, 4);
    assert_int_equal(e2e_check(&c, p, 8, TIMEOUT_US + 1u, NULL), E2E_INITIAL);
    assert_int_equal(e2e_checker_counters(&c)->verdicts[E2E_TIMEOUT], 1);
    frame_with_counter(p, 5);
    assert_int_equal(e2e_check(&c, p, 8, TIMEOUT_US + 2u, NULL), E2E_OK);
}

static void test_timeout_disabled_and_clock_step_back(void **state)
{
    (void)state;
    e2e_checker_t c;
    const e2e_checker_config_t cfg = {.data_id = DATA_ID, .timeout_us = 0, .max_delta = 1};
    assert_true(e2e_checker_init(&c, &cfg));
    assert_int_equal(e2e_poll_timeout(&c, 0), E2E_OK);
    assert_int_equal(e2e_poll_timeout(&c, UINT64_MAX), E2E_OK);

    e2e_checker_t d = make_checker(1);
    e2e_checker_refresh(&d, 5000000u);
    assert_int_equal(e2e_poll_timeout(&d, 1000u), E2E_OK);
    assert_int_equal(e2e_poll_timeout(&d, 5000000u + TIMEOUT_US + 1u), E2E_TIMEOUT);
}

static void test_event_driven_stream_resyncs_after_gap(void **state)
{
    (void)state;
    e2e_checker_t c;
    const e2e_checker_config_t cfg = {
        .data_id = DATA_ID, .timeout_us = TIMEOUT_US, .max_delta = 1, .event_driven = true};
    assert_true(e2e_checker_init(&c, &cfg));
    uint8_t p[8];
    frame_with_counter(p, 0);
    assert_int_equal(e2e_check(&c, p, 8, 0, NULL), E2E_INITIAL);
    /* Within the gap a second sender process starting at 0 again is a repetition ... */
    assert_int_equal(e2e_check(&c, p, 8, TIMEOUT_US, NULL), E2E_REPEATED);
    /* ... later it is a new command. Silence never reports TIMEOUT. */
    assert_int_equal(e2e_poll_timeout(&c, 10u * TIMEOUT_US), E2E_OK);
    assert_int_equal(e2e_check(&c, p, 8, 10u * TIMEOUT_US, NULL), E2E_INITIAL);
    frame_with_counter(p, 1);
    assert_int_equal(e2e_check(&c, p, 8, 10u * TIMEOUT_US + 1u, NULL), E2E_OK);
    assert_int_equal(e2e_checker_counters(&c)->verdicts[E2E_TIMEOUT], 0);
}

static void test_verdict_names(void **state)
{
    (void)state;
    assert_string_equal(e2e_verdict_name(E2E_OK), "OK");
    assert_string_equal(e2e_verdict_name(E2E_WRONG_SEQUENCE), "WRONG_SEQUENCE");
    assert_string_equal(e2e_verdict_name(E2E_TIMEOUT), "TIMEOUT");
    assert_string_equal(e2e_verdict_name(E2E_VERDICT_COUNT), "INVALID");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_crc_check_value),
        cmocka_unit_test(test_crc_autosar_check_values),
        cmocka_unit_test(test_crc_matches_bitwise_reference_on_all_short_messages),
        cmocka_unit_test(test_payload_crc_covers_data_id_then_bytes),
        cmocka_unit_test(test_protect_writes_counter_and_crc_and_keeps_high_nibble),
        cmocka_unit_test(test_protect_counter_wraps_14_to_0),
        cmocka_unit_test(test_protect_rejects_bad_length),
        cmocka_unit_test(test_checker_init_rejects_bad_config),
        cmocka_unit_test(test_verdicts_initial_ok_repeated),
        cmocka_unit_test(test_counter_wrap_14_to_0_is_ok),
        cmocka_unit_test(test_wrong_sequence_counts_lost_frames),
        cmocka_unit_test(test_lost_frames_within_max_delta_are_ok),
        cmocka_unit_test(test_crc_error_keeps_reference),
        cmocka_unit_test(test_short_payload_is_crc_error),
        cmocka_unit_test(test_counter_15_is_wrong_sequence),
        cmocka_unit_test(test_timeout_with_fake_clock),
        cmocka_unit_test(test_gap_without_poll_resyncs_and_counts),
        cmocka_unit_test(test_timeout_disabled_and_clock_step_back),
        cmocka_unit_test(test_event_driven_stream_resyncs_after_gap),
        cmocka_unit_test(test_verdict_names),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
