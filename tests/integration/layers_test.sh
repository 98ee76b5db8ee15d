#!/usr/bin/env bash
# The layer check passes on the repository and catches each kind of breach.
set -uo pipefail
root=$1
check="$root/tools/check-layers"
fail() { echo "FAIL: $*"; exit 1; }

"$check" "$root" || fail "the repository breaks its own layer order"

fixture=$(mktemp -d)
trap 'rm -rf "$fixture"' EXIT
expect_breach() {  # folder file include-line expected-fragment
  rm -rf "${fixture:?}"/*
  mkdir -p "$fixture/$1"
  printf '%s\n' "$3" >"$fixture/$1/$2"
  out=$("$check" "$fixture" 2>&1) && fail "no breach reported for $1/$2 ($3)"
  grep -qF "$4" <<<"$out" || fail "breach report for $1/$2 lacks '$4': $out"
}
expect_breach reconstruction pnp.cpp '#include "config/plan.hpp"' 'reconstruction/pnp.cpp:1: includes "config/plan.hpp"'
expect_breach core clock.cpp '#include "reconstruction/rigid.hpp"' 'core/clock.cpp:1: includes "reconstruction/rigid.hpp"'
expect_breach drivers kuka.cpp '#include "sim/robot/sim.hpp"' 'drivers/kuka.cpp:1: includes "sim/robot/sim.hpp"'
expect_breach sim lamps.cpp '#include "drivers/lamps.hpp"' 'sim/lamps.cpp:1: includes "drivers/lamps.hpp"'
expect_breach sequencer flow.cpp '#include "drivers/kuka/eki_client.hpp"' 'the sequencer sees only drivers/*.hpp'
expect_breach protocols CMakeLists.txt 'target_link_libraries(x PUBLIC thermocell_config)' 'links thermocell_config'

# And what is allowed stays quiet.
rm -rf "${fixture:?}"/*
mkdir -p "$fixture/sequencer" "$fixture/controller"
echo '#include "drivers/robot.hpp"' >"$fixture/sequencer/flow.cpp"
echo '#include "sim/robot/sim.hpp"' >"$fixture/controller/compose.cpp"
mkdir -p "$fixture/reconstruction"
echo '#include "core/clock.hpp"' >"$fixture/reconstruction/pnp.cpp"
"$check" "$fixture" >/dev/null || fail "an allowed include was reported"
echo "layers test: passed"
