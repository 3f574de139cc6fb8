"""Wall time of one process against a local Ray cluster on the same run, in one process:

    python bench.py --binary ../target/release/gazepick --workers 2 dataset -- --count 200

prints the single-process time, the sharded time (shards + merge), their ratio, each shard's own
time (from its index or shard file's `seconds`), and a projection to 8 and 64 machines from the
measured time per scene (stated as such: scheduling and upload overheads not included)."""

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from gazepick_ray import run as R  # noqa: E402
from gazepick_ray import shards as sh  # noqa: E402


def single(binary, kind, args, out):
    t = time.monotonic()
    if kind in sh.EVALS:
        cmd = [binary, "eval", kind.removeprefix("eval-"), *args]
    else:
        cmd = [binary, kind, *args, "--out", str(out)]
    subprocess.run(cmd, check=True, capture_output=True)
    return time.monotonic() - t


def main():
    own, rest = (sys.argv[1:sys.argv.index("--")], sys.argv[sys.argv.index("--") + 1:]) if "--" in sys.argv else (sys.argv[1:], [])
    p = argparse.ArgumentParser()
    p.add_argument("kind", choices=sh.KINDS)
    p.add_argument("--binary", required=True)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--shards", type=int, default=0, help="default: --workers")
    p.add_argument("--scenes", type=int, required=True, help="scenes of the run (its --count)")
    p.add_argument("--project", type=int, default=0, help="scenes of the projected run (default: --scenes)")
    a = p.parse_args(own)
    import ray

    shards = a.shards or a.workers
    with tempfile.TemporaryDirectory() as tmp:
        t_one = single(a.binary, a.kind, rest, Path(tmp) / "one")
        ray.init(num_cpus=a.workers, include_dashboard=False, log_to_driver=False, runtime_env=R.runtime_env())
        t = time.monotonic()
        r = R.run(sh.Job(a.kind, shards, str(Path(tmp) / "many"), a.binary, tuple(rest)), log=lambda m: None)
        t_many = time.monotonic() - t
        ray.shutdown()
    per_scene = r["shards_s"] * a.workers / a.scenes  # core-seconds per scene, as the shards ran
    out = {
        "kind": a.kind, "args": rest, "scenes": a.scenes, "workers": a.workers, "shards": shards,
        "cpus": os.cpu_count(), "single_s": round(t_one, 2), "ray_s": round(t_many, 2),
        "ray_shards_s": round(r["shards_s"], 2), "speedup": round(t_one / t_many, 3),
        "worker_s_per_scene": round(per_scene, 3),
        "projection_scenes": a.project or a.scenes,
        "projection_s": {
            f"{m} machines x {a.workers} cores": round(math.ceil((a.project or a.scenes) / (m * a.workers)) * per_scene, 1)
            for m in (1, 8, 64)
        },
    }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
