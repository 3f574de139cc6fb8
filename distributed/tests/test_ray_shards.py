"""Sharded runs on a local Ray cluster against one process on the same seeds: `generate` in 3
shards with an injected failure (retried), `dataset` in 2 (byte-identical index and crops), and
`eval identify` in 2 (equal JSON up to the timings); a second run resumes (runs nothing)."""

import hashlib
import json
from pathlib import Path

import pytest

from conftest import run
from gazepick_ray import run as R
from gazepick_ray import shards as sh

TIMINGS = {"seconds", "trigger_latency_ms", "localize_ms_median", "compute_ms", "time_s"}


def files(root: Path, pattern: str) -> dict[str, str]:
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(root.glob(pattern))}


def without_timings(v):
    if isinstance(v, dict):
        return {k: without_timings(x) for k, x in v.items() if k not in TIMINGS}
    if isinstance(v, list):
        return [without_timings(x) for x in v]
    return v


def test_generate_in_3_shards_with_one_failure_equals_one_process(tmp_path, binary, ray_local):
    args = ("--count", "6")
    single = tmp_path / "single"
    run([binary, "generate", *args, "--out", single])
    out, marks = tmp_path / "sharded", tmp_path / "attempts"
    job = sh.Job("generate", 3, str(out), binary, args, env={"GAZEPICK_RAY_FAIL_FIRST": f"1:{marks}"})
    r = R.run(job, log=print)
    assert r["ran"] == [0, 1, 2] and r["skipped"] == 0
    # Shard 1's first attempt exited non-zero and was retried; the others ran once.
    attempts = {i: len((marks / f"attempts-{i}").read_text().splitlines()) for i in range(3)}
    assert attempts == {0: 1, 1: 2, 2: 1}, attempts
    merged, one = json.loads((out / "index.json").read_text()), json.loads((single / "index.json").read_text())
    assert [s["index"] for s in merged["scenes"]] == list(range(6))
    assert without_timings(merged) == without_timings(one)
    assert files(out, "scene_*") == files(single, "scene_*")  # logs and previews, byte for byte
    # A second run finds every shard complete: nothing runs again, the merge is redone.
    again = R.run(job, overwrite=True, log=print)
    assert again["ran"] == [] and again["skipped"] == 3
    assert attempts == {i: len((marks / f"attempts-{i}").read_text().splitlines()) for i in range(3)}
    # Without --overwrite a merged run is not merged again.
    with pytest.raises(FileExistsError):
        R.run(job, log=print)


def test_dataset_in_2_shards_is_byte_identical(tmp_path, binary, ray_local):
    args = ("--count", "4")
    single = tmp_path / "single"
    run([binary, "dataset", *args, "--out", single])
    out = tmp_path / "sharded"
    # The binary travels to the workers through the object store, as to a cluster without it,
    # and the shards are staged and uploaded through fsspec, as to a remote URL.
    R.run(sh.Job("dataset", 2, f"file://{out}", binary, args, stage=True), log=print, ship_binary=True)
    assert not list(out.glob("**/.*partial")), "no temporary file left"
    assert (out / "index.jsonl").read_bytes() == (single / "index.jsonl").read_bytes()
    assert files(out, "crops/**/*.png") == files(single, "crops/**/*.png")
    assert len(files(single, "crops/**/*.png")) > 0
    merged, one = json.loads((out / "dataset.json").read_text()), json.loads((single / "dataset.json").read_text())
    assert without_timings(merged) == without_timings(one)


def test_eval_identify_in_2_shards_pools_the_trials(tmp_path, binary, ray_local):
    args = ("--count", "3", "--unseen-count", "2", "--json")
    one = json.loads(run([binary, "eval", "identify", *args]).stdout)
    out = tmp_path / "eval"
    R.run(sh.Job("eval-identify", 2, str(out), binary, args), log=print)
    merged = json.loads((out / "report.json").read_text())
    assert merged["trials"] == one["trials"] > 0
    assert without_timings(merged) == without_timings(one)


def test_eval_shape_in_2_shards_pools_the_objects(tmp_path, binary, ray_local):
    args = ("--count", "5", "--json")
    one = json.loads(run([binary, "eval", "shape", *args]).stdout)
    out = tmp_path / "shape"
    R.run(sh.Job("eval-shape", 2, str(out), binary, args), log=print)
    merged = json.loads((out / "report.json").read_text())
    assert merged["scenes"] == 5 and merged["objects"] == one["objects"] > 0
    assert merged == one  # the shape report's JSON has no timings
