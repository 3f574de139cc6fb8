"""What one shard is: its command line, the files that say it is done, and where it writes.

Plain functions, no Ray: the driver (`gazepick_ray.run`) maps them onto Ray tasks.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import fsspec

KINDS = ("generate", "dataset", "eval-identify", "eval-shape")
EVALS = ("eval-identify", "eval-shape")


@dataclass(frozen=True)
class Job:
    """One sharded run: `kind` with `args` (the subcommand's own options, without --out/--shard),
    in `shards` shards, written under the fsspec URL (or local folder) `out`."""

    kind: str
    shards: int
    out: str
    binary: str = "gazepick"
    args: tuple[str, ...] = ()
    num_cpus: float = 1.0
    max_retries: int = 2
    env: dict[str, str] = field(default_factory=dict)
    # The binary the driver merges with (default: `binary`; differs when the workers' is shipped).
    driver_binary: str | None = None
    # Write each shard in a local temporary folder and upload it through fsspec, as for a remote
    # URL (always so for one), also when `out` is a local folder.
    stage: bool = False

    @property
    def direct(self) -> bool:
        """Whether shards write straight into `out` (a local folder, not staged)."""
        return is_local(self.out) and not self.stage

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"kind {self.kind!r}: one of {', '.join(KINDS)}")
        if self.shards < 2:
            raise ValueError(f"shards {self.shards}: at least 2 (one shard is a plain run)")


def done_file(kind: str, i: int, n: int) -> str:
    """The file, relative to the output, whose presence (and `complete`) says shard i/n is done."""
    if kind == "generate":
        return f"index-{i}-of-{n}.json"
    if kind == "dataset":
        return f"dataset-{i}-of-{n}.json"
    return f"shards/{kind.removeprefix('eval-')}-{i}-of-{n}.json"


def is_done(job: Job, i: int) -> bool:
    """Whether shard i's output says it completed (then it is not run again)."""
    fs, root = fsspec.core.url_to_fs(job.out)
    path = f"{root.rstrip('/')}/{done_file(job.kind, i, job.shards)}"
    if not fs.exists(path):
        return False
    if job.kind in EVALS:
        return True  # written whole, only by a shard that finished
    with fs.open(path, "r") as f:
        try:
            return json.load(f).get("complete") is True
        except json.JSONDecodeError:
            return False


def is_local(url: str) -> bool:
    fs, _ = fsspec.core.url_to_fs(url)
    return "file" in (fs.protocol if isinstance(fs.protocol, tuple) else (fs.protocol,))


def shard_command(job: Job, i: int, out_dir: str) -> list[str]:
    """The command line of shard i writing into the local folder `out_dir`."""
    shard = f"{i}/{job.shards}"
    if job.kind in EVALS:
        target = str(Path(out_dir) / done_file(job.kind, i, job.shards))
        sub = job.kind.removeprefix("eval-")
        return [job.binary, "eval", sub, *job.args, "--shard", shard, "--shard-out", target]
    # --overwrite: a shard that runs again replaces what an earlier attempt of it left (its own
    # files only; other shards' files in the folder are never touched).
    return [job.binary, job.kind, *job.args, "--out", out_dir, "--shard", shard, "--overwrite"]


def installed_binary(digest: str, data: bytes) -> str:
    """The shipped binary as an executable file on this node (written once per content hash,
    through a temporary file, so concurrent tasks never run a half-written one)."""
    path = Path(tempfile.gettempdir()) / f"gazepick-{digest}"
    if not path.is_file():
        tmp = path.with_name(f".{path.name}.{os.getpid()}.partial")
        tmp.write_bytes(data)
        tmp.chmod(0o755)
        tmp.replace(path)
    return str(path)


def run_shard(job: Job, i: int, digest: str | None = None, binary: bytes | None = None) -> dict:
    """Run shard i to completion (raises on a non-zero exit); returns its index and the end of
    its stderr (the binary's summary line). With
    `digest` and `binary`, the shipped binary runs instead of `job.binary`."""
    if binary is not None and digest:
        job = dataclasses.replace(job, binary=installed_binary(digest, binary))
    # Test hook, "i:folder": each attempt of every shard is logged as a line of folder/attempts-I,
    # and the first attempt of shard i fails.
    inject = job.env.get("GAZEPICK_RAY_FAIL_FIRST") or os.environ.get("GAZEPICK_RAY_FAIL_FIRST")
    fail = False
    if inject:
        which, marker_dir = inject.split(":", 1)
        log = Path(marker_dir) / f"attempts-{i}"
        log.parent.mkdir(parents=True, exist_ok=True)
        with open(log, "a") as f:
            f.write(f"{os.getpid()}\n")
        fail = int(which) == i and len(log.read_text().splitlines()) == 1
    local = job.direct
    with tempfile.TemporaryDirectory(prefix=f"gazepick-shard-{i}-") as tmp:
        if local:
            out_dir = fsspec.core.url_to_fs(job.out)[1]
        else:
            out_dir = tmp
        if job.kind in EVALS:
            Path(out_dir, "shards").mkdir(parents=True, exist_ok=True)
        cmd = shard_command(job, i, out_dir)
        if fail:
            cmd.append("--injected-failure")  # the binary refuses it: exits 2 after parsing
        env = {**os.environ, **job.env}
        p = subprocess.run(cmd, env=env, capture_output=True, text=True)
        if p.returncode != 0:
            raise RuntimeError(f"shard {i}/{job.shards}: {' '.join(cmd)} exited {p.returncode}:\n{p.stderr[-4000:]}")
        if not local:
            # Upload the shard's files; its done-file last, so a half-uploaded shard is not done.
            fs, root = fsspec.core.url_to_fs(job.out)
            done = Path(out_dir) / done_file(job.kind, i, job.shards)
            files = [f for f in Path(out_dir).rglob("*") if f.is_file() and f != done]
            for f in [*files, done]:
                rel = f.relative_to(out_dir).as_posix()
                fs.makedirs(f"{root}/{Path(rel).parent.as_posix()}", exist_ok=True)
                fs.put_file(str(f), f"{root}/{rel}")
    return {"shard": i, "stderr_tail": p.stderr[-2000:]}


def merged_files(kind: str) -> list[str]:
    """What the merge writes beside the shards."""
    return {"generate": ["index.json"], "dataset": ["index.jsonl", "dataset.json"]}.get(kind, ["report.json"])


def merge(job: Job, overwrite: bool = False) -> str:
    """Merge the job's shards with the binary: `gazepick merge` or `gazepick eval merge`; the
    merged files are written beside the shards (a remote output is merged in a local copy of its
    indexes, then the merged files are uploaded). Returns the merged file (the first)."""
    fs, root = fsspec.core.url_to_fs(job.out)
    root = root.rstrip("/")
    binary = job.driver_binary or job.binary
    with tempfile.TemporaryDirectory(prefix="gazepick-merge-") as tmp:
        local = job.direct
        work = root if local else tmp
        n = job.shards
        if not local:
            for i in range(n):
                names = [done_file(job.kind, i, n)]
                if job.kind == "dataset":
                    names.append(f"index-{i}-of-{n}.jsonl")
                for name in names:
                    Path(tmp, name).parent.mkdir(parents=True, exist_ok=True)
                    fs.get_file(f"{root}/{name}", str(Path(tmp, name)))
        if job.kind in EVALS:
            files = [str(Path(work) / done_file(job.kind, i, n)) for i in range(n)]
            p = subprocess.run([binary, "eval", "merge", *files, "--json"], capture_output=True, text=True)
            if p.returncode != 0:
                raise RuntimeError(f"gazepick eval merge exited {p.returncode}:\n{p.stderr[-4000:]}")
            target = Path(work) / "report.json"
            if target.exists() and not overwrite:
                raise FileExistsError(f"{target}: exists; not overwritten (--overwrite replaces it)")
            tmp_target = target.with_name(f".report.json.{os.getpid()}.partial")
            tmp_target.write_text(p.stdout)
            tmp_target.replace(target)
        else:
            cmd = [binary, "merge", work, *(["--overwrite"] if overwrite else [])]
            p = subprocess.run(cmd, capture_output=True, text=True)
            if p.returncode != 0:
                raise RuntimeError(f"gazepick merge {work} exited {p.returncode}:\n{p.stderr[-4000:]}")
        outputs = merged_files(job.kind)
        if not local:
            for name in outputs:
                fs.put_file(str(Path(tmp, name)), f"{root}/{name}")
        return f"{root}/{outputs[0]}"
