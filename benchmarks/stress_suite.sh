#!/usr/bin/env bash
# The test suite N times in a row beside two busy processes (issue 21's stress-like load on a
# 2-core machine), as CI runs it (CI=true). One line per run; exit code 1 if any run failed.
#   bash benchmarks/stress_suite.sh [N]     (default 10; from the repository root, .venv set up)
set -u
cd "$(dirname "$0")/.."
export CI=true MPLBACKEND=Agg
n=${1:-10}
python3 -c "while True: pass" & b1=$!
python3 -c "while True: pass" & b2=$!
trap 'kill $b1 $b2 2>/dev/null' EXIT
log=$(mktemp -d)
failed=0
for i in $(seq 1 "$n"); do
  t0=$(date +%s)
  .venv/bin/python -m pytest -q -p no:cacheprovider > "$log/run$i.txt" 2>&1
  rc=$?
  [ "$rc" -ne 0 ] && failed=1
  echo "run $i rc=$rc $(( $(date +%s) - t0 )) s load=$(cut -d' ' -f1-3 /proc/loadavg) $(tail -1 "$log/run$i.txt")"
done
echo "outputs in $log"
exit $failed
