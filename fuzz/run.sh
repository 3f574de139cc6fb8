#!/usr/bin/env bash
# Seed the corpora from files made by other code (the Python mcap-ros2-support and rosbags writers, the real
# PCL and Neon files in ../shared/data) and run each fuzz target for SECONDS (default 180).
# Needs: rustup's nightly toolchain, `cargo install cargo-fuzz`, a C++ compiler.
#   bash fuzz/run.sh [SECONDS]
set -euo pipefail
cd "$(dirname "$0")"
secs="${1:-180}"
shared="${GAZEPICK_SHARED_DATA:-../../shared/data}"
corpus="${FUZZ_CORPUS:-/tmp/gazepick-fuzz-corpus}"
mkdir -p "$corpus"/{mcap_log,ros_message,pupil,pcd,ros_bag}
python3 ../scripts/write_mcap_ros2.py "$corpus/mcap_log/python.mcap" > /dev/null
# The bag target prepends the magic itself: its seeds are rosbags-written bags without it.
for c in none bz2 lz4; do
  rm -f "$corpus/ros_bag/python_$c.bag.full"
  python3 ../scripts/mcap_to_rosbag.py "$corpus/mcap_log/python.mcap" "$corpus/ros_bag/python_$c.bag.full" --bag "$c" > /dev/null
  tail -c +14 "$corpus/ros_bag/python_$c.bag.full" > "$corpus/ros_bag/python_$c.bag" && rm "$corpus/ros_bag/python_$c.bag.full"
done
cp "$shared/pcl/milk.pcd" "$corpus/pcd/"
printf '# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA ascii\n1 2 3\n4 5 6\n' > "$corpus/pcd/ascii.pcd"
n="$shared/neon-demo"
{ cat "$n/gaze ps1.raw"; printf '\xff'; cat "$n/gaze ps1.time"; printf '\xff'; cat "$n/worn ps1.raw"; printf '\xff'; \
  cat "$n/fixations ps1.raw"; printf '\xff'; cat "$n/fixations.dtype"; printf '\xff'; cat "$n/calibration.bin"; printf '\xff'; \
  cat "$n/info.json"; } > "$corpus/pupil/neon-demo.bin"
printf 'timestamp [ns],gaze x [px],gaze y [px],worn\n10,1.5,2.5,1\n20,3,4,0\n\xfftimestamp [ns]\n10\n' > "$corpus/pupil/cloud.bin"
for t in mcap_log ros_bag ros_message pupil pcd; do
  echo "== $t ($secs s)"
  cargo +nightly fuzz run "$t" "$corpus/$t" -- -max_total_time="$secs" -rss_limit_mb=2048 -malloc_limit_mb=512 2>&1 \
    | grep -E "^#[0-9]+ +DONE|Done [0-9]+ runs|ERROR|panicked|SUMMARY" || true
done
