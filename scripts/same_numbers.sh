#!/bin/bash
# Do two commits give the same numbers? Runs the same seeded MORF commands (a course DIL
# and fixed 1.6 Hz trial on a 1 m course, evaluate walk and steer, a 2-iteration learn,
# run --backend sim, a 2-point sweep) on each commit's source and compares every summary
# byte by byte (manifest.json and timing files differ by design: paths, clock).
# Usage: scripts/same_numbers.sh BEFORE_REV AFTER_REV [WORK_DIR]   (about 5 min each)
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
WORK=${3:-$(mktemp -d)}
PY=$ROOT/.venv/bin/python
run_all() {   # SRC OUT
  local src=$1 out=$2
  mkdir -p "$out" && cd "$out"
  L=(env PYTHONPATH="$src" "$PY" -c 'import sys; from locoadapt.cli import entry; sys.argv[0] = "locoadapt"; entry()')
  env PYTHONPATH="$src" "$PY" -c "
import json
from locoadapt.tasks.course import default_course
json.dump(default_course(straight_m=1.0, settled_m=0.5, max_time_s=20.0).to_json(), open('tiny.json', 'w'))"
  "${L[@]}" course --layout tiny.json --trials 1 --out course-dil > log.txt 2>&1
  "${L[@]}" course --layout tiny.json --trials 1 --controller fixed --frequency 1.6 --out course-fixed >> log.txt 2>&1
  "${L[@]}" evaluate walk --rollouts 2 --out eval-walk >> log.txt 2>&1
  "${L[@]}" evaluate steer --rollouts 2 --out eval-steer >> log.txt 2>&1
  "${L[@]}" learn walk --runs 1 --iterations 2 --rollouts 2 --no-eval --out learn-walk >> log.txt 2>&1
  "${L[@]}" run --backend sim --seconds 3 --log run-sim.csv >> log.txt 2>&1
  "${L[@]}" sweep --param frequency_hz=0.6,1.0 --trials 1 --param max_time_s=20 --out sweep >> log.txt 2>&1
}
for side in before after; do
  rev=$([ $side = before ] && echo "$1" || echo "$2")
  git -C "$ROOT" worktree add -f --detach "$WORK/src-$side" "$rev" > /dev/null 2>&1
  run_all "$WORK/src-$side/src" "$WORK/$side"
  git -C "$ROOT" worktree remove --force "$WORK/src-$side"
done
cd "$WORK/before"
status=0
while read -r f; do
  case "$f" in */manifest.json|*/timing.json|*/timing.csv|./log.txt) continue ;; esac
  if cmp -s "$f" "$WORK/after/$f"; then echo "same $f"; else echo "DIFFERENT $f"; status=1; fi
done < <(find . -type f \( -name '*.json' -o -name '*.csv' \) | sort)
exit $status
