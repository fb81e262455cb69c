#!/bin/bash
# Run one test file against named mutants in mutants/ (left by a `mutmut run`), without the
# slow re-run: killed or SURVIVED per mutant. docs/testing.md, "Reproducing a per-module run".
#   tests/mutation/try_mutants.sh tests/unit/core/test_x.py companion.core.x.x_f__mutmut_3 ...
set -u
root=$(cd "$(dirname "$0")/../.." && pwd)
test_file=$1; shift
# The test is copied into mutants/ so that pytest's rootdir there imports the mutated code.
cp "$root/$test_file" "$root/mutants/$test_file"
cd "$root/mutants" || exit 2
for m in "$@"; do
  if MUTANT_UNDER_TEST=$m HOMING_MUTATION=1 PYTHONPATH=. nice -n 15 "$root/.venv/bin/python" \
      -m pytest -q -x -p no:cacheprovider "$test_file" > /dev/null 2>&1; then
    echo "SURVIVED $m"
  else
    echo "killed $m"
  fi
done
