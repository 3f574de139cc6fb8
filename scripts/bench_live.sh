#!/usr/bin/env bash
# `gazepick play --rate RATE LOG` into `gazepick live --hold-ms HOLD` on loopback: live on one
# core (core 0, RAYON_NUM_THREADS=1), play on core 1; live's resident memory at its start and at
# the end of play, its counters and latency percentiles (docs/BENCHMARKS.md, "Live").
#   bash scripts/bench_live.sh LOG RATE [HOLD_MS] [PORT]      (GAZEPICK=path/to/gazepick)
set -u
G=${GAZEPICK:-target/release/gazepick}
LOG=$1; RATE=$2; HOLD=${3:-40}; PORT=${4:-7451}
RAYON_NUM_THREADS=1 taskset -c 0 $G live --listen tcp/127.0.0.1:$PORT --json --idle-exit-s 3 --hold-ms $HOLD --stats-every-s 5 > live_${RATE}_${HOLD}.out 2> live_${RATE}_$HOLD.err &
LPID=$!
sleep 2
rss() { grep VmRSS /proc/$LPID/status | awk '{print $2/1024 " MB"}'; }
echo "rss at start: $(rss)"
t0=$(date +%s.%N)
taskset -c 1 $G play $LOG --connect tcp/127.0.0.1:$PORT --rate $RATE --wait-s 1 2> play.err
t1=$(date +%s.%N)
echo "rss at end of play: $(rss)"
grep VmHWM /proc/$LPID/status
wait $LPID
echo "live exit $?; play took $(echo "$t1 - $t0" | bc) s"
tail -1 live_${RATE}_${HOLD}.out | python3 -c "import json,sys; v=json.loads(sys.stdin.read()); print(json.dumps(v['live'])); print('answers', len(v['answers']), 'estimates', len(v['estimates']))"
grep "^live:" live_${RATE}_$HOLD.err | tail -3
