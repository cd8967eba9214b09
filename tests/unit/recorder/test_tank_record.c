/* tank_record: the bus log line is candump -L's, byte for byte (lines as can-utils writes them); LCM
 * datagrams split into channel and payload; the event header is what lcm.EventLog reads; udpm URLs. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <string.h>

#include "tank_record.h"

static void expect_line(const struct can_frame *f, const char *want)
{
    char buf[TANK_RECORD_CANDUMP_LINE_MAX];
    const size_t n = tank_record_candump_line(buf, sizeof buf, 1797460640, 23865, "vcan0", f);
    assert_string_equal(buf, want);
    assert_int_equal(n, strlen(want));
}

static void test_candump_lines(void **state)
{
    (void)state;
    /* A line of a real bus.log (candump -L vcan0): standard ID, 8 bytes, upper case, padded time. */
    const struct can_frame level = {
        .can_id = 0x110, .can_dlc = 8, .data = {0x98, 0x07, 0x90, 0x40, 0, 0, 0, 0}};
    expect_line(&level, "(1797460640.023865) vcan0 110#9807904000000000\n");
    const struct can_frame sync = {.can_id = 0x080, .can_dlc = 1, .data = {0xC4}};
    expect_line(&sync, "(1797460640.023865) vcan0 080#C4\n");
    const struct can_frame empty = {.can_id = 0x7FF, .can_dlc = 0};
    expect_line(&empty, "(1797460640.023865) vcan0 7FF#\n");
    const struct can_frame ext = {.can_id = CAN_EFF_FLAG | 0x1ABCDEF, .can_dlc = 2, .data = {0x0A, 0xFF}};
    expect_line(&ext, "(1797460640.023865) vcan0 01ABCDEF#0AFF\n");
    const struct can_frame rtr = {.can_id = CAN_RTR_FLAG | 0x123, .can_dlc = 3};
    expect_line(&rtr, "(1797460640.023865) vcan0 123#R3\n");
    const struct can_frame rtr0 = {.can_id = CAN_RTR_FLAG | 0x123, .can_dlc = 0};
    expect_line(&rtr0, "(1797460640.023865) vcan0 123#R\n");
    const struct can_frame err = {.can_id = CAN_ERR_FLAG | 0x40, .can_dlc = 8, .data = {0, 4}};
    expect_line(&err, "(1797460640.023865) vcan0 20000040#0004000000000000\n");
    char small[10];
    assert_int_equal(tank_record_candump_line(small, sizeof small, 1, 2, "vcan0", &sync), 0);
    char buf[TANK_RECORD_CANDUMP_LINE_MAX];
    assert_int_equal(tank_record_candump_line(buf, sizeof buf, 1, 2, "a-very-long-name0", &sync), 0);
    assert_int_equal(tank_record_candump_line(buf, sizeof buf, 5, 7, "can0", &sync), 32u);
    assert_string_equal(buf, "(0000000005.000007) can0 080#C4\n");
}

