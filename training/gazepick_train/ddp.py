"""Training on several processes (`torchrun --nproc_per_node N`): the process group, the P x K
batch sampler that gives every rank its own batch, and the checkpoint a run resumes from.

One process (plain `python -m gazepick_train.train`) is the case N = 1: the same sampler draws
the same batches as before, no process group is made and nothing is synchronised.
"""

from __future__ import annotations

import contextlib
import os
import random
from dataclasses import dataclass
from pathlib import Path

import torch
import torch.distributed as dist


@dataclass(frozen=True)
class World:
    rank: int
    size: int
    device: torch.device

    @property
    def main(self) -> bool:
        return self.rank == 0

    def barrier(self):
        if self.size > 1:
            dist.barrier()

    def agree(self, flag: bool) -> bool:
        """Rank 0's `flag` on every rank (decisions that depend on a clock must not diverge)."""
        if self.size == 1:
            return flag
        t = torch.tensor([int(flag)], dtype=torch.int64)
        dist.broadcast(t, 0)
        return bool(t.item())


def init(device: str) -> World:
    """The process group from torchrun's environment (gloo on the CPU, nccl on CUDA), or one
    process when there is none."""
    size = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    if size == 1:
        return World(0, 1, torch.device(device))
    local = int(os.environ.get("LOCAL_RANK", "0"))
    if device.startswith("cuda"):
        torch.cuda.set_device(local)
        dist.init_process_group("nccl")
        return World(rank, size, torch.device("cuda", local))
    dist.init_process_group("gloo")
    return World(rank, size, torch.device(device))


class PKBatches:
    """P objects x K crops per camera per batch, `world.size` batches per step from one seeded
    stream (every rank draws them all and keeps its own), so the ranks together see what one
    process would see in `size` steps and a checkpoint's stream state resumes every rank."""

    def __init__(self, seed: int, world: World):
        self.rng = random.Random(seed)
        self.world = world

    def next(self, draw):
        """`draw(rng)` for each rank in turn; returns this rank's batch."""
        batches = [draw(self.rng) for _ in range(self.world.size)]
        return batches[self.world.rank]

    def state(self):
        return self.rng.getstate()

    def restore(self, state):
        self.rng.setstate(state)


def pair_module(head: torch.nn.Module):
    """`head` applied to the two cameras' features in one forward, so DistributedDataParallel sees
    one forward per backward (the branch is shared: its gradients sum over both calls)."""

    class Both(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.head = head

        def forward(self, fg, fr):
            return self.head(fg), self.head(fr)

    return Both()


def wrap(both: torch.nn.Module, world: World):
    if world.size == 1:
        return both
    ids = [world.device.index] if world.device.type == "cuda" else None
    return torch.nn.parallel.DistributedDataParallel(both, device_ids=ids)


def no_sync(model, last: bool):
    """Gradient accumulation: no all-reduce until the last micro-batch of a step."""
    if last or not hasattr(model, "no_sync"):
        return contextlib.nullcontext()
    return model.no_sync()


def checkpoint_path(out: Path) -> Path:
    return out.with_name(out.name + ".ckpt.pt")


def save_checkpoint(out: Path, world: World, state: dict):
    """Rank 0 writes the checkpoint (through a temporary file: a killed run leaves the previous
    one); every rank's torch RNG state goes in so the dropout masks continue too."""
    rngs = [None] * world.size
    mine = torch.get_rng_state()
    if world.size > 1:
        dist.all_gather_object(rngs, mine)
    else:
        rngs = [mine]
    if world.main:
        path = checkpoint_path(out)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.partial")
        torch.save({**state, "torch_rng": rngs, "world_size": world.size}, tmp)
        tmp.replace(path)
    world.barrier()


def load_checkpoint(out: Path, world: World, args: dict, keep: tuple[str, ...]) -> dict:
    """The checkpoint of `out`, checked against this run: the same world size and the same
    arguments except those in `keep` (the ones a resumed run may change)."""
    path = checkpoint_path(out)
    if not path.is_file():
        raise SystemExit(f"--resume: {path} not found (a run with --out {out} writes it after each epoch)")
    ck = torch.load(path, map_location="cpu", weights_only=False)
    if ck.get("world_size") != world.size:
        raise SystemExit(f"--resume: {path}: field world_size: {ck.get('world_size')}, this run has {world.size} processes")
    for k, v in ck["args"].items():
        if k not in keep and args.get(k) != v:
            raise SystemExit(f"--resume: {path}: field args.{k}: {v!r}, this run has {args.get(k)!r}")
    torch.set_rng_state(ck["torch_rng"][world.rank])
    return ck
