"""Training under torchrun: 2 gloo processes on a tiny `gazepick dataset`, stopped after 2
epochs and resumed from the checkpoint to 4, against an uninterrupted 4-epoch run: the resumed
run's losses continue where it stopped (equal to the uninterrupted run's, epoch by epoch), and it
exports the model and its card. The single-process command still trains."""

import json
import os
import sys
from pathlib import Path

import pytest

from conftest import REPO, run

TRAIN = ["--views", "1", "--P", "4", "--K", "2", "--accum", "2", "--threads", "1", "--no-export"]


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory, binary):
    pytest.importorskip("torch", reason="torch is not installed (pip install -e training/)")
    out = tmp_path_factory.mktemp("data") / "d"
    run([binary, "dataset", "--count", "14", "--out", out])
    splits = {json.loads(l)["split"] for l in (out / "index.jsonl").read_text().splitlines()}
    assert splits == {"train", "val", "test"}, splits
    return out


def torchrun(*args):
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(REPO / "training")}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
           "-m", "gazepick_train.train", *args]
    return run(cmd, env=env, cwd=REPO / "training")


def history(stem: Path):
    import torch

    ck = torch.load(stem.with_name(stem.name + ".ckpt.pt"), map_location="cpu", weights_only=False)
    assert ck["world_size"] == 2
    return ck["history"]


def test_torchrun_2_gloo_processes_resume_where_they_stopped(tmp_path, tiny_dataset):
    base = ["--data", str(tiny_dataset), *TRAIN]
    whole, parts = tmp_path / "whole", tmp_path / "parts"
    p = torchrun(*base, "--out", str(whole), "--epochs", "4", "--patience", "10")
    assert "2 processes (gloo)" in p.stdout
    h4 = history(whole)
    torchrun(*base, "--out", str(parts), "--epochs", "2", "--patience", "10")
    h2 = history(parts)
    assert [h["epoch"] for h in h2] == [1, 2]
    # The resumed run exports (rank 0 only), as a run that never stopped would.
    base_export = [x for x in base if x != "--no-export"]
    p = torchrun(*base_export, "--out", str(parts), "--epochs", "4", "--patience", "10", "--resume")
    assert "resumed from" in p.stdout and "after epoch 2" in p.stdout
    card = json.loads(parts.with_suffix(".json").read_text())
    assert [h["epoch"] for h in card["training"]["history"]] == [1, 2, 3, 4]
    assert parts.with_suffix(".onnx").stat().st_size > 1_000_000
    resumed = history(parts)
    assert [h["epoch"] for h in resumed] == [1, 2, 3, 4]
    assert resumed[:2] == h2
    for a, b in zip(resumed, h4):
        assert a["train_loss"] == pytest.approx(b["train_loss"], rel=1e-5, abs=1e-6), (a, b)
        assert a["val_loss"] == pytest.approx(b["val_loss"], rel=1e-5, abs=1e-6), (a, b)
    # A resumed run with other training arguments is refused, naming the field.
    cmd_bad = [sys.executable, "-m", "gazepick_train.train", *base, "--out", str(parts), "--resume", "--lr", "1e-3"]
    import subprocess

    bad = subprocess.run(cmd_bad, capture_output=True, text=True, cwd=REPO / "training",
                         env={**os.environ, "PYTHONPATH": str(REPO / "training")})
    assert bad.returncode != 0 and "world_size" in bad.stderr + bad.stdout


def test_single_process_still_trains(tmp_path, tiny_dataset):
    env = {**os.environ, "PYTHONPATH": str(REPO / "training")}
    out = tmp_path / "one"
    p = run([sys.executable, "-m", "gazepick_train.train", "--data", tiny_dataset, *TRAIN, "--out", out, "--epochs", "1"],
            env=env, cwd=REPO / "training")
    assert "epoch 1: train loss" in p.stdout
    assert (tmp_path / "one.ckpt.pt").is_file()