static void test_lcm_datagrams(void **state)
{
    (void)state;
    const uint8_t short_msg[] = {'L', 'C', '0', '2', 0, 0, 0, 5, 'A', 'B', 0, 1, 2, 3};
    const char *channel = NULL;
    size_t channel_len = 0;
    const uint8_t *data = NULL;
    size_t data_len = 0;
    assert_int_equal(
        tank_record_lcm_datagram(short_msg, sizeof short_msg, &channel, &channel_len, &data, &data_len),
        TANK_RECORD_OK);
    assert_int_equal(channel_len, 2);
    assert_memory_equal(channel, "AB", 2);
    assert_int_equal(data_len, 3);
    assert_int_equal(data[2], 3);
    const uint8_t no_payload[] = {'L', 'C', '0', '2', 0, 0, 0, 5, 'A', 0};
    assert_int_equal(
        tank_record_lcm_datagram(no_payload, sizeof no_payload, &channel, &channel_len, &data, &data_len),
        TANK_RECORD_OK);
    assert_int_equal(data_len, 0);
    const uint8_t fragment[] = {'L', 'C', '0', '3', 0, 0, 0, 5, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 2};
    assert_int_equal(
        tank_record_lcm_datagram(fragment, sizeof fragment, &channel, &channel_len, &data, &data_len),
        TANK_RECORD_FRAGMENT);
    const uint8_t unterminated[] = {'L', 'C', '0', '2', 0, 0, 0, 5, 'A', 'B'};
    assert_int_equal(
        tank_record_lcm_datagram(unterminated, sizeof unterminated, &channel, &channel_len, &data, &data_len),
        TANK_RECORD_BAD);
    const uint8_t empty_channel[] = {'L', 'C', '0', '2', 0, 0, 0, 5, 0, 1};
    assert_int_equal(tank_record_lcm_datagram(empty_channel, sizeof empty_channel, &channel, &channel_len,
                                              &data, &data_len),
                     TANK_RECORD_BAD);
    const uint8_t other[] = {'X', 'C', '0', '2', 0, 0, 0, 5, 'A', 0};
    assert_int_equal(tank_record_lcm_datagram(other, sizeof other, &channel, &channel_len, &data, &data_len),
                     TANK_RECORD_BAD);
    assert_int_equal(tank_record_lcm_datagram(other, 7, &channel, &channel_len, &data, &data_len),
                     TANK_RECORD_BAD);
}

static void test_event_header(void **state)
{
    (void)state;
    /* The first event of a run.lcmlog written by lcm.EventLog (bytes read back from one). */
    const uint8_t want[TANK_RECORD_EVENT_HEADER] = {
        0xed, 0xa1, 0xda, 0x01,                         /* sync word */
        0,    0,    0,    0,    0,    0,    0,    0,    /* event number 0 */
        0,    0x06, 0x62, 0xc7, 0xe2, 0xce, 0xf6, 0x4e, /* timestamp, us */
        0,    0,    0,    0x10,                         /* channel length */
        0,    0,    0,    0xb9,                         /* data length */
    };
    uint8_t got[TANK_RECORD_EVENT_HEADER];
    tank_record_event_header(got, 0, 0x000662c7e2cef64e, 16, 0xb9);
    assert_memory_equal(got, want, sizeof got);
    tank_record_event_header(got, 0x0102030405060708u, 1, 2, 3);
    assert_int_equal(got[4], 1);
    assert_int_equal(got[11], 8);
}

static void test_udpm_urls(void **state)
{
    (void)state;
    tank_record_udpm_t u;
    tank_error_t err;
    assert_true(tank_record_parse_udpm("udpm://239.255.76.67:59189?ttl=0&recv_buf_size=4194304", &u, &err));
    assert_int_equal(u.group, 0xEFFF4C43u);
    assert_int_equal(u.port, 59189);
    assert_int_equal(u.recv_buf_size, 4194304u);
    assert_true(tank_record_parse_udpm("", &u, &err));
    assert_int_equal(u.port, 7667);
    assert_int_equal(u.recv_buf_size, 0);
    assert_true(tank_record_parse_udpm("udpm://239.1.2.3:9000", &u, &err));
    assert_int_equal(u.group, 0xEF010203u);
    assert_false(tank_record_parse_udpm("file:///tmp/x.log", &u, &err));
    assert_non_null(strstr(err.message, "only udpm://"));
    assert_false(tank_record_parse_udpm("udpm://10.0.0.1:9000", &u, &err));
    assert_non_null(strstr(err.message, "multicast"));
    assert_false(tank_record_parse_udpm("udpm://239.1.2.3:99999", &u, &err));
    assert_non_null(strstr(err.message, "port"));
    assert_false(tank_record_parse_udpm("udpm://239.1.2.3:9000?recv_buf_size=-5", &u, &err));
    assert_non_null(strstr(err.message, "recv_buf_size"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_candump_lines),
        cmocka_unit_test(test_lcm_datagrams),
        cmocka_unit_test(test_event_header),
        cmocka_unit_test(test_udpm_urls),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
