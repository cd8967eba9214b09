/*
 * tank_netif: what kind of network interface a name is, so a process can tell a virtual CAN bus (vcan,
 * vxcan: a test bench with no rig on it) from a real one.
 *
 * Both report the same ARP type (ARPHRD_CAN, /sys/class/net/IF/type = 280); what differs is the link kind
 * the driver registers with rtnetlink (`ip -d link show IF` prints it): "vcan" and "vxcan" for the
 * virtual ones, "can" for controllers that use the kernel's CAN device layer (USB, PCI, SPI, SoC), none
 * for a few older drivers. sysfs has no such attribute (a virtual device lives under /sys/devices/virtual,
 * but so does slcan, a real bus behind a serial adapter), so the kind is read with one RTM_GETLINK
 * request over a NETLINK_ROUTE socket.
 *
 * No allocation, no global state; the socket is opened and closed inside the call.
 */
#ifndef TANK_NETIF_H
#define TANK_NETIF_H

#include <stdbool.h>
#include <stddef.h>

#include "tank_error.h"

/* Longest link kind kept, including the NUL (the kernel's kinds are short: "vcan", "vxcan", "can"). */
#define TANK_NETIF_KIND_MAX 32u

typedef enum {
    TANK_NETIF_OK = 0,
    TANK_NETIF_ERR_NO_SUCH, /* no interface of that name (or the name is empty or too long) */
    TANK_NETIF_ERR_SYS,     /* the netlink request failed (err->sys_errno) or its answer was malformed */
} tank_netif_status_t;

/* Writes the rtnetlink link kind of ifname into kind (size >= 1; "" when the driver registers none, as
 * for loopback) and returns TANK_NETIF_OK. On an error kind is "" and err (may be NULL) names the
 * interface and the cause. Waits at most about a second for the kernel's answer. */
tank_netif_status_t tank_netif_kind(const char *ifname, char *kind, size_t size, tank_error_t *err);

/* True for the kinds of a virtual CAN interface: "vcan" and "vxcan". */
bool tank_netif_kind_is_virtual_can(const char *kind);

/* Fixed text of a status. Never NULL. */
const char *tank_netif_strerror(tank_netif_status_t status);

#endif
