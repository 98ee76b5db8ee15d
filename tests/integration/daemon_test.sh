#!/usr/bin/env bash
# thermocelld's command line: --version, --check-config on the shipped and on
# broken configurations (a misspelt key, hostile YAML), and a clean end on SIGTERM and SIGINT with the demo cell's
# simulators running (so this test runs alone: they bind the cell's fixed ports), and
# one daemon per socket and jobs root.
set -uo pipefail
daemon=$1
root=$2
ctl=$3
fail() { echo "FAIL: $*"; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

"$daemon" --version | grep -qE '^thermocelld [0-9]+\.[0-9]+\.[0-9]+$' || fail "--version"

"$daemon" --config "$root/config/cells/demo.yaml" --check-config >"$work/out" 2>"$work/err" ||
  fail "check-config rejected the shipped demo cell: $(cat "$work/err")"
grep -q "fields: 30" "$work/out" || fail "resolved configuration lacks the plan's fields"
grep -q "is valid" "$work/err" || fail "check-config did not say the file is valid"

# A broken copy: a misspelt key on a known line.
cp -r "$root/config" "$work/config"
sed -i 's/^    profile: generator$/    profle: generator/' "$work/config/cells/demo.yaml"
line=$(grep -n 'profle' "$work/config/cells/demo.yaml" | cut -d: -f1)
[ -n "$line" ] || fail "could not break the fixture"
"$daemon" --config "$work/config/cells/demo.yaml" --check-config >/dev/null 2>"$work/err"
code=$?
[ "$code" -eq 78 ] || fail "a broken configuration exited $code, expected 78 (EX_CONFIG)"
# The first problem is the now-missing profile, reported at the lamps mapping, or
# the unknown key; either way the message names file, line and key.
grep -qE "demo.yaml:[0-9]+:[0-9]+: devices\.lamps\.(profile|profle): " "$work/err" ||
  fail "error does not name file, line and key: $(cat "$work/err")"

# YAML no key table expects: a list as a key, and nesting deeper than any file of
# ours. A refusal naming the file (exit 78), never an abort.
printf 'format: thermocell-cell-v1\n? [a, b]\n: 1\n' >"$work/list-key.yaml"
printf 'format: thermocell-cell-v1\nname: %s%s\n' "$(printf '[%.0s' $(seq 1 20000))" "$(printf ']%.0s' $(seq 1 20000))" >"$work/deep.yaml"
for bad in list-key deep; do
  "$daemon" --config "$work/$bad.yaml" --check-config >/dev/null 2>"$work/err"
  code=$?
  [ "$code" -eq 78 ] || fail "$bad.yaml exited $code, expected 78: $(head -c 300 "$work/err")"
  grep -q "$bad.yaml:[0-9]*:[0-9]*: " "$work/err" || fail "$bad.yaml: the error does not name file and place: $(head -c 300 "$work/err")"
done

"$daemon" --check-config >/dev/null 2>&1
[ $? -eq 64 ] || fail "missing --config should be a usage error (64)"

for sig in TERM INT; do
  "$daemon" --config "$root/config/cells/demo.yaml" --socket "$work/ctl.sock" >"$work/run.out" 2>"$work/run.err" &
  pid=$!
  for _ in $(seq 1 200); do grep -q "waiting for the PLC or thermocellctl" "$work/run.err" && break; sleep 0.05; done
  grep -q "waiting for the PLC or thermocellctl" "$work/run.err" || { kill -9 $pid; fail "daemon did not start: $(cat "$work/run.err")"; }
  [ "$(stat -c %a "$work/ctl.sock")" = 660 ] || fail "the operator socket is not mode 0660"
  kill -$sig $pid
  wait $pid
  code=$?
  [ "$code" -eq 0 ] || fail "SIG$sig ended the daemon with $code"
  grep -q "received SIG$sig, shutting down" "$work/run.err" || fail "no shutdown message for SIG$sig"
done
# A second daemon on the same socket, or on the same jobs root, refuses and leaves
# the first one serving.
"$daemon" --config "$root/config/cells/demo.yaml" --socket "$work/ctl.sock" >"$work/run.out" 2>"$work/run.err" &
pid=$!
for _ in $(seq 1 200); do grep -q "waiting for the PLC or thermocellctl" "$work/run.err" && break; sleep 0.05; done
grep -q "waiting for the PLC or thermocellctl" "$work/run.err" || { kill -9 $pid; fail "daemon did not start: $(cat "$work/run.err")"; }
for socket in "$work/ctl.sock" "$work/other.sock"; do
  timeout 20 "$daemon" --config "$root/config/cells/demo.yaml" --socket "$socket" >"$work/second.out" 2>"$work/second.err"
  code=$?
  [ "$code" -eq 69 ] || { kill -9 $pid; fail "a second daemon on $socket ended with $code, not 69: $(tail -3 "$work/second.err")"; }
  grep -q "thermocelld pid $pid already uses the" "$work/second.err" ||
    { kill -9 $pid; fail "the second daemon does not name the first: $(tail -3 "$work/second.err")"; }
  [ -S "$work/ctl.sock" ] || { kill -9 $pid; fail "the second daemon removed the first one's socket"; }
done
[ ! -e "$work/other.sock" ] || { kill -9 $pid; fail "the refused daemon created its socket"; }
"$ctl" --socket "$work/ctl.sock" status >"$work/status.out" 2>&1 ||
  { kill -9 $pid; fail "the first daemon no longer answers after the second was refused: $(cat "$work/status.out")"; }
kill -TERM $pid
wait $pid
echo "daemon test: passed"
