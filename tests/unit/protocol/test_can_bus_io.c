/* can_bus_send / can_bus_recv / can_bus_recv_batch against mocked system calls
 * (-Wl,--wrap=write,poll,recvmsg, recvmmsg): the ENOBUFS retry budget and the counted drop, EINTR, short
 * reads and writes, kernel timestamps and the drop counter from the control messages, error frames. No CAN
 * bus needed. */
#define _GNU_SOURCE /* recvmmsg */
#include "test_util.h"

#include <errno.h>
#include <linux/can/error.h>
#include <poll.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <time.h>

#include "can_bus.h"

#define FAKE_FD 42

ssize_t __wrap_write(int fd, const void *buf, size_t count);
int __wrap_poll(struct pollfd *fds, nfds_t nfds, int timeout);
ssize_t __wrap_recvmsg(int fd, struct msghdr *msg, int flags);
int __wrap_recvmmsg(int fd, struct mmsghdr *msgs, unsigned vlen, int flags, struct timespec *timeout);

/* write: returns mock() and sets errno to the next mock() when negative. */
ssize_t __wrap_write(int fd, const void *buf, size_t count)
{
    assert_int_equal(fd, FAKE_FD);
    assert_non_null(buf);
    assert_int_equal(count, CAN_MTU);
    const int rv = mock_type(int);
    if (rv < 0) {
        errno = mock_type(int);
    }
    return rv;
}

/* poll: checks what is waited for (mock: expected nfds, events) and returns mock() with revents mock(). */
int __wrap_poll(struct pollfd *fds, nfds_t nfds, int timeout)
{
    assert_true(timeout >= -1);
    check_expected(nfds);
    const int rv = mock_type(int);
    const int revents = mock_type(int);
    if (nfds > 0u) {
        check_expected(fds->events);
        fds->revents = (short)revents;
    }
    if (rv < 0) {
        errno = EINTR;
    }
    return rv;
}

typedef struct {
    ssize_t rv;
    struct can_frame frame;
    bool with_ts;
    struct timespec ts;
    bool with_ovfl;
    uint32_t ovfl;
    int fail_errno; /* rv <= 0: errno of the failure (0: EIO) */
} fake_rx_t;

ssize_t __wrap_recvmsg(int fd, struct msghdr *msg, int flags)
{
    assert_int_equal(fd, FAKE_FD);
    (void)flags;
    const fake_rx_t *rx = mock_ptr_type(const fake_rx_t *);
    if (rx->rv <= 0) {
        errno = rx->fail_errno != 0 ? rx->fail_errno : EIO;
        return -1;
    }
    memcpy(msg->msg_iov[0].iov_base, &rx->frame, sizeof rx->frame);
    size_t used = 0;
    struct cmsghdr *c = CMSG_FIRSTHDR(msg);
    if (rx->with_ts) {
        c->cmsg_level = SOL_SOCKET;
        c->cmsg_type = SCM_TIMESTAMPNS;
        c->cmsg_len = CMSG_LEN(sizeof rx->ts);
        memcpy(CMSG_DATA(c), &rx->ts, sizeof rx->ts);
        used += CMSG_SPACE(sizeof rx->ts);
        c = CMSG_NXTHDR(msg, c); /* msg_controllen is still the buffer's size here */
        assert_non_null(c);
    }
    if (rx->with_ovfl) {
        c->cmsg_level = SOL_SOCKET;
        c->cmsg_type = SO_RXQ_OVFL;
        c->cmsg_len = CMSG_LEN(sizeof rx->ovfl);
        memcpy(CMSG_DATA(c), &rx->ovfl, sizeof rx->ovfl);
        used += CMSG_SPACE(sizeof rx->ovfl);
    }
    msg->msg_controllen = used;
    return rx->rv;
}

/* recvmmsg: mock() is the number of fake_rx_t entries (a pointer to them follows), or -errno. Each entry is
 * delivered as __wrap_recvmsg delivers one. */
int __wrap_recvmmsg(int fd, struct mmsghdr *msgs, unsigned vlen, int flags, struct timespec *timeout)
{
    assert_int_equal(fd, FAKE_FD);
    assert_true((flags & MSG_DONTWAIT) != 0);
    assert_null(timeout);
    const int count = mock_type(int);
    if (count < 0) {
        errno = -count;
        return -1;
    }
    const fake_rx_t *rx = mock_ptr_type(const fake_rx_t *);
    assert_true((unsigned)count <= vlen);
    for (int i = 0; i < count; i++) {
        will_return(__wrap_recvmsg, &rx[i]);
        const ssize_t got = __wrap_recvmsg(fd, &msgs[i].msg_hdr, flags);
        msgs[i].msg_len = (unsigned)got;
    }
    return count;
}

