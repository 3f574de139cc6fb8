"""The crop dataset written by `gazepick dataset` (docs/FORMATS.md): index, augmentation, feature cache."""

import json
import random
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from .preprocess import crop_tensor


@dataclass
class Item:
    file: Path
    camera: str  # robot | glasses
    variant: str  # plain | masked
    object: str
    scene: int
    instance: int
    split: str
    held_out: bool
    family: str | None = None  # look-alike family (catalog `family`), None when it has none


def load_index(root: Path) -> list[Item]:
    root = Path(root)
    index = root / "index.jsonl"
    if not index.is_file():
        raise SystemExit(f"{index}: not found (write the dataset with `gazepick dataset --out {root}`)")
    items = []
    for n, line in enumerate(index.read_text().splitlines(), 1):
        try:
            r = json.loads(line)
            items.append(
                Item(root / r["file"], r["camera"], r["variant"], r["object"], int(r["scene_index"]),
                     int(r["instance_id"]), r["split"], bool(r["held_out"]), r.get("family"))
            )
        except (KeyError, ValueError, TypeError) as e:
            raise SystemExit(f"{index}:{n}: {e!r}") from e
    if not items:
        raise SystemExit(f"{index}: no crops")
    return items


def read_rgb(path: Path) -> np.ndarray:
    try:
        with Image.open(path) as im:
            return np.asarray(im.convert("RGB"))
    except OSError as e:
        raise SystemExit(f"{path}: {e}") from e


def _blur(x: np.ndarray, sigma: float) -> np.ndarray:
    """Separable 5-tap Gaussian blur of a (3, h, w) array, edges replicated."""
    k = np.exp(-0.5 * (np.arange(-2, 3) / sigma) ** 2).astype(np.float32)
    k /= k.sum()
    p = np.pad(x, ((0, 0), (2, 2), (0, 0)), mode="edge")
    x = sum(k[i] * p[:, i:i + x.shape[1], :] for i in range(5))
    p = np.pad(x, ((0, 0), (0, 0), (2, 2)), mode="edge")
    return sum(k[i] * p[:, :, i:i + x.shape[2]] for i in range(5))


def augment(rgb: np.ndarray, side: int, rng: random.Random, masked: bool, zoom: float = 1.0) -> torch.Tensor:
    """Crop jitter, colour jitter (brightness, contrast, saturation) and blur; numpy only (tiny torch
    ops are slow on two threads). Masked crops keep their black background. Returns (3, side, side).

    `zoom < 1` (glasses crops): a square sub-crop of side `uniform(zoom, 1)` times the crop's, so the
    gazed object is seen at the scales other crop sides and wearer distances give; otherwise each
    side is cut independently to 85-100 %."""
    h, w = rgb.shape[:2]
    if zoom < 1.0:
        sh = sw = rng.uniform(zoom, 1.0)
    else:
        sh, sw = rng.uniform(0.85, 1.0), rng.uniform(0.85, 1.0)
    ch, cw = max(1, round(h * sh)), max(1, round(w * sw))
    y0, x0 = rng.randint(0, h - ch), rng.randint(0, w - cw)
    x = crop_tensor(rgb[y0:y0 + ch, x0:x0 + cw], side)
    black = x.max(axis=0, keepdims=True) <= 1e-6 if masked else None
    x = x * np.float32(rng.uniform(0.7, 1.3))
    gray = (0.299 * x[0] + 0.587 * x[1] + 0.114 * x[2])[None]
    c = np.float32(rng.uniform(0.75, 1.25))
    x = c * x + (1 - c) * gray.mean()
    gray = (0.299 * x[0] + 0.587 * x[1] + 0.114 * x[2])[None]
    x = gray + np.float32(rng.uniform(0.7, 1.3)) * (x - gray)
    if rng.random() < 0.4:
        x = _blur(x, rng.uniform(0.3, 1.5))
    if black is not None:
        x = np.where(black, np.float32(0.0), x)
    return torch.from_numpy(np.clip(x, 0.0, 1.0).astype(np.float32))


def plain_input(rgb: np.ndarray, side: int) -> torch.Tensor:
    return torch.from_numpy(crop_tensor(rgb, side))


def cache_features(items, branch, side, views, seed, batch=64, progress=None, glasses_zoom=1.0):
    """Stem features of every item: (len(items), views, C, h, w) float16. View 0 is unaugmented;
    glasses crops' other views are zoomed by `augment(..., zoom=glasses_zoom)`."""
    rng = random.Random(seed)
    out = None
    buf, where = [], []

    def flush():
        nonlocal out
        with torch.inference_mode():
            x = torch.stack(buf).contiguous(memory_format=torch.channels_last)
            f = branch.features(x).contiguous().to(torch.float16)
        if out is None:
            out = torch.empty((len(items), views) + tuple(f.shape[1:]), dtype=torch.float16)
        for (i, v), fi in zip(where, f):
            out[i, v] = fi
        buf.clear()
        where.clear()

    for i, it in enumerate(items):
        rgb = read_rgb(it.file)
        for v in range(views):
            buf.append(plain_input(rgb, side) if v == 0 else augment(
                rgb, side, rng, it.variant == "masked", glasses_zoom if it.camera == "glasses" else 1.0))
            where.append((i, v))
            if len(buf) == batch:
                flush()
        if progress and i % 500 == 0:
            progress(i, len(items))
    if buf:
        flush()
    return out
