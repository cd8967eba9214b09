/* can_bus on a real SocketCAN interface (vcan0; run inside scripts/vcan-sandbox, CTest label "vcan"):
 * frames reach candump with the right bytes, cansend frames arrive with a kernel timestamp, two sockets see
 * each other but not themselves, filters hold, errors name the problem, the kernel's drop count arrives. */
#include "test_util.h"

#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "can_bus.h"
#include "rig.h"

#define IFACE "vcan0"

static uint64_t realtime_us(void)
{
    struct timespec ts;
    assert_int_equal(clock_gettime(CLOCK_REALTIME, &ts), 0);
    return (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
}

static void open_ok(can_bus_t *bus, const canid_t *ids, size_t n)
{
    tank_error_t err;
    const can_bus_status_t st = can_bus_open(bus, IFACE, ids, n, &err);
    if (st != CAN_BUS_OK) {
        fail_msg("can_bus_open(%s): %s", IFACE, err.message);
    }
}

/* Drains frames still queued from an earlier test. */
static void drain(can_bus_t *bus)
{
    struct can_frame f;
    while (can_bus_recv(bus, &f, NULL, 0, NULL) != CAN_BUS_TIMEOUT) {
    }
}

static void test_c_frame_reaches_candump(void **state)
{
    (void)state;
    FILE *dump = popen("timeout 5 candump -L -n 1 " IFACE ",110:7FF", "r");
    assert_non_null(dump);
    usleep(300000); /* candump needs its socket bound before the frame goes out */
    can_bus_t bus;
    open_ok(&bus, NULL, 0);
    rig_tx_state_t tx;
    rig_tx_init(&tx);
    const rig_msg_t m = {.kind = RIG_MSG_LEVEL, .node = RIG_NODE_LEVEL1, .level = {.level_cm = 13.601}};
    struct can_frame f;
    assert_int_equal(rig_encode(&m, &tx, &f, NULL), RIG_OK);
    assert_int_equal(can_bus_send(&bus, &f, NULL), CAN_BUS_OK);
    assert_int_equal(can_bus_stats(&bus)->tx_frames, 1);
    char line[256] = {0};
    assert_non_null(fgets(line, sizeof line, dump));
    assert_int_equal(pclose(dump), 0);
    char expected[64];
    int n = snprintf(expected, sizeof expected, IFACE " 110#");
    for (int i = 0; i < f.can_dlc; ++i) {
        n += snprintf(expected + n, sizeof expected - (size_t)n, "%02X", f.data[i]);
    }
    if (strstr(line, expected) == NULL) {
        fail_msg("candump printed '%s', expected '%s'", line, expected);
    }
    can_bus_close(&bus);
}

static void test_cansend_frame_has_kernel_timestamp(void **state)
{
    (void)state;
    can_bus_t bus;
    const canid_t ids[] = {0x111};
    open_ok(&bus, ids, 1);
    drain(&bus);
    assert_int_equal(system("cansend " IFACE " 111#0102030405060708"), 0);
    struct can_frame f;
    uint64_t ts_us = 0;
    assert_int_equal(can_bus_recv(&bus, &f, &ts_us, 2000, NULL), CAN_BUS_OK);
    const uint64_t now_us = realtime_us();
    assert_int_equal(f.can_id, 0x111);
    assert_int_equal(f.can_dlc, 8);
    assert_int_equal(f.data[7], 0x08);
    if (ts_us == 0u || ts_us > now_us || now_us - ts_us > 1000000u) {
        fail_msg("kernel timestamp %llu us is not within 1 s before CLOCK_REALTIME %llu us",
                 (unsigned long long)ts_us, (unsigned long long)now_us);
    }
    assert_int_equal(can_bus_stats(&bus)->rx_frames, 1);
    can_bus_close(&bus);
}

/* A frame read 200 ms after it was sent carries the kernel's receive time, not the read's: its age
 * (can_bus_age_us, what tank-controller maps into controller time) is the delay, within scheduling slack. */
static void test_kernel_timestamp_precedes_the_dequeue_by_the_delay(void **state)
{
    (void)state;
    can_bus_t rx;
    can_bus_t tx;
    const canid_t ids[] = {0x112};
    open_ok(&rx, ids, 1);
    open_ok(&tx, ids, 0);
    drain(&rx);
    const struct can_frame out = {.can_id = 0x112, .can_dlc = 1, .data = {0x5A}};
    const uint64_t sent_us = realtime_us();
    assert_int_equal(can_bus_send(&tx, &out, NULL), CAN_BUS_OK);
    const struct timespec delay = {.tv_sec = 0, .tv_nsec = 200000000};
    assert_int_equal(nanosleep(&delay, NULL), 0);
    struct can_frame f;
    uint64_t ts_us = 0;
    assert_int_equal(can_bus_recv(&rx, &f, &ts_us, 0, NULL), CAN_BUS_OK);
    const uint64_t age_us = can_bus_age_us(ts_us);
    const uint64_t read_us = realtime_us();
    assert_int_equal(f.can_id, 0x112);
    if (ts_us < sent_us || read_us - ts_us < 200000u || age_us < 200000u || age_us > 1200000u) {
        fail_msg("sent at %llu us, kernel time %llu us, read at %llu us, age %llu us: the kernel time must "
                 "precede "
                 "the read by the 200 ms delay",
                 (unsigned long long)sent_us, (unsigned long long)ts_us, (unsigned long long)read_us,
                 (unsigned long long)age_us);
    }
    can_bus_close(&rx);
    can_bus_close(&tx);
}

static void test_filter_and_loopback(void **state)
{
    (void)state;
    can_bus_t rx;
    can_bus_t tx;
    const canid_t ids[] = {0x100, 0x120};
    open_ok(&rx, ids, 2);
    open_ok(&tx, ids, 2);
    drain(&rx);
    drain(&tx);
    const struct can_frame wanted = {.can_id = 0x120, .can_dlc = 2, .data = {0xAA, 0x55}};
    const struct can_frame other = {.can_id = 0x121, .can_dlc = 1, .data = {0x01}};
    const struct can_frame extended = {.can_id = 0x120u | CAN_EFF_FLAG, .can_dlc = 1, .data = {0x02}};
    assert_int_equal(can_bus_send(&tx, &other, NULL), CAN_BUS_OK);
    assert_int_equal(can_bus_send(&tx, &extended, NULL), CAN_BUS_OK);
    assert_int_equal(can_bus_send(&tx, &wanted, NULL), CAN_BUS_OK);
    struct can_frame f;
    assert_int_equal(can_bus_recv(&rx, &f, NULL, 1000, NULL), CAN_BUS_OK);
    assert_int_equal(f.can_id, 0x120);
    assert_int_equal(f.data[1], 0x55);
    assert_int_equal(can_bus_recv(&rx, &f, NULL, 100, NULL),
                     CAN_BUS_TIMEOUT); /* 0x121 and the EFF frame filtered */
    assert_int_equal(can_bus_recv(&tx, &f, NULL, 100, NULL),
                     CAN_BUS_TIMEOUT); /* own frames not looped back */
    can_bus_close(&rx);
    can_bus_close(&tx);
}

static void test_send_only_receives_nothing(void **state)
{
    (void)state;
    can_bus_t quiet;
    can_bus_t tx;
    static const canid_t none[1] = {0};
    open_ok(&quiet, none, 0);
    open_ok(&tx, NULL, 0);
    const struct can_frame f0 = {.can_id = 0x080, .can_dlc = 1, .data = {7}};
    assert_int_equal(can_bus_send(&tx, &f0, NULL), CAN_BUS_OK);
    struct can_frame f;
    assert_int_equal(can_bus_recv(&quiet, &f, NULL, 100, NULL), CAN_BUS_TIMEOUT);
    can_bus_close(&quiet);
    can_bus_close(&tx);
}

static void test_missing_interface_is_named(void **state)
{
    (void)state;
    can_bus_t bus;
    tank_error_t err;
    assert_int_equal(can_bus_open(&bus, "nosuchcan0", NULL, 0, &err), CAN_BUS_ERR_NO_IFACE);
    assert_non_null(strstr(err.message, "'nosuchcan0' does not exist"));
    assert_int_equal(can_bus_fd(&bus), -1);
}

static void test_interface_down_is_named(void **state)
{
    (void)state;
    if (system("ip link add dev vcandown0 type vcan 2>/dev/null") != 0) {
        skip(); /* not allowed to create interfaces here */
    }
    can_bus_t bus;
    tank_error_t err;
    const can_bus_status_t st = can_bus_open(&bus, "vcandown0", NULL, 0, &err);
    assert_int_equal(system("ip link del dev vcandown0"), 0);
    assert_int_equal(st, CAN_BUS_ERR_IFACE_DOWN);
    assert_non_null(strstr(err.message, "ip link set vcandown0 up"));
}

static void test_not_a_can_interface(void **state)
{
    (void)state;
    can_bus_t bus;
    tank_error_t err;
    const can_bus_status_t st = can_bus_open(&bus, "lo", NULL, 0, &err);
    if (st == CAN_BUS_ERR_IFACE_DOWN) {
        skip(); /* lo is down in this guest */
    }
    assert_int_equal(st, CAN_BUS_ERR_NOT_CAN);
    assert_non_null(strstr(err.message, "not a CAN interface"));
}

/* Flooding a socket that does not read makes the kernel drop frames; the next read reports how many. */
static void test_rx_overflow_is_counted(void **state)
{
    (void)state;
    can_bus_t rx;
    can_bus_t tx;
    const canid_t ids[] = {0x7FE};
    open_ok(&rx, ids, 1);
    open_ok(&tx, NULL, 0);
    const struct can_frame f0 = {.can_id = 0x7FE, .can_dlc = 8};
    unsigned sent = 0;
    for (unsigned i = 0; i < 20000u; ++i) {
        const can_bus_status_t st = can_bus_send(&tx, &f0, NULL);
        assert_true(st == CAN_BUS_OK || st == CAN_BUS_DROPPED);
        sent += st == CAN_BUS_OK ? 1u : 0u;
    }
    /* The count travels with frames queued after the drops: drain, then read one fresh frame. */
    drain(&rx);
    assert_int_equal(can_bus_send(&tx, &f0, NULL), CAN_BUS_OK);
    struct can_frame f;
    assert_int_equal(can_bus_recv(&rx, &f, NULL, 1000, NULL), CAN_BUS_OK);
    const uint64_t received = can_bus_stats(&rx)->rx_frames;
    const uint64_t dropped = can_bus_stats(&rx)->rx_overflow;
    if (dropped == 0u) {
        fail_msg("no kernel drops reported after %u unread frames", sent);
    }
    /* Every sent frame was either received or counted as dropped by the kernel. */
    assert_int_equal(received + dropped, (uint64_t)sent + 1u);
    can_bus_close(&rx);
    can_bus_close(&tx);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_c_frame_reaches_candump),
        cmocka_unit_test(test_cansend_frame_has_kernel_timestamp),
        cmocka_unit_test(test_kernel_timestamp_precedes_the_dequeue_by_the_delay),
        cmocka_unit_test(test_filter_and_loopback),
        cmocka_unit_test(test_send_only_receives_nothing),
        cmocka_unit_test(test_missing_interface_is_named),
        cmocka_unit_test(test_interface_down_is_named),
        cmocka_unit_test(test_not_a_can_interface),
        cmocka_unit_test(test_rx_overflow_is_counted),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
