/* tank-plant's key table: defaults, translation into the libraries' configurations, and malformed
 * configurations and events files, each with its exact message. */
#include "test_util.h"

#include <string.h>

#include "plant_config.h"

/* The error as a user sees it ("file:line: message"). */
static const char *err_text(const tank_error_t *err)
{
    static char buf[TANK_ERROR_MESSAGE_MAX + TANK_ERROR_FILE_MAX + 16];
    return tank_error_format(err, buf, sizeof buf);
}
#include "tank_config_events.h"
#include "tank_config_print.h"

static plant_config_t cfg;

static void test_defaults_and_translation(void **state)
{
    (void)state;
    tank_error_t err;
    assert_int_equal(plant_config_defaults(&cfg, &err), TANK_CONFIG_OK);
    assert_int_equal(plant_config_check(&cfg, &err), TANK_CONFIG_OK);
    assert_string_equal(err.message, "");
    tank_model_config_t m;
    plant_config_model(&cfg, &m);
    assert_int_equal(m.kind, TANK_MODEL_NONLINEAR);
    assert_double_near(m.a1, 14.3, 0.0);
    assert_double_near(m.a3, 20.0, 0.0);
    assert_double_near(m.area2_cm2, 32.0, 0.0);
    assert_double_near(m.linear.den2_s2, 46.159, 0.0);
    assert_int_equal(m.max_steps_per_advance, 100000);
    level_sensor_config_t s1;
    level_sensor_config_t s2;
    plant_config_sensor(&cfg, 0, &s1);
    plant_config_sensor(&cfg, 1, &s2);
    assert_double_near(s1.step_s, 0.01, 0.0);
    assert_double_near(s1.rate_hz, 100.0, 0.0);
    assert_true(s1.seed != s2.seed);
    pump_node_config_t p;
    plant_config_pump(&cfg, &p);
    assert_double_near(p.watchdog_s, 0.5, 0.0);
    assert_double_near(p.qmax_cm3s, 300.0, 0.0);
    /* The default pump curve is the ideal drive's line, no dead band. */
    assert_int_equal(p.curve_n, 2);
    assert_double_near(p.curve_cmd_cm3s[1], 300.0, 0.0);
    assert_double_near(p.curve_flow_cm3s[1], 300.0, 0.0);
    assert_double_near(p.dead_band_cm3s, 0.0, 0.0);
    assert_int_equal(plant_config_period_us(&cfg), 10000);
    assert_string_equal(cfg.lcm.url, "udpm://239.255.76.67:7667?ttl=0");
    assert_string_equal(cfg.can.iface, "vcan0");
    assert_int_equal(cfg.time.mode, PLANT_TIME_REALTIME);
}

static void test_file_values(void **state)
{
    (void)state;
    tank_error_t err;
    assert_int_equal(plant_config_defaults(&cfg, &err), TANK_CONFIG_OK);
    const char *text = "[model]\ntype = linear\nh2_init = 9\n[level2]\nfault = drift\nfault_magnitude = 0.1\n"
                       "[time]\nmode = lockstep\nperiod = 0.005\n[run]\nseed = 42\n";
    assert_int_equal(tank_config_load_string(plant_config_schema(), &cfg, "plant.ini", text, &err),
                     TANK_CONFIG_OK);
    assert_int_equal(plant_config_check(&cfg, &err), TANK_CONFIG_OK); /* rate 100 Hz <= 200 Hz */
    assert_int_equal(cfg.model.type, TANK_MODEL_LINEAR_PAPER);
    assert_int_equal(cfg.level2.fault, LEVEL_SENSOR_FAULT_DRIFT);
    assert_int_equal(cfg.time.mode, PLANT_TIME_LOCKSTEP);
    assert_int_equal(cfg.run.seed, 42);
    assert_int_equal(plant_config_period_us(&cfg), 5000);
}

static void expect_load_error(const char *text, tank_config_status_t status, const char *msg)
{
    tank_error_t err;
    assert_int_equal(plant_config_defaults(&cfg, &err), TANK_CONFIG_OK);
    assert_int_equal(tank_config_load_string(plant_config_schema(), &cfg, "plant.ini", text, &err), status);
    assert_string_equal(err_text(&err), msg);
}

