#!/usr/bin/env bash
# A long `play --rate RATE LOG` into `gazepick live` (as scripts/bench_live.sh: live on core 0 with
# one rayon thread, play on core 1, loopback): live's resident memory every EVERY seconds, then
# its counters (docs/BENCHMARKS.md, "Live").
#   bash scripts/soak_live.sh LOG RATE [EVERY_S] [PORT]     (GAZEPICK=path/to/gazepick)
set -u
G=${GAZEPICK:-target/release/gazepick}
LOG=$1; RATE=$2; EVERY=${3:-30}; PORT=${4:-7481}
RAYON_NUM_THREADS=1 taskset -c 0 $G live --listen tcp/127.0.0.1:$PORT --json --idle-exit-s 3 --stats-every-s 60 > soak.out 2> soak.err &
LPID=$!
sleep 2
taskset -c 1 $G play "$LOG" --connect tcp/127.0.0.1:$PORT --rate "$RATE" --wait-s 1 2> soak_play.err &
PPID_=$!
t0=$(date +%s)
while kill -0 $PPID_ 2>/dev/null; do
  echo "t=$(( $(date +%s) - t0 )) s rss $(grep VmRSS /proc/$LPID/status | awk '{print $2/1024}') MB"
  sleep "$EVERY"
done
grep VmHWM /proc/$LPID/status
wait $LPID
echo "live exit $?"
tail -1 soak.out | python3 -c "import json,sys; v=json.loads(sys.stdin.read()); l=v['live']; l.pop('per_answer', None); print(json.dumps(l)); print('answers', len(v['answers']), 'estimates', len(v['estimates']))"
