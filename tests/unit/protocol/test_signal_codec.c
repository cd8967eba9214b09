/* signal_codec: both byte orders, signed raw values, scaling, and refused layouts. The expected bytes are
 * cantools' encoding of protocol/vendor/example_rig.dbc (tests/python/hil/test_vendor_map.py checks the
 * same frames against cantools itself). */
#include "test_util.h"

#include <string.h>

#include "signal_codec.h"

/* LT1_PV.LevelMM in cm: big endian, signed, 16 bits from bit 15, 0.1 mm -> 0.01 cm, offset -10 mm. */
static const signal_codec_t LEVEL_CM = {.can_id = 0x631,
                                        .dlc = 4,
                                        .start_bit = 15,
                                        .length = 16,
                                        .order = SIGNAL_CODEC_BIG_ENDIAN,
                                        .is_signed = true,
                                        .factor = 0.01,
                                        .offset = -1.0,
                                        .min = -10.0,
                                        .max = 60.0,
                                        .cycle_ms = 10};

static void big_endian_signed_matches_cantools(void **state)
{
    (void)state;
    /* cantools: {'Status': 0, 'LevelMM': 123.4} -> 00 05 36 00; {'Status': 3, 'LevelMM': -5.5} -> 03 00 2d 00
     */
    const uint8_t a[4] = {0x00, 0x05, 0x36, 0x00};
    double cm = 0.0;
    assert_int_equal(signal_codec_decode(&LEVEL_CM, a, 4, &cm), SIGNAL_CODEC_OK);
    assert_double_near(cm, 12.34, 1e-9);
    const uint8_t b[4] = {0x03, 0x00, 0x2d, 0x00};
    assert_int_equal(signal_codec_decode(&LEVEL_CM, b, 4, &cm), SIGNAL_CODEC_OK);
    assert_double_near(cm, -0.55, 1e-9);
    uint8_t out[4] = {0x03, 0, 0, 0};
    assert_int_equal(signal_codec_encode(&LEVEL_CM, -0.55, out), SIGNAL_CODEC_OK);
    assert_memory_equal(out, b, 4); /* the status byte is kept */
    /* A negative raw value: -1.0 cm - offset = 0 raw; -2 cm = raw -100 = 0xFF9C. */
    memset(out, 0, sizeof out);
    assert_int_equal(signal_codec_encode(&LEVEL_CM, -2.0, out), SIGNAL_CODEC_OK);
    assert_int_equal(out[1], 0xFF);
    assert_int_equal(out[2], 0x9C);
    int64_t raw = 0;
    assert_int_equal(signal_codec_get_raw(&LEVEL_CM, out, 4, &raw), SIGNAL_CODEC_OK);
    assert_int_equal(raw, -100);
}

static void big_endian_across_bytes_and_little_endian_bits(void **state)
{
    (void)state;
    /* DRIVE_STATUS: Running bit 0, Tripped bit 1 (little endian); FlowMeas 23|16@0+ (0.005):
     * cantools {'Running': 1, 'Tripped': 0, 'FlowMeas': 250.125} -> 01 00 c3 69 00 00 00 00 */
    const signal_codec_t flow = {.can_id = 0x210,
                                 .dlc = 8,
                                 .start_bit = 23,
                                 .length = 16,
                                 .order = SIGNAL_CODEC_BIG_ENDIAN,
                                 .factor = 0.005};
    const signal_codec_t running = {.can_id = 0x210, .dlc = 8, .start_bit = 0, .length = 1, .factor = 1.0};
    const signal_codec_t tripped = {.can_id = 0x210, .dlc = 8, .start_bit = 1, .length = 1, .factor = 1.0};
    assert_int_equal(signal_codec_check(&flow, "flow", NULL), SIGNAL_CODEC_OK);
    uint8_t data[8] = {0};
    assert_int_equal(signal_codec_encode(&flow, 250.125, data), SIGNAL_CODEC_OK);
    assert_int_equal(signal_codec_encode(&running, 1.0, data), SIGNAL_CODEC_OK);
    assert_int_equal(signal_codec_encode(&tripped, 0.0, data), SIGNAL_CODEC_OK);
    const uint8_t expected[8] = {0x01, 0x00, 0xc3, 0x69, 0, 0, 0, 0};
    assert_memory_equal(data, expected, 8);
    double v = 0.0;
    assert_int_equal(signal_codec_decode(&flow, data, 8, &v), SIGNAL_CODEC_OK);
    assert_double_near(v, 250.125, 1e-9);
    /* A 12-bit little-endian signal straddling bytes 1 and 2, from bit 12: raw 0xABC. */
    const signal_codec_t le12 = {.can_id = 1, .dlc = 3, .start_bit = 12, .length = 12, .factor = 1.0};
    uint8_t le[3] = {0};
    assert_int_equal(signal_codec_encode(&le12, (double)0xABC, le), SIGNAL_CODEC_OK);
    assert_int_equal(le[1], 0xC0);
    assert_int_equal(le[2], 0xAB);
}