static can_bus_t fake_bus(void)
{
    can_bus_t bus;
    memset(&bus, 0, sizeof bus);
    bus.fd = FAKE_FD;
    memcpy(bus.ifname, "fake0", 6);
    return bus;
}

static const struct can_frame FRAME = {.can_id = 0x100, .can_dlc = 8, .data = {1, 2, 3, 4, 5, 6, 7, 8}};

static void write_returns(int rv, int err)
{
    will_return(__wrap_write, rv);
    if (rv < 0) {
        will_return(__wrap_write, err);
    }
}

static void expect_sleep_poll(void)
{
    expect_value(__wrap_poll, nfds, 0);
    will_return(__wrap_poll, 0);
    will_return(__wrap_poll, 0);
}

static void test_send_first_try(void **state)
{
    (void)state;
    can_bus_t bus = fake_bus();
    write_returns((int)CAN_MTU, 0);
    assert_int_equal(can_bus_send(&bus, &FRAME, NULL), CAN_BUS_OK);
    assert_int_equal(bus.stats.tx_frames, 1);
    assert_int_equal(bus.stats.tx_retries, 0);
}

static void test_send_retries_on_enobufs_then_succeeds(void **state)
{
    (void)state;
    can_bus_t bus = fake_bus();
    write_returns(-1, ENOBUFS);
    expect_sleep_poll();
    write_returns(-1, ENOBUFS);
    expect_sleep_poll();
    write_returns((int)CAN_MTU, 0);
    assert_int_equal(can_bus_send(&bus, &FRAME, NULL), CAN_BUS_OK);
    assert_int_equal(bus.stats.tx_retries, 2);
    assert_int_equal(bus.stats.tx_drops, 0);
}

static void test_send_drops_after_budget(void **state)
{
    (void)state;
    can_bus_t bus = fake_bus();
    for (int i = 0; i < CAN_BUS_SEND_RETRIES; ++i) {
        write_returns(-1, ENOBUFS);
        expect_sleep_poll();
    }
    write_returns(-1, ENOBUFS);
    assert_int_equal(can_bus_send(&bus, &FRAME, NULL), CAN_BUS_DROPPED);
    assert_int_equal(bus.stats.tx_drops, 1);
    assert_int_equal(bus.stats.tx_retries, CAN_BUS_SEND_RETRIES);
    assert_int_equal(bus.stats.tx_frames, 0);
}

/* The caller's budget: 0 waits is one try (a telemetry frame on a full queue costs no time); the waits
 * spent are reported whatever the result. */
static void test_send_wait_budget_of_the_caller(void **state)
{
    (void)state;
    can_bus_t bus = fake_bus();
    unsigned waits = 99;
    write_returns(-1, ENOBUFS);
    assert_int_equal(can_bus_send_wait(&bus, &FRAME, 0, &waits, NULL), CAN_BUS_DROPPED);
    assert_int_equal(waits, 0);
    assert_int_equal(bus.stats.tx_retries, 0);
    assert_int_equal(bus.stats.tx_drops, 1);
    write_returns(-1, ENOBUFS);
    expect_sleep_poll();
    write_returns(-1, ENOBUFS);
    assert_int_equal(can_bus_send_wait(&bus, &FRAME, 1, &waits, NULL), CAN_BUS_DROPPED);
    assert_int_equal(waits, 1);
    write_returns(-1, ENOBUFS);
    expect_sleep_poll();
    write_returns((int)CAN_MTU, 0);
    assert_int_equal(can_bus_send_wait(&bus, &FRAME, 5, &waits, NULL), CAN_BUS_OK);
    assert_int_equal(waits, 1);
    write_returns((int)CAN_MTU, 0);
    assert_int_equal(can_bus_send_wait(&bus, &FRAME, 5, &waits, NULL), CAN_BUS_OK);
    assert_int_equal(waits, 0);
    assert_int_equal(bus.stats.tx_frames, 2);
}

/* The age of a kernel timestamp against CLOCK_REALTIME; none or one in the future is 0 (received now). */
static void test_age_of_a_kernel_timestamp(void **state)
{
    (void)state;
    struct timespec now;
    assert_int_equal(clock_gettime(CLOCK_REALTIME, &now), 0);
    const uint64_t now_us = (uint64_t)now.tv_sec * 1000000u + (uint64_t)now.tv_nsec / 1000u;
    const uint64_t age = can_bus_age_us(now_us - 250000u);
    assert_true(age >= 250000u && age < 250000u + 1000000u);
    assert_int_equal(can_bus_age_us(0), 0);
    assert_int_equal(can_bus_age_us(now_us + 60000000u), 0);
}

