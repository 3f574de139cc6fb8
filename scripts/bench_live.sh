#!/usr/bin/env bash
# `gazepick play --rate RATE LOG` into `gazepick live --hold-ms HOLD` on loopback: live on one
# core (core 0, RAYON_NUM_THREADS=1), play on core 1; live's resident memory at its start and at
# the end of play, its counters and latency percentiles (docs/BENCHMARKS.md, "Live").
# "extra" is trigger -> answer less the answer's compute; "past the data" also less the wait for
# the data the answer reads after its trigger (the gaze around its last frame: up to 16.7 ms of
# log time), i.e. what the node adds beyond the method's own look-ahead.
#   bash scripts/bench_live.sh LOG RATE [HOLD_MS] [PORT]   (GAZEPICK=path/to/gazepick; LIVE_ARGS=extra live flags)
set -u
G=${GAZEPICK:-target/release/gazepick}
LOG=$1; RATE=$2; HOLD=${3:-40}; PORT=${4:-7451}
RAYON_NUM_THREADS=1 taskset -c 0 $G live --listen tcp/127.0.0.1:$PORT --json --idle-exit-s 3 --hold-ms $HOLD --stats-every-s 5 ${LIVE_ARGS:-} > live_${RATE}_${HOLD}.out 2> live_${RATE}_$HOLD.err &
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
tail -1 live_${RATE}_${HOLD}.out | RATE=$RATE python3 -c "
import json, os, sys
v = json.loads(sys.stdin.read()); live = v['live']; rate = float(os.environ['RATE'])
per = live.pop('per_answer')
print(json.dumps(live)); print('answers', len(v['answers']), 'estimates', len(v['estimates']))
ahead = {a['trigger']['stamp_ns']: max(0.0, (max(c['stamp_ns'] for c in a['crops']) + 1e9 / 60 - a['trigger']['stamp_ns']) / 1e6) for a in v['answers'] if a['crops']}
def q(xs, p):
    xs = sorted(xs); return xs[round((len(xs) - 1) * p)] if xs else float('nan')
extra = [p['extra_ms'] for p in per]
past = [p['extra_ms'] - ahead.get(p['trigger_ns'], 0.0) / rate for p in per]
print('extra over compute p50 %.1f p99 %.1f ms; past the data p50 %.1f p99 %.1f ms; look-ahead p50 %.1f p99 %.1f ms (log time)' % (q(extra, .5), q(extra, .99), q(past, .5), q(past, .99), q(list(ahead.values()), .5), q(list(ahead.values()), .99)))
"
grep "^live:" live_${RATE}_$HOLD.err | tail -3
