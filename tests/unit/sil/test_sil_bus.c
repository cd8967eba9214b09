#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <string.h>

#include "alloc_counter.h"
#include "sil_bus.h"

#define CAP 4u

typedef struct {
    sil_bus_t bus;
    struct can_frame a_store[CAP];
    struct can_frame b_store[CAP];
    size_t a;
    size_t b;
    size_t tapped;
    size_t last_tap_port;
} fixture_t;

static void tap(void *user, size_t port, const struct can_frame *frame)
{
    fixture_t *f = user;
    (void)frame;
    f->tapped++;
    f->last_tap_port = port;
}

static struct can_frame frame(canid_t id, uint8_t tag)
{
    struct can_frame fr;
    memset(&fr, 0, sizeof fr);
    fr.can_id = id;
    fr.can_dlc = 1;
    fr.data[0] = tag;
    return fr;
}

/* Port a hears 0x110 and 0x180 (the controller side), port b hears 0x100 and 0x080 (the plant side). */
static void setup_bus(fixture_t *f)
{
    memset(f, 0, sizeof *f);
    static const canid_t a_ids[] = {0x110, 0x180};
    static const canid_t b_ids[] = {0x100, 0x080};
    sil_bus_init(&f->bus, tap, f);
    assert_int_equal(sil_bus_attach(&f->bus, "a", f->a_store, CAP, a_ids, 2, &f->a, NULL), SIL_BUS_OK);
    assert_int_equal(sil_bus_attach(&f->bus, "b", f->b_store, CAP, b_ids, 2, &f->b, NULL), SIL_BUS_OK);
    assert_int_equal(f->a, 0);
    assert_int_equal(f->b, 1);
}

static void test_fifo_order_and_wrap(void **state)
{
    (void)state;
    fixture_t f;
    setup_bus(&f);
    struct can_frame got;
    /* Several rounds so the ring wraps: frames come out in send order every time. */
    uint8_t next_out = 0;
    uint8_t next_in = 0;
    for (int round = 0; round < 5; round++) {
        for (int i = 0; i < 3; i++) {
            const struct can_frame fr = frame(i % 2 == 0 ? 0x100 : 0x080, next_in++);
            assert_int_equal(sil_bus_send(&f.bus, f.a, &fr, NULL), SIL_BUS_OK);
        }
        assert_int_equal(sil_bus_pending(&f.bus, f.b), 3);
        while (sil_bus_recv(&f.bus, f.b, &got)) {
            assert_int_equal(got.data[0], next_out++);
        }
    }
    assert_int_equal(next_out, 15);
    assert_int_equal(sil_bus_stats(&f.bus, f.b)->received, 15);
    assert_int_equal(sil_bus_stats(&f.bus, f.a)->sent, 15);
    assert_int_equal(sil_bus_stats(&f.bus, f.b)->max_depth, 3);
    assert_int_equal(f.tapped, 15);
}

static void test_no_own_frames_and_filter(void **state)
{
    (void)state;
    fixture_t f;
    setup_bus(&f);
    struct can_frame got;
    /* 0x110 is in a's own filter: a sending it must not hear it back (CAN_RAW_RECV_OWN_MSGS off), and b's
     * filter refuses it. */
    const struct can_frame own = frame(0x110, 1);
    assert_int_equal(sil_bus_send(&f.bus, f.a, &own, NULL), SIL_BUS_OK);
    assert_false(sil_bus_recv(&f.bus, f.a, &got));
    assert_false(sil_bus_recv(&f.bus, f.b, &got));
    assert_int_equal(sil_bus_stats(&f.bus, f.b)->filtered, 1);
    /* The tap still saw it, from port a. */
    assert_int_equal(f.tapped, 1);
    assert_int_equal(f.last_tap_port, f.a);
    /* Extended and remote frames with the same ID bits are not the standard frame. */
    const struct can_frame eff = frame(0x100 | CAN_EFF_FLAG, 2);
    const struct can_frame rtr = frame(0x100 | CAN_RTR_FLAG, 3);
    assert_int_equal(sil_bus_send(&f.bus, f.a, &eff, NULL), SIL_BUS_OK);
    assert_int_equal(sil_bus_send(&f.bus, f.a, &rtr, NULL), SIL_BUS_OK);
    assert_int_equal(sil_bus_pending(&f.bus, f.b), 0);
    /* b -> a passes a's filter. */
    const struct can_frame fb = frame(0x180, 4);
    assert_int_equal(sil_bus_send(&f.bus, f.b, &fb, NULL), SIL_BUS_OK);
    assert_true(sil_bus_recv(&f.bus, f.a, &got));
    assert_int_equal(got.can_id, 0x180);
    assert_int_equal(got.data[0], 4);
}