static void test_malformed_files(void **state)
{
    (void)state;
    expect_load_error(
        "[pumpp]\nx = 1\n", TANK_CONFIG_ERR_UNKNOWN_SECTION,
        "plant.ini:2: [pumpp] x = '1': unknown section; allowed: [model], [linear], [pump], [level1], "
        "[level2], [switch], [nodes], [rig], [cia401], [vendor], [disturbance], [leak], [bus], [time], [run], [lcm], "
        "[can]");
    expect_load_error(
        "[level1]\nratee = 5\n", TANK_CONFIG_ERR_UNKNOWN_KEY,
        "plant.ini:2: [level1] ratee = '5': unknown key in [level1]; allowed: rate, noise_std, quant, "
        "offset, gain, delay, range_min, range_max, spike_probability, fault, fault_magnitude, "
        "fault_reported");
    expect_load_error("[level2]\nnoise_std = -1\n", TANK_CONFIG_ERR_RANGE,
                      "plant.ini:2: [level2] noise_std = '-1': out of range; allowed: 0 .. 10 cm");
    expect_load_error(
        "[level1]\nfault = broken\n", TANK_CONFIG_ERR_BAD_VALUE,
        "plant.ini:2: [level1] fault = 'broken': unknown name; allowed: none, stuck, dropout, spike, "
        "drift, bad_crc, wrong_counter, fail_low, fail_high, noise, delay, offset, gain, wire_break");
    expect_load_error("[model]\na1 = abc\n", TANK_CONFIG_ERR_BAD_VALUE,
                      "plant.ini:2: [model] a1 = 'abc': not a number; allowed: 0 .. 1000 cm^(5/2)/s");
    expect_load_error("[time]\nmode = fast\n", TANK_CONFIG_ERR_BAD_VALUE,
                      "plant.ini:2: [time] mode = 'fast': unknown name; allowed: realtime, scaled, lockstep");
    expect_load_error(
        "[pump]\nfault_reported = maybe\n", TANK_CONFIG_ERR_BAD_VALUE,
        "plant.ini:2: [pump] fault_reported = 'maybe': not a boolean; allowed: true, false, 1, 0, "
        "yes, no, on, off");
}

static void expect_check_error(const char *text, const char *msg)
{
    tank_error_t err;
    assert_int_equal(plant_config_defaults(&cfg, &err), TANK_CONFIG_OK);
    assert_int_equal(tank_config_load_string(plant_config_schema(), &cfg, "plant.ini", text, &err),
                     TANK_CONFIG_OK);
    assert_int_equal(plant_config_check(&cfg, &err), TANK_CONFIG_ERR_CONFLICT);
    assert_string_equal(err_text(&err), msg);
}

/* rig.profile = cia401 with an equal raw-scaling pair: refused with the message the controller gives too
 * (protocol/cia401_scaling.h; tests/unit/controller/test_canopen_master.c). */
static void test_cia401_equal_pairs(void **state)
{
    (void)state;
    expect_check_error("[rig]\nprofile = cia401\n[cia401]\nai_raw_20ma = 4000\n",
                       "configuration: cia401.ai_raw_4ma = 4000 and cia401.ai_raw_20ma = 4000: the two raw "
                       "values of a scaling pair must differ; allowed: finite values at least 1 count apart");
    expect_check_error(
        "[rig]\nprofile = cia401\n[cia401]\nao_raw_zero = 30000\n",
        "configuration: cia401.ao_raw_zero = 30000 and cia401.ao_raw_full = 30000: the two raw "
        "values of a scaling pair must differ; allowed: finite values at least 1 count apart");
}

