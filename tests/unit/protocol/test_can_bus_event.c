/* can_bus error-frame decoding and the open path's argument checks (no bus needed for either). */
#include "test_util.h"

#include <linux/can/error.h>
#include <string.h>

#include "can_bus.h"

static struct can_frame error_frame(canid_t classes, uint8_t ctrl)
{
    struct can_frame f;
    memset(&f, 0, sizeof f);
    f.can_id = CAN_ERR_FLAG | classes;
    f.can_dlc = CAN_ERR_DLC;
    f.data[1] = ctrl;
    return f;
}

static void test_bus_off(void **state)
{
    (void)state;
    const struct can_frame f = error_frame(CAN_ERR_BUSOFF, 0);
    can_bus_event_t ev;
    assert_true(can_bus_event_from_frame(&f, &ev));
    assert_int_equal(ev.flags, CAN_BUS_EV_BUS_OFF);
    char text[128];
    can_bus_event_describe(&ev, text, sizeof text);
    assert_string_equal(text, "bus-off");
}

static void test_controller_states(void **state)
{
    (void)state;
    can_bus_event_t ev;
    struct can_frame f = error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_TX_PASSIVE);
    assert_true(can_bus_event_from_frame(&f, &ev));
    assert_int_equal(ev.flags, CAN_BUS_EV_ERROR_PASSIVE);
    f = error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_RX_WARNING);
    assert_true(can_bus_event_from_frame(&f, &ev));
    assert_int_equal(ev.flags, CAN_BUS_EV_ERROR_WARNING);
    f = error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_RX_OVERFLOW);
    assert_true(can_bus_event_from_frame(&f, &ev));
    assert_int_equal(ev.flags, CAN_BUS_EV_CONTROLLER_PROBLEM);
    f = error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_UNSPEC);
    assert_true(can_bus_event_from_frame(&f, &ev));
    assert_int_equal(ev.flags, CAN_BUS_EV_CONTROLLER_PROBLEM);
}

static void test_combined_and_counters(void **state)
{
    (void)state;
    can_bus_event_t ev;
    struct can_frame f = error_frame(
        CAN_ERR_TX_TIMEOUT | CAN_ERR_ACK | CAN_ERR_PROT | CAN_ERR_BUSERROR | CAN_ERR_RESTARTED, 0);
#ifdef CAN_ERR_CNT
    f.can_id |= CAN_ERR_CNT;
    f.data[6] = 128;
    f.data[7] = 7;
#endif
    assert_true(can_bus_event_from_frame(&f, &ev));
    assert_int_equal(ev.flags, CAN_BUS_EV_TX_TIMEOUT | CAN_BUS_EV_NO_ACK | CAN_BUS_EV_PROTOCOL |
                                   CAN_BUS_EV_BUS_ERROR | CAN_BUS_EV_RESTARTED);
#ifdef CAN_ERR_CNT
    assert_int_equal(ev.tx_errors, 128);
    assert_int_equal(ev.rx_errors, 7);
#endif
    char text[128];
    can_bus_event_describe(&ev, text, sizeof text);
    assert_string_equal(text, "tx-timeout,no-ack,protocol-violation,restarted,bus-error");
    char tiny[8];
    can_bus_event_describe(&ev, tiny, sizeof tiny);
    assert_true(strlen(tiny) < sizeof tiny);
}

static void test_data_frame_is_not_an_event(void **state)
{
    (void)state;
    const struct can_frame f = {.can_id = 0x110, .can_dlc = 8};
    can_bus_event_t ev;
    assert_false(can_bus_event_from_frame(&f, &ev));
}

static void test_open_rejects_bad_arguments(void **state)
{
    (void)state;
    can_bus_t bus;
    tank_error_t err;
    assert_int_equal(can_bus_open(&bus, "", NULL, 0, &err), CAN_BUS_ERR_ARG);
    assert_non_null(strstr(err.message, "1..15 characters"));
    assert_int_equal(can_bus_fd(&bus), -1);
    assert_int_equal(can_bus_open(&bus, "a_name_much_too_long", NULL, 0, &err), CAN_BUS_ERR_ARG);
    canid_t ids[65] = {0};
    assert_int_equal(can_bus_open(&bus, "vcan0", ids, 65, &err), CAN_BUS_ERR_ARG);
    assert_non_null(strstr(err.message, "at most 64"));
    assert_int_equal(can_bus_open(NULL, "vcan0", NULL, 0, &err), CAN_BUS_ERR_ARG);
    struct can_frame f = {.can_id = 0x100, .can_dlc = 8};
    assert_int_equal(can_bus_send(&bus, &f, NULL), CAN_BUS_ERR_ARG);
    assert_int_equal(can_bus_recv(&bus, &f, NULL, 0, NULL), CAN_BUS_ERR_ARG);
    can_bus_close(&bus);
}

/* On the development host (no AF_CAN) the error points at the sandbox; on a CAN kernel, a missing interface
 * is named. Either way the message says what to do. */
static void test_open_explains_missing_can(void **state)
{
    (void)state;
    can_bus_t bus;
    tank_error_t err;
    const can_bus_status_t st = can_bus_open(&bus, "nosuchcan7", NULL, 0, &err);
    if (st == CAN_BUS_ERR_NO_AF_CAN) {
        assert_non_null(strstr(err.message, "scripts/vcan-sandbox"));
    } else {
        assert_int_equal(st, CAN_BUS_ERR_NO_IFACE);
        assert_non_null(strstr(err.message, "'nosuchcan7' does not exist"));
    }
    assert_int_equal(can_bus_fd(&bus), -1);
    assert_string_not_equal(can_bus_strerror(CAN_BUS_ERR_NO_AF_CAN), can_bus_strerror(CAN_BUS_ERR_NO_IFACE));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_bus_off),
        cmocka_unit_test(test_controller_states),
        cmocka_unit_test(test_combined_and_counters),
        cmocka_unit_test(test_data_frame_is_not_an_event),
        cmocka_unit_test(test_open_rejects_bad_arguments),
        cmocka_unit_test(test_open_explains_missing_can),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
