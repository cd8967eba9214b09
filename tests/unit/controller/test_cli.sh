#!/bin/sh
# The command line of tank-controller without a CAN bus: help texts, and every kind of bad usage or
# configuration exits with status 2 and a message naming the problem (contracts.md section 4).
set -u
EXE=$1
FIS=$2
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
fail=0

# expect STATUS PATTERN ARGS...: runs EXE ARGS, checks the exit status and that stderr+stdout match PATTERN.
expect() {
    want=$1
    pattern=$2
    shift 2
    "$EXE" "$@" >"$TMP/out" 2>&1
    got=$?
    if [ "$got" -ne "$want" ] || ! grep -q -- "$pattern" "$TMP/out"; then
        echo "FAIL: $EXE $* -> status $got (want $want), output:"
        cat "$TMP/out"
        echo "(wanted pattern: $pattern)"
        fail=1
    fi
}

expect 0 "Usage: tank-controller" --help
expect 0 "| \`h2\` | double | \`9\` |" --help-config
expect 0 "^h2 = 14$" --print-config --setpoint 14
# The CAN and LCM keys carry the plant's names; the former [io] names still work and warn, naming the new key.
expect 0 "^iface = vcan7$" --print-config --set io.iface=vcan7
expect 0 "^tank-controller: --set io.iface=vcan7: warning: \[io\] iface is deprecated; use \[can\] iface$" --print-config --set io.iface=vcan7
printf '[io]\nlcm_url = udpm://239.255.76.67:7700\n' >"$TMP/old.ini"
expect 0 "^url = udpm://239.255.76.67:7700$" --print-config --config "$TMP/old.ini"
expect 0 "$TMP/old.ini:2: warning: \[io\] lcm_url is deprecated; use \[lcm\] url" --print-config --config "$TMP/old.ini"
expect 0 "^iface = vcan8$" --print-config --iface vcan8
expect 0 "^url = udpm://239.255.76.67:7701$" --print-config --set lcm.url=udpm://239.255.76.67:7701
# [pid] tt: auto by default, a number of seconds of at least one period, or the former 0 (warns, means auto).
expect 0 "^tt = auto$" --print-config
expect 0 "^tt = 2.5$" --print-config --set pid.tt=2.5
expect 0 "^tt = auto$" --print-config --set pid.tt=0
expect 0 "^tank-controller: --set pid.tt=0: warning: \[pid\] tt = 0 is deprecated; use \[pid\] tt = auto$" --print-config --set pid.tt=0
expect 2 "^tank-controller: pid.tt = 0.005 s is shorter than time.period = 0.01 s; allowed: auto or >= one period$" --print-config --set pid.tt=0.005
expect 2 "\[pid\] tt = 'soon': neither a number nor 'auto'; allowed: auto, or 0.001 .. 1000 s" --set pid.tt=soon
if "$EXE" --print-config --set can.iface=vcan9 --lcm-url udpm://239.255.76.67:7702 2>&1 | grep -q deprecated; then
    echo "FAIL: the new key names must not warn"
    fail=1
fi
expect 2 "unexpected argument 'bogus'" bogus
expect 2 "Try 'tank-controller --help'" --no-such-option
expect 2 "^tank-controller: --setpoint: \[setpoint\] h2 = '45': out of range; allowed: 0 .. 30 cm" --setpoint 45
expect 2 "setpoint.h2: setpoint 18 cm needs a steady tank-1 level" --setpoint 18
expect 2 "--set pid.kq=1: \[pid\] kq = '1': unknown key in \[pid\]" --set pid.kq=1
expect 2 "--time: \[time\] mode = 'fast': unknown name; allowed: realtime, scaled, lockstep" --time fast
printf '[setpoint]\nh2 = 9\n[pid]\nkp = many\n' >"$TMP/bad.ini"
expect 2 "$TMP/bad.ini:4: \[pid\] kp = 'many': not a number; allowed: 0 .. 1000000 cm^3/s per cm" --config "$TMP/bad.ini"
printf '[contrl]\nalgorithm = pid\n' >"$TMP/sect.ini"
expect 2 "$TMP/sect.ini:2: \[contrl\] algorithm = 'pid': unknown section" --config "$TMP/sect.ini"
expect 2 "$TMP/none.ini: cannot open: No such file or directory" --config "$TMP/none.ini"
printf '1 setpoint.h2 10\n0.5 setpoint.h2 11\n' >"$TMP/order.ev"
expect 2 "$TMP/order.ev:2: time 0.5 s is before the previous event's 1 s" --events "$TMP/order.ev"
printf '1 time.period 0.02\n' >"$TMP/rt.ev"
expect 2 "$TMP/rt.ev:1: \[time\] period = '0.02': not a run-time key" --events "$TMP/rt.ev"
expect 2 "fuzzy.fis = '$TMP/none.fis': line 0:" --fis "$TMP/none.fis"
# A CAN interface that does not exist (or no AF_CAN on this kernel): the protocol layer's message, status 2.
expect 2 "nosuchcan0\|no SocketCAN" --iface nosuchcan0 --fis "$FIS"
# Simulated time on an interface that is not a virtual CAN bus (issue 11, defect 7a): the loopback
# interface is a real, non-vcan interface on every host; the refusal comes before the bus is opened.
expect 2 "^tank-controller: time.mode = lockstep on can.iface = lo, which is not a virtual CAN interface (vcan/vxcan).*time.allow_simulated_on_real_bus = true$" --iface lo --time lockstep --fis "$FIS"
expect 2 "^tank-controller: time.mode = scaled on can.iface = lo" --iface lo --time scaled --fis "$FIS"
# Forced, or realtime: the check passes and the bus is opened (which then fails: lo is not CAN).
for args in "--time lockstep --set time.allow_simulated_on_real_bus=true" "--time realtime"; do
    # shellcheck disable=SC2086
    "$EXE" --iface lo $args --fis "$FIS" >"$TMP/out" 2>&1
    if [ $? -ne 2 ] || grep -q "not a virtual CAN" "$TMP/out"; then
        echo "FAIL: --iface lo $args must pass the simulated-time check:"
        cat "$TMP/out"
        fail=1
    fi
done
expect 0 "^lcm_commands = auto$" --print-config
expect 0 "^events_commands = off$" --print-config --set remote.events_commands=off
expect 2 "\[remote\] lcm_commands = 'maybe': unknown name; allowed: auto, on, off" --set remote.lcm_commands=maybe
# fuzzy-eval dispatches to the algorithms' tool.
printf '0 0\n' | "$EXE" fuzzy-eval --fis "$FIS" >"$TMP/eval" 2>&1 || { echo "FAIL: fuzzy-eval"; cat "$TMP/eval"; fail=1; }
[ "$(wc -w <"$TMP/eval")" -eq 3 ] || { echo "FAIL: fuzzy-eval should print 3 outputs"; cat "$TMP/eval"; fail=1; }
exit $fail
