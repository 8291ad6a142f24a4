#!/bin/bash
# Start-up time of the yadecal commands that only look things up, this checkout (A) against
# an earlier commit (B), side by side in one farm-bench run per command (A B A B ...).
#   bash workflows/bench_cli_startup.sh [BASE_COMMIT] [STORE]
# BASE_COMMIT defaults to HEAD~1; STORE/A and STORE/B are run stores that hold
# `yadecal run ucs --particles 200` for each side (made here if missing: one YADE run each,
# about 15 s, one after the other), so that `run` is a cached look-up on both.
# N=runs per command (default 10).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
base_rev="${1:-HEAD~1}"
store="${2:-/tmp/yadecal_bench_store}"
py="$here/.venv/bin/python"
mkdir -p "$store"
base="$(mktemp -d)"
trap 'rm -rf "$base"' EXIT
git -C "$here" archive "$base_rev" | tar -x -C "$base"
# Run the CLI from the source tree given first, bypassing the editable install's finder.
launch='import sys
root = sys.argv.pop(1)
sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in repr(f)]
sys.path.insert(0, root)
import yadecal
assert yadecal.__file__.startswith(root), yadecal.__file__
try:
    from yadecal.cli.main import main
except ImportError:             # before the subpackages (e.g. 0a806b3): yadecal/cli.py
    from yadecal.cli import main
sys.argv[0] = "yadecal"
main()'
"$py" -c "$launch" "$here" run ucs --particles 200 --store "$store/A" > /dev/null
"$py" -c "$launch" "$base" run ucs --particles 200 --store "$store/B" > /dev/null
echo "A = $(git -C "$here" rev-parse --short HEAD) (+ working tree), B = $(git -C "$here" rev-parse --short "$base_rev")"
for c in "--help" "params" "rsm --help" "store --store $store/@" "run ucs --particles 200 --store $store/@"; do
  echo "=== yadecal ${c//@/A|B}   ($(uptime))"
  farm-bench -n "${N:-10}" --timeout 300 --vs "$py -c '$launch' $base ${c//@/B}" -- "$py" -c "$launch" "$here" ${c//@/A}
done
echo "=== end ($(uptime))"
