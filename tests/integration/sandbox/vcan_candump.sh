#!/usr/bin/env bash
# Inside the sandbox (CTest label "vcan"): a frame sent with cansend on vcan0 reaches candump byte for byte.
set -euo pipefail

out=$(mktemp)
trap 'rm -f -- "$out"' EXIT
# -L prints "(timestamp) vcan0 123#DEADBEEF"; -n 1 exits after the first frame, timeout bounds a lost one.
timeout 10 candump -n 1 -L vcan0 >"$out" &
dump=$!
# candump may not have bound its socket yet: resend until it has taken one frame (or 5 s have passed).
for _ in $(seq 50); do
  kill -0 "$dump" 2>/dev/null || break
  cansend vcan0 123#DEADBEEF
  sleep 0.1
done
status=0
wait "$dump" || status=$?
if ((status != 0)); then
  echo "FAILED: candump exited with status $status (124: no frame within 10 s)" >&2
  exit 1
fi
frame=$(awk '{ print $2, $3 }' "$out")
if [[ $frame != "vcan0 123#DEADBEEF" ]]; then
  echo "FAILED: candump printed '$(cat "$out")', expected a line ending in 'vcan0 123#DEADBEEF'" >&2
  exit 1
fi
echo "passed: $frame"