static void encode_refuses_what_the_signal_cannot_carry(void **state)
{
    (void)state;
    uint8_t data[4] = {0x11, 0x22, 0x33, 0x44};
    assert_int_equal(signal_codec_encode(&LEVEL_CM, NAN, data), SIGNAL_CODEC_ERR_RANGE);
    assert_int_equal(signal_codec_encode(&LEVEL_CM, 60.5, data), SIGNAL_CODEC_ERR_RANGE);
    const signal_codec_t u8 = {.can_id = 1, .dlc = 1, .start_bit = 0, .length = 8, .factor = 1.0};
    assert_int_equal(signal_codec_encode(&u8, 256.0, data), SIGNAL_CODEC_ERR_RANGE);
    assert_int_equal(signal_codec_encode(&u8, -1.0, data), SIGNAL_CODEC_ERR_RANGE);
    const uint8_t untouched[4] = {0x11, 0x22, 0x33, 0x44};
    assert_memory_equal(data, untouched, 4);
    double v;
    assert_int_equal(signal_codec_decode(&LEVEL_CM, data, 3, &v), SIGNAL_CODEC_ERR_DLC);
}

static void bad_layouts_are_refused_with_a_reason(void **state)
{
    (void)state;
    tank_error_t err;
    signal_codec_t s = LEVEL_CM;
    s.start_bit = 31; /* big endian from bit 31 runs into byte 4 of a 4-byte frame */
    assert_int_equal(signal_codec_check(&s, "vendor.h1", &err), SIGNAL_CODEC_ERR_LAYOUT);
    assert_non_null(strstr(err.message, "vendor.h1"));
    assert_non_null(strstr(err.message, "run past"));
    s = LEVEL_CM;
    s.order = SIGNAL_CODEC_LITTLE_ENDIAN;
    s.start_bit = 24; /* 24 + 16 > 32 */
    assert_int_equal(signal_codec_check(&s, "x", &err), SIGNAL_CODEC_ERR_LAYOUT);
    s = LEVEL_CM;
    s.factor = 0.0;
    assert_int_equal(signal_codec_check(&s, "x", &err), SIGNAL_CODEC_ERR_LAYOUT);
    assert_non_null(strstr(err.message, "factor"));
    s = LEVEL_CM;
    s.can_id = 0x800;
    assert_int_equal(signal_codec_check(&s, "x", &err), SIGNAL_CODEC_ERR_LAYOUT);
    s = LEVEL_CM;
    s.length = 33;
    assert_int_equal(signal_codec_check(&s, "x", &err), SIGNAL_CODEC_ERR_LAYOUT);
    s = LEVEL_CM;
    s.dlc = 9;
    assert_int_equal(signal_codec_check(&s, "x", &err), SIGNAL_CODEC_ERR_LAYOUT);
}

static void parse_reads_the_vendor_map_text(void **state)
{
    (void)state;
    signal_codec_t s;
    tank_error_t err;
    assert_int_equal(signal_codec_parse("id=0x631 dlc=4 start=15 length=16 order=big signed=1 factor=0.01 "
                                        "offset=-1 min=-10 max=60 cycle_ms=10",
                                        &s, "vendor.h1", &err),
                     SIGNAL_CODEC_OK);
    assert_int_equal(s.can_id, 0x631);
    assert_int_equal(s.order, SIGNAL_CODEC_BIG_ENDIAN);
    assert_true(s.is_signed);
    assert_double_near(s.factor, 0.01, 0.0);
    assert_double_near(s.offset, -1.0, 0.0);
    assert_int_equal(s.cycle_ms, 10);
    assert_int_equal(signal_codec_parse("id=0x631 dlc=4 start=15 length=16", &s, "vendor.h1", &err),
                     SIGNAL_CODEC_ERR_PARSE);
    assert_non_null(strstr(err.message, "order"));
    assert_int_equal(signal_codec_parse("id=0x631 dlc=4 start=15 length=16 order=sideways", &s, "k", &err),
                     SIGNAL_CODEC_ERR_PARSE);
    assert_non_null(strstr(err.message, "order=sideways"));
    assert_int_equal(signal_codec_parse("id=0x631 dlc=4 start=15 length=16 order=big bogus=1", &s, "k", &err),
                     SIGNAL_CODEC_ERR_PARSE);
    assert_int_equal(
        signal_codec_parse("id=0x631 dlc=4 start=15 length=16 order=big factor=abc", &s, "k", &err),
        SIGNAL_CODEC_ERR_PARSE);
    assert_int_equal(signal_codec_parse("id=0x631 dlc=4 start=23 length=17 order=big", &s, "k", &err),
                     SIGNAL_CODEC_ERR_LAYOUT);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(big_endian_signed_matches_cantools),
        cmocka_unit_test(big_endian_across_bytes_and_little_endian_bits),
        cmocka_unit_test(encode_refuses_what_the_signal_cannot_carry),
        cmocka_unit_test(bad_layouts_are_refused_with_a_reason),
        cmocka_unit_test(parse_reads_the_vendor_map_text),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
