#!/usr/bin/env bash
# catch_discover_tests hands test names to CMake as a list: a ';' or a bracket in
# a TEST_CASE name silently merges or splits ctest entries, so none may hold one.
set -uo pipefail
root=$1
bad=$(grep -rnE 'TEST_CASE\("[^"]*[][;]' "$root/tests" --include='*.cpp' || true)
if [ -n "$bad" ]; then
  echo "FAIL: test names with ';' or brackets:"
  echo "$bad"
  exit 1
fi
echo "test names: passed"