static void test_cross_key_errors(void **state)
{
    (void)state;
    expect_check_error(
        "[time]\nperiod = 0.02\n[level1]\nrate = 60\n",
        "configuration: [level1] rate = '60': faster than the plant sample rate; allowed: 0.01 .. 50 "
        "Hz (1/time.period)");
    expect_check_error(
        "[level2]\nrange_min = 20\nrange_max = 10\n",
        "configuration: [level2] range_min = '20': not below range_max = 10; allowed: range_min < "
        "range_max");
    expect_check_error(
        "[model]\nh2_init = 29\nrim2 = 25\n",
        "configuration: [model] h2_init = '29': above the rim; allowed: 0 .. 25 cm (model.rim2)");
    expect_check_error(
        "[model]\nqp_init = 200\nqmax = 150\n",
        "configuration: [model] qp_init = '200': above the pump limit; allowed: 0 .. 150 cm^3/s "
        "(model.qmax)");
    expect_check_error(
        "[model]\ntype = linear\nrim1 = 12\n",
        "configuration: [linear] h1op = '13.6': above the rim; allowed: 0 .. 12 cm (model.rim1)");
    expect_check_error("[model]\ntype = linear\nqmax = 90\n",
                       "configuration: [linear] qop = '95.64': above the pump limit; allowed: 0 .. 90 cm^3/s "
                       "(model.qmax)");
    expect_check_error(
        "[model]\ntype = linear\n[linear]\nh2op = 40\n",
        "configuration: [linear] h2op = '40': above the rim; allowed: 0 .. 30 cm (model.rim2)");
    expect_check_error("[pump]\ncurve_cmd = 0, 100, 300\n",
                       "configuration: [pump] curve_cmd has 3 points, curve_flow 2; allowed: the same number "
                       "of points, 2 .. 8");
    expect_check_error("[pump]\ncurve_cmd = 300\ncurve_flow = 300\n",
                       "configuration: [pump] curve_cmd has 1 points, curve_flow 1; allowed: the same number "
                       "of points, 2 .. 8");
    expect_check_error("[pump]\ncurve_cmd = 0, 150, 150\ncurve_flow = 0, 100, 200\n",
                       "configuration: [pump] curve_cmd point 3 = '150': not above point 2 = 150; allowed: "
                       "strictly increasing commands");
    expect_check_error("[pump]\ncurve_cmd = 0, 150, 300\ncurve_flow = 0, 160, 150\n",
                       "configuration: [pump] curve_flow point 3 = '150': below point 2 = 160; allowed: "
                       "non-decreasing flows (a monotonic pump curve)");
    expect_check_error(
        "[level1]\ndelay = 60\n[time]\nperiod = 0.001\n",
        "configuration: [level1] delay = '60': longer than the sensor's history; allowed: 0 .. 8.19 s "
        "(8190 * time.period)");
}

static void expect_events_error(const char *text, tank_config_status_t status, const char *msg)
{
    tank_config_event_t storage[8];
    tank_config_events_t events;
    tank_config_events_init(&events, storage, 8);
    tank_error_t err;
    assert_int_equal(tank_config_events_load_string(&events, plant_config_schema(), "ev.txt", text, &err),
                     status);
    assert_string_equal(err_text(&err), msg);
}

static void test_events(void **state)
{
    (void)state;
    tank_config_event_t storage[8];
    tank_config_events_t events;
    tank_config_events_init(&events, storage, 8);
    tank_error_t err;
    assert_int_equal(tank_config_events_load_string(&events, plant_config_schema(), "ev.txt",
                                                    "# scenario\n10 disturbance.qd2 -20\n20 model.a2 18\n"
                                                    "30 level1.fault stuck\n30 pump.fault dead\n",
                                                    &err),
                     TANK_CONFIG_OK);
    assert_int_equal(events.count, 4);
    expect_events_error(
        "0.5 model.tc 2\n", TANK_CONFIG_ERR_NOT_RUNTIME,
        "ev.txt:1: [model] tc = '2': not a run-time key; allowed: model.a1, model.a2, model.a3, "
        "pump.fault, pump.fault_magnitude, level1.fault, level1.fault_magnitude, level2.fault, "
        "level2.fault_magnitude, switch.fault1, switch.fault2, switch.node_fault, disturbance.qd1, "
        "disturbance.qd2, "
        "leak.a1, leak.a2, bus.loss, run.die");
    expect_events_error(
        "1 pump.fault melted\n", TANK_CONFIG_ERR_BAD_VALUE,
        "ev.txt:1: [pump] fault = 'melted': unknown name; allowed: none, stuck, dead, runaway, reversed");
    expect_events_error(
        "2 level1.fault stuck\n1 level1.fault none\n", TANK_CONFIG_ERR_EVENT_ORDER,
        "ev.txt:2: time 1 s is before the previous event's 2 s; allowed: non-decreasing times");
}

static void test_markdown_reference(void **state)
{
    (void)state;
    char buf[65536];
    FILE *f = fmemopen(buf, sizeof(buf), "w");
    assert_non_null(f);
    assert_int_equal(tank_config_print_markdown(plant_config_schema(), f), 0);
    fclose(f);
    assert_non_null(strstr(buf, "# tank-plant configuration keys"));
    assert_non_null(strstr(buf, "## [level2]"));
    assert_non_null(strstr(buf, "| `watchdog` |"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults_and_translation),
        cmocka_unit_test(test_file_values),
        cmocka_unit_test(test_malformed_files),
        cmocka_unit_test(test_cross_key_errors),
        cmocka_unit_test(test_cia401_equal_pairs),
        cmocka_unit_test(test_events),
        cmocka_unit_test(test_markdown_reference),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