static void test_send_eagain_waits_for_pollout(void **state)
{
    (void)state;
    can_bus_t bus = fake_bus();
    write_returns(-1, EAGAIN);
    expect_value(__wrap_poll, nfds, 1);
    expect_value(__wrap_poll, fds->events, POLLOUT);
    will_return(__wrap_poll, 1);
    will_return(__wrap_poll, POLLOUT);
    write_returns((int)CAN_MTU, 0);
    assert_int_equal(can_bus_send(&bus, &FRAME, NULL), CAN_BUS_OK);
    assert_int_equal(bus.stats.tx_retries, 1);
}

static void test_send_eintr_short_and_other_errors(void **state)
{
    (void)state;
    can_bus_t bus = fake_bus();
    write_returns(-1, EINTR);
    write_returns((int)CAN_MTU, 0);
    assert_int_equal(can_bus_send(&bus, &FRAME, NULL), CAN_BUS_OK);
    assert_int_equal(bus.stats.tx_retries, 0);
    tank_error_t err;
    write_returns(8, 0);
    assert_int_equal(can_bus_send(&bus, &FRAME, &err), CAN_BUS_ERR_IO);
    assert_string_equal(err.message, "write on fake0 moved 8 of 16 bytes");
    assert_int_equal(err.sys_errno, EIO);
    write_returns(-1, ENETDOWN);
    assert_int_equal(can_bus_send(&bus, &FRAME, &err), CAN_BUS_ERR_IO);
    assert_int_equal(err.sys_errno, ENETDOWN);
    assert_non_null(strstr(err.message, "write on fake0 failed: "));
    assert_non_null(strstr(err.message, strerror(ENETDOWN)));
    assert_string_equal(err.file, "");
    write_returns(-1, ENETDOWN);
    assert_int_equal(can_bus_send(&bus, &FRAME, NULL), CAN_BUS_ERR_IO); /* no detail wanted */
    const struct can_frame too_long = {.can_id = 0x100, .can_dlc = 9};
    assert_int_equal(can_bus_send(&bus, &too_long, &err), CAN_BUS_ERR_ARG);
    assert_string_equal(err.message, "can_bus_send: DLC above 8");
    assert_int_equal(err.sys_errno, 0);
    assert_int_equal(bus.stats.tx_frames, 1);
}

static void expect_readable(void)
{
    expect_value(__wrap_poll, nfds, 1);
    expect_value(__wrap_poll, fds->events, POLLIN);
    will_return(__wrap_poll, 1);
    will_return(__wrap_poll, POLLIN);
}

static void test_recv_timestamp_and_drop_count(void **state)
{
    (void)state;
    can_bus_t bus = fake_bus();
    static fake_rx_t rx;
    rx = (fake_rx_t){.rv = (ssize_t)CAN_MTU,
                     .frame = FRAME,
                     .with_ts = true,
                     .ts = {.tv_sec = 1734148800, .tv_nsec = 123456789},
                     .with_ovfl = true,
                     .ovfl = 7};
    expect_readable();
    will_return(__wrap_recvmsg, &rx);
    struct can_frame f;
    uint64_t ts_us = 0;
    assert_int_equal(can_bus_recv(&bus, &f, &ts_us, 100, NULL), CAN_BUS_OK);
    assert_int_equal(f.can_id, 0x100);
    assert_int_equal(f.data[7], 8);
    assert_int_equal(ts_us, 1734148800123456u);
    assert_int_equal(bus.stats.rx_overflow, 7);
    assert_int_equal(bus.stats.rx_frames, 1);
}

static void test_recv_without_timestamp(void **state)
{
    (void)state;
    can_bus_t bus = fake_bus();
    static fake_rx_t rx;
    rx = (fake_rx_t){.rv = (ssize_t)CAN_MTU, .frame = FRAME};
    expect_readable();
    will_return(__wrap_recvmsg, &rx);
    struct can_frame f;
    uint64_t ts_us = 99;
    assert_int_equal(can_bus_recv(&bus, &f, &ts_us, 100, NULL), CAN_BUS_OK);
    assert_int_equal(ts_us, 0);
}

