/* CMocka tests of tank_netif against the host's real interfaces: loopback has no link kind (not a virtual
 * CAN bus), a missing name is reported as such; the kind names of the virtual CAN drivers. */
#include "tank_netif.h"

#include "../test_util.h"

#include <string.h>

static void test_loopback_is_not_virtual_can(void **state)
{
    (void)state;
    char kind[TANK_NETIF_KIND_MAX] = "x";
    tank_error_t err;
    assert_int_equal(tank_netif_kind("lo", kind, sizeof kind, &err), TANK_NETIF_OK);
    assert_string_equal(kind, "");
    assert_false(tank_netif_kind_is_virtual_can(kind));
}

static void test_missing_interface(void **state)
{
    (void)state;
    char kind[TANK_NETIF_KIND_MAX];
    tank_error_t err;
    assert_int_equal(tank_netif_kind("nosuchif9", kind, sizeof kind, &err), TANK_NETIF_ERR_NO_SUCH);
    assert_string_equal(err.message, "no network interface 'nosuchif9'");
    assert_int_equal(tank_netif_kind("", kind, sizeof kind, NULL), TANK_NETIF_ERR_NO_SUCH);
    assert_int_equal(tank_netif_kind("a_name_longer_than_ifnamsiz", kind, sizeof kind, NULL),
                     TANK_NETIF_ERR_NO_SUCH);
    assert_string_equal(tank_netif_strerror(TANK_NETIF_ERR_NO_SUCH), "no such network interface");
}

static void test_virtual_can_kinds(void **state)
{
    (void)state;
    assert_true(tank_netif_kind_is_virtual_can("vcan"));
    assert_true(tank_netif_kind_is_virtual_can("vxcan"));
    assert_false(tank_netif_kind_is_virtual_can("can"));
    assert_false(tank_netif_kind_is_virtual_can(""));
    assert_false(tank_netif_kind_is_virtual_can("vcan0"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_loopback_is_not_virtual_can),
        cmocka_unit_test(test_missing_interface),
        cmocka_unit_test(test_virtual_can_kinds),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
