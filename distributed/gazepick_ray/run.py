"""`python -m gazepick_ray.run KIND --shards N --out URL [-- gazepick options]`: a sharded
`gazepick generate`, `dataset` or `eval identify` on a Ray cluster (or a local one), every shard
a Ray task, retried on failure, skipped when a previous run completed it, merged at the end.

    python -m gazepick_ray.run generate --shards 64 --out s3://bucket/run1 -- --spec scenes/occlusion200.toml --count 6400
    python -m gazepick_ray.run eval-identify --shards 8 --out /shared/eval1 -- --count 200 --localize

`--address auto` joins a running cluster (as under `ray job submit`); without it a local cluster
of this machine's cores is started.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import sys
import time
from pathlib import Path

from . import shards as sh


def parse(argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    p = argparse.ArgumentParser(prog="gazepick_ray.run", description=__doc__.split("\n\n")[0])
    p.add_argument("kind", choices=sh.KINDS)
    p.add_argument("--shards", type=int, required=True, help="tasks, one scene range each (i/N)")
    p.add_argument("--out", required=True, help="output folder or fsspec URL every worker reaches")
    p.add_argument("--binary", default="gazepick", help="the gazepick binary on the workers (default: on PATH)")
    p.add_argument("--num-cpus", type=float, default=1.0, help="cores per task (Ray's num_cpus)")
    p.add_argument("--max-retries", type=int, default=2, help="attempts after the first, per shard")
    p.add_argument("--address", default=None, help="Ray cluster address (auto: the one this job runs in)")
    p.add_argument("--overwrite", action="store_true", help="replace merged files already in --out")
    p.add_argument("--ship-binary", action="store_true",
                   help="send --binary to the workers through Ray's object store instead of expecting it there")
    own, rest = (argv[: argv.index("--")], argv[argv.index("--") + 1 :]) if "--" in argv else (argv, [])
    return p.parse_args(own), rest


def runtime_env() -> dict:
    """Ray's runtime_env for the job: this package as a module every worker imports."""
    return {"py_modules": [str(Path(__file__).resolve().parent)]}


def run(job: sh.Job, address: str | None = None, overwrite: bool = False, log=print, ship_binary: bool = False) -> dict:
    """Run `job`'s shards not done yet as Ray tasks, then merge; returns timings and what ran.
    With `ship_binary`, `job.binary` (a file here) travels to the workers through Ray's object
    store (each node writes it once, by content hash)."""
    import fsspec
    import ray

    fs, root = fsspec.core.url_to_fs(job.out)
    for name in sh.merged_files(job.kind):
        if fs.exists(f"{root.rstrip('/')}/{name}") and not overwrite:
            raise FileExistsError(f"{job.out}/{name}: this run was merged already (--overwrite merges again)")
    fs.makedirs(root, exist_ok=True)
    todo = [i for i in range(job.shards) if not sh.is_done(job, i)]
    skipped = job.shards - len(todo)
    if skipped:
        log(f"{skipped} of {job.shards} shards are complete in {job.out}: not run again")
    if not ray.is_initialized():
        ray.init(address=address, log_to_driver=False, runtime_env=runtime_env())
    shipped = None
    if ship_binary:
        data = Path(job.binary).read_bytes()
        shipped = (hashlib.sha256(data).hexdigest()[:16], ray.put(data))
        job = dataclasses.replace(job, driver_binary=job.binary)
    task = ray.remote(sh.run_shard).options(
        num_cpus=job.num_cpus, max_retries=job.max_retries, retry_exceptions=True
    )
    t0 = time.monotonic()
    pending = {task.remote(job, i, *(shipped or ())): i for i in todo}
    failed = []
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        i = pending.pop(ready[0])
        try:
            ray.get(ready[0])
            log(f"shard {i}/{job.shards} done ({time.monotonic() - t0:.1f} s)")
        except Exception as e:  # the task failed on its last attempt
            failed.append((i, e))
            log(f"shard {i}/{job.shards} failed after {job.max_retries + 1} attempts: {e}")
    shards_s = time.monotonic() - t0
    if failed:
        raise RuntimeError(f"{len(failed)} shard(s) failed ({', '.join(str(i) for i, _ in failed)}); run again to resume")
    merged = sh.merge(job, overwrite=overwrite)
    log(f"merged {job.shards} shards into {merged}")
    return {"ran": todo, "skipped": skipped, "shards_s": shards_s, "merged": merged}


def main(argv: list[str] | None = None) -> int:
    a, rest = parse(sys.argv[1:] if argv is None else argv)
    job = sh.Job(a.kind, a.shards, a.out, a.binary, tuple(rest), a.num_cpus, a.max_retries)
    try:
        run(job, a.address, a.overwrite, ship_binary=a.ship_binary)
    except (RuntimeError, FileExistsError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