static void test_recv_short_read_and_error(void **state)
{
    (void)state;
    can_bus_t bus = fake_bus();
    static fake_rx_t short_rx;
    short_rx = (fake_rx_t){.rv = 8, .frame = FRAME};
    expect_readable();
    will_return(__wrap_recvmsg, &short_rx);
    struct can_frame f;
    tank_error_t err;
    assert_int_equal(can_bus_recv(&bus, &f, NULL, 100, &err), CAN_BUS_ERR_IO);
    assert_string_equal(err.message, "recvmsg on fake0 returned 8 of 16 bytes");
    assert_int_equal(err.sys_errno, EIO);
    static fake_rx_t failing;
    failing = (fake_rx_t){.rv = -1};
    expect_readable();
    will_return(__wrap_recvmsg, &failing);
    assert_int_equal(can_bus_recv(&bus, &f, NULL, 100, &err), CAN_BUS_ERR_IO);
    assert_int_equal(err.sys_errno, EIO); /* the mocked recvmsg fails with EIO */
    assert_non_null(strstr(err.message, "recvmsg on fake0 failed: "));
    assert_int_equal(bus.stats.rx_frames, 0);
}

static void test_recv_error_frame_is_event(void **state)
{
    (void)state;
    can_bus_t bus = fake_bus();
    static fake_rx_t rx;
    rx = (fake_rx_t){.rv = (ssize_t)CAN_MTU,
                     .frame = {.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF | CAN_ERR_CRTL,
                               .can_dlc = CAN_ERR_DLC,
                               .data = {0, CAN_ERR_CRTL_TX_PASSIVE}}};
    expect_readable();
    will_return(__wrap_recvmsg, &rx);
    struct can_frame f;
    assert_int_equal(can_bus_recv(&bus, &f, NULL, 100, NULL), CAN_BUS_EVENT);
    assert_int_equal(bus.stats.error_frames, 1);
    assert_int_equal(bus.stats.bus_off, 1);
    assert_int_equal(bus.stats.error_passive, 1);
    assert_int_equal(bus.stats.rx_frames, 0);
    can_bus_event_t ev;
    assert_true(can_bus_event_from_frame(&f, &ev));
    assert_int_equal(ev.flags, CAN_BUS_EV_BUS_OFF | CAN_BUS_EV_ERROR_PASSIVE);
}

static void test_recv_eintr_timeout_and_hangup(void **state)
{
    (void)state;
    can_bus_t bus = fake_bus();
    struct can_frame f;
    expect_value(__wrap_poll, nfds, 1);
    expect_value(__wrap_poll, fds->events, POLLIN);
    will_return(__wrap_poll, -1); /* EINTR: waits again */
    will_return(__wrap_poll, 0);
    expect_value(__wrap_poll, nfds, 1);
    expect_value(__wrap_poll, fds->events, POLLIN);
    will_return(__wrap_poll, 0);
    will_return(__wrap_poll, 0);
    assert_int_equal(can_bus_recv(&bus, &f, NULL, 5, NULL), CAN_BUS_TIMEOUT);
    expect_value(__wrap_poll, nfds, 1);
    expect_value(__wrap_poll, fds->events, POLLIN);
    will_return(__wrap_poll, 1);
    will_return(__wrap_poll, POLLERR);
    tank_error_t err;
    assert_int_equal(can_bus_recv(&bus, &f, NULL, 5, &err), CAN_BUS_ERR_IO);
    assert_int_equal(err.sys_errno, ENETDOWN);
    assert_string_equal(err.message, "socket on fake0 reported poll events 0x8");
}

/* timeout 0 (the drain loops): no poll before the read (the poll mock has nothing queued, so a call fails
 * the test); an empty queue is a timeout, a pending socket error comes from the read with its errno. */
static void test_recv_without_wait_reads_at_once(void **state)
{
    (void)state;
    can_bus_t bus = fake_bus();
    static fake_rx_t rx;
    rx = (fake_rx_t){.rv = (ssize_t)CAN_MTU, .frame = FRAME};
    will_return(__wrap_recvmsg, &rx);
    struct can_frame f;
    assert_int_equal(can_bus_recv(&bus, &f, NULL, 0, NULL), CAN_BUS_OK);
    assert_int_equal(f.can_id, 0x100);
    static fake_rx_t empty;
    empty = (fake_rx_t){.rv = -1, .fail_errno = EAGAIN};
    will_return(__wrap_recvmsg, &empty);
    assert_int_equal(can_bus_recv(&bus, &f, NULL, 0, NULL), CAN_BUS_TIMEOUT);
    static fake_rx_t down;
    down = (fake_rx_t){.rv = -1, .fail_errno = ENETDOWN};
    will_return(__wrap_recvmsg, &down);
    tank_error_t err;
    assert_int_equal(can_bus_recv(&bus, &f, NULL, 0, &err), CAN_BUS_ERR_IO);
    assert_int_equal(err.sys_errno, ENETDOWN);
    assert_int_equal(bus.stats.rx_frames, 1);
}