static void test_overflow_reported(void **state)
{
    (void)state;
    fixture_t f;
    setup_bus(&f);
    for (uint8_t i = 0; i < CAP; i++) {
        const struct can_frame fr = frame(0x100, i);
        assert_int_equal(sil_bus_send(&f.bus, f.a, &fr, NULL), SIL_BUS_OK);
    }
    tank_error_t err;
    const struct can_frame extra = frame(0x100, 99);
    assert_int_equal(sil_bus_send(&f.bus, f.a, &extra, &err), SIL_BUS_OVERFLOW);
    assert_non_null(strstr(err.message, "'b' full (4 frames)"));
    assert_non_null(strstr(err.message, "0x100"));
    assert_int_equal(sil_bus_stats(&f.bus, f.b)->overflows, 1);
    /* The queue kept the first CAP frames, in order; the extra one is gone. */
    struct can_frame got;
    for (uint8_t i = 0; i < CAP; i++) {
        assert_true(sil_bus_recv(&f.bus, f.b, &got));
        assert_int_equal(got.data[0], i);
    }
    assert_false(sil_bus_recv(&f.bus, f.b, &got));
}

static void test_discard(void **state)
{
    (void)state;
    fixture_t f;
    setup_bus(&f);
    const struct can_frame fr = frame(0x110, 1);
    assert_int_equal(sil_bus_send(&f.bus, f.b, &fr, NULL), SIL_BUS_OK);
    assert_int_equal(sil_bus_send(&f.bus, f.b, &fr, NULL), SIL_BUS_OK);
    assert_int_equal(sil_bus_discard(&f.bus, f.a), 2);
    assert_int_equal(sil_bus_pending(&f.bus, f.a), 0);
    const struct can_frame next = frame(0x110, 7);
    assert_int_equal(sil_bus_send(&f.bus, f.b, &next, NULL), SIL_BUS_OK);
    struct can_frame got;
    assert_true(sil_bus_recv(&f.bus, f.a, &got));
    assert_int_equal(got.data[0], 7);
}

static void test_bad_arguments(void **state)
{
    (void)state;
    sil_bus_t bus;
    struct can_frame store[2];
    canid_t ids[SIL_BUS_MAX_FILTERS + 1u] = {0};
    size_t port = 99;
    tank_error_t err;
    sil_bus_init(&bus, NULL, NULL);
    assert_int_equal(sil_bus_attach(&bus, "x", NULL, 2, ids, 1, &port, &err), SIL_BUS_ERR_ARG);
    assert_int_equal(sil_bus_attach(&bus, "x", store, 0, ids, 1, &port, &err), SIL_BUS_ERR_ARG);
    assert_int_equal(sil_bus_attach(&bus, "x", store, 2, ids, SIL_BUS_MAX_FILTERS + 1u, &port, &err),
                     SIL_BUS_ERR_ARG);
    assert_non_null(strstr(err.message, "receive IDs"));
    for (size_t i = 0; i < SIL_BUS_MAX_PORTS; i++) {
        assert_int_equal(sil_bus_attach(&bus, "p", store, 2, ids, 1, &port, &err), SIL_BUS_OK);
    }
    assert_int_equal(sil_bus_attach(&bus, "one too many", store, 2, ids, 1, &port, &err), SIL_BUS_ERR_ARG);
    const struct can_frame fr = frame(0x100, 0);
    assert_int_equal(sil_bus_send(&bus, SIL_BUS_MAX_PORTS, &fr, &err), SIL_BUS_ERR_NO_PORT);
    struct can_frame got;
    assert_false(sil_bus_recv(&bus, SIL_BUS_MAX_PORTS, &got));
    assert_null(sil_bus_stats(&bus, SIL_BUS_MAX_PORTS));
}

static void test_no_allocation(void **state)
{
    (void)state;
    fixture_t f;
    setup_bus(&f);
    const long before = test_alloc_count();
    struct can_frame got;
    tank_error_t err;
    for (int i = 0; i < 1000; i++) {
        const struct can_frame fr = frame(0x100, (uint8_t)i);
        (void)sil_bus_send(&f.bus, f.a, &fr, &err);
        if (i % 3 == 0) {
            (void)sil_bus_recv(&f.bus, f.b, &got);
        }
    }
    assert_true(sil_bus_stats(&f.bus, f.b)->overflows > 0); /* the error path ran too */
    if (TEST_COUNTS_ALLOCATIONS) {
        assert_int_equal(test_alloc_count(), before);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fifo_order_and_wrap), cmocka_unit_test(test_no_own_frames_and_filter),
        cmocka_unit_test(test_overflow_reported),   cmocka_unit_test(test_discard),
        cmocka_unit_test(test_bad_arguments),       cmocka_unit_test(test_no_allocation),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
