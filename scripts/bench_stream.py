#!/usr/bin/env python3
"""Peak memory and time of the CLI against log length (issue 22): one generated scene with a wearer
trial (30 Hz scene frames), stretched by `gazepick stretch` to 10, 60 and 600 s of 30 Hz depth +
colour, 30 Hz glasses frames and 200 Hz gaze; then `run --json`, `run --annotate`, `estimate --at`
and `inspect` on each, their peak resident memory from wait4's rusage and their wall time.

    python3 scripts/bench_stream.py [--seconds 10 60 600] [--before OLD_GAZEPICK] [--work DIR]

`--before` also runs another build (e.g. the one before streaming) on the logs up to
`--before-max-s` seconds, under an address-space limit so that it fails instead of swapping the
machine, and prints the ratios. Results go to stdout as a table and to WORK/bench_stream.json.
"""
import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def measure(cmd, limit_bytes=None):
    """(exit code, wall s, peak RSS MB, stdout) of `cmd`."""

    def limit():
        if limit_bytes:
            resource.setrlimit(resource.RLIMIT_AS, (limit_bytes, limit_bytes))

    t0 = time.monotonic()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, preexec_fn=limit)
    out = p.stdout.read()
    _, status, usage = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    return p.returncode, time.monotonic() - t0, usage.ru_maxrss / 1024.0, out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, nargs="+", default=[10, 60, 600])
    ap.add_argument("--gazepick", default=os.path.join(ROOT, "target/release/gazepick"))
    ap.add_argument("--before", help="another gazepick binary to compare with")
    ap.add_argument("--before-max-s", type=float, default=60, help="longest log given to --before")
    ap.add_argument("--before-limit-gb", type=float, default=16, help="address-space limit of --before")
    ap.add_argument("--work", default="/tmp/gazepick-bench-stream")
    args = ap.parse_args()
    os.makedirs(args.work, exist_ok=True)
    scene_dir = os.path.join(args.work, "scene")
    scene = os.path.join(scene_dir, "scene_00000.mcap")
    if not os.path.exists(scene):
        shutil.rmtree(scene_dir, ignore_errors=True)
        subprocess.run([args.gazepick, "generate", "--count", "1", "--wearer", "--frame-step", "1", "--out", scene_dir],
                       check=True)
    rows = []
    for seconds in args.seconds:
        log = os.path.join(args.work, f"long_{seconds:g}s.mcap")
        if not os.path.exists(log):
            subprocess.run([args.gazepick, "stretch", scene, log, "--seconds", f"{seconds:g}"], check=True)
        size_mb = os.path.getsize(log) / 1e6
        builds = [("ours", args.gazepick, None)]
        if args.before and seconds <= args.before_max_s:
            builds.append(("before", args.before, int(args.before_limit_gb * (1 << 30))))
        for name, exe, limit in builds:
            annotated = os.path.join(args.work, f"annotated_{name}_{seconds:g}s.mcap")
            if os.path.exists(annotated):
                os.remove(annotated)
            for what, cmd in [
                ("run --json", [exe, "run", log, "--json"]),
                ("run --annotate", [exe, "run", log, "--annotate", annotated]),
                ("estimate --at 5", [exe, "estimate", log, "--at", "5", "--json"]),
                ("inspect", [exe, "inspect", log, "--json"]),
            ]:
                code, wall, mb, out = measure(cmd, limit)
                row = {"build": name, "log_s": seconds, "log_mb": round(size_mb, 1), "command": what,
                       "exit": code, "wall_s": round(wall, 2), "peak_rss_mb": round(mb, 1)}
                if what == "run --json" and code == 0:
                    report = json.loads(out)
                    row["estimates"] = len(report["estimates"])
                    row["answers"] = len(report["answers"])
                    row["glasses_frames"] = report["glasses_frames"]
                rows.append(row)
                print(json.dumps(row), flush=True)
            if os.path.exists(annotated):
                os.remove(annotated)
    print()
    print(f"{'log':>6} {'MB':>8} {'command':<16} {'build':<7} {'exit':>4} {'wall s':>8} {'peak MB':>8} {'vs before':>10}")
    for r in rows:
        ratio = ""
        b = [x for x in rows if x["build"] == "before" and x["log_s"] == r["log_s"] and x["command"] == r["command"]]
        if r["build"] == "ours" and b and b[0]["exit"] == 0:
            ratio = f"{r['peak_rss_mb'] / b[0]['peak_rss_mb']:.3f}x"
        print(f"{r['log_s']:>6g} {r['log_mb']:>8.1f} {r['command']:<16} {r['build']:<7} {r['exit']:>4} "
              f"{r['wall_s']:>8.2f} {r['peak_rss_mb']:>8.1f} {ratio:>10}")
    with open(os.path.join(args.work, "bench_stream.json"), "w") as f:
        json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