/* One recvmmsg for the whole queue: data frames with their timestamps, an error frame as an event, a read of
 * another size as an I/O error of that entry; an empty queue is a timeout, a failed read an I/O error. */
static void test_recv_batch_reads_the_queue_in_one_call(void **state)
{
    (void)state;
    can_bus_t bus = fake_bus();
    static fake_rx_t rx[4];
    rx[0] = (fake_rx_t){.rv = (ssize_t)CAN_MTU,
                        .frame = FRAME,
                        .with_ts = true,
                        .ts = {.tv_sec = 1734148800, .tv_nsec = 5000},
                        .with_ovfl = true,
                        .ovfl = 3};
    rx[1] = (fake_rx_t){.rv = (ssize_t)CAN_MTU,
                        .frame = {.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF, .can_dlc = CAN_ERR_DLC}};
    rx[2] = (fake_rx_t){.rv = 72, .frame = FRAME}; /* CANFD_MTU */
    rx[3] = (fake_rx_t){.rv = (ssize_t)CAN_MTU, .frame = {.can_id = 0x181, .can_dlc = 1, .data = {9}}};
    will_return(__wrap_recvmmsg, 4);
    will_return(__wrap_recvmmsg, rx);
    can_bus_rx_t out[8];
    size_t n = 99;
    assert_int_equal(can_bus_recv_batch(&bus, out, 8, &n, NULL), CAN_BUS_OK);
    assert_int_equal(n, 4);
    assert_int_equal(out[0].status, CAN_BUS_OK);
    assert_int_equal(out[0].frame.can_id, 0x100);
    assert_int_equal(out[0].kernel_ts_us, 1734148800000005u);
    assert_int_equal(out[1].status, CAN_BUS_EVENT);
    assert_int_equal(out[2].status, CAN_BUS_ERR_IO);
    assert_int_equal(out[3].status, CAN_BUS_OK);
    assert_int_equal(out[3].frame.data[0], 9);
    assert_int_equal(out[3].kernel_ts_us, 0);
    assert_int_equal(bus.stats.rx_frames, 2);
    assert_int_equal(bus.stats.error_frames, 1);
    assert_int_equal(bus.stats.bus_off, 1);
    assert_int_equal(bus.stats.rx_overflow, 3);
    will_return(__wrap_recvmmsg, -EAGAIN);
    assert_int_equal(can_bus_recv_batch(&bus, out, 8, &n, NULL), CAN_BUS_TIMEOUT);
    assert_int_equal(n, 0);
    will_return(__wrap_recvmmsg, -ENETDOWN);
    tank_error_t err;
    assert_int_equal(can_bus_recv_batch(&bus, out, 8, &n, &err), CAN_BUS_ERR_IO);
    assert_int_equal(err.sys_errno, ENETDOWN);
    assert_non_null(strstr(err.message, "recvmmsg on fake0 failed: "));
    assert_int_equal(can_bus_recv_batch(&bus, out, 0, &n, &err), CAN_BUS_ERR_ARG);
    assert_int_equal(can_bus_recv_batch(&bus, out, CAN_BUS_RX_BATCH_MAX + 1u, &n, &err), CAN_BUS_ERR_ARG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_send_first_try),
        cmocka_unit_test(test_send_retries_on_enobufs_then_succeeds),
        cmocka_unit_test(test_send_drops_after_budget),
        cmocka_unit_test(test_send_wait_budget_of_the_caller),
        cmocka_unit_test(test_age_of_a_kernel_timestamp),
        cmocka_unit_test(test_send_eagain_waits_for_pollout),
        cmocka_unit_test(test_send_eintr_short_and_other_errors),
        cmocka_unit_test(test_recv_timestamp_and_drop_count),
        cmocka_unit_test(test_recv_without_timestamp),
        cmocka_unit_test(test_recv_short_read_and_error),
        cmocka_unit_test(test_recv_error_frame_is_event),
        cmocka_unit_test(test_recv_eintr_timeout_and_hangup),
        cmocka_unit_test(test_recv_without_wait_reads_at_once),
        cmocka_unit_test(test_recv_batch_reads_the_queue_in_one_call),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
