"""ONNX export (legacy TorchScript exporter, opset 17, dynamic batch) and the golden files.

The golden folder holds a few real crops (PNG), their network inputs as computed by the numpy
preprocessing (`input.f32`, little-endian float32, N x 3 x S x S) and PyTorch's outputs
(`output.f32`, N x D); `core/tests/onnx_golden.rs` checks tract and the Rust preprocessing
against them to 1e-4.

The file is then stored with float16 weights (`half.halve_file`: half the bytes for the page;
the graph still computes in float32) and the golden outputs become onnxruntime's on that file;
PyTorch's are kept as `output_f32_weights.f32`. `--f32-weights` in train.py skips this.
"""

import json
import shutil
from pathlib import Path

import numpy as np
import onnx
import torch

from . import data as D
from . import model as M


def check_pyramid(branch, side):
    """The slice + reduce-max pyramid equals adaptive max pooling on random features."""
    head = branch.head
    with torch.no_grad():
        f = head.reduce(head.top(branch.features(torch.rand(3, 3, side, side))))
        a, b = head.pyramid(f), M.pyramid_adaptive(f)
    err = float((a - b).abs().max())
    if err > 0:
        raise SystemExit(f"pyramid: slices + reduce-max differ from adaptive pooling by {err}")
    for size in (4, 5, 7, 8, 13):
        x = torch.randn(2, 6, size, size)
        if not torch.equal(M.Pyramid(size)(x), M.pyramid_adaptive(x)):
            raise SystemExit(f"pyramid: bins differ from adaptive pooling at size {size}")


def export(branch, side, out: Path, golden_items, half_weights: bool = True):
    branch = branch.eval()
    check_pyramid(branch, side)
    out.parent.mkdir(parents=True, exist_ok=True)
    path = out.with_suffix(".onnx")
    torch.onnx.export(
        branch,
        torch.rand(2, 3, side, side),
        str(path),
        opset_version=17,
        input_names=["crops"],
        output_names=["embedding"],
        dynamic_axes={"crops": {0: "N"}, "embedding": {0: "N"}},
        do_constant_folding=True,
    )
    onnx.checker.check_model(onnx.load(str(path)))
    ops = sorted({n.op_type for n in onnx.load(str(path)).graph.node})
    gdir = Path(str(out) + "-golden")
    if gdir.exists():
        shutil.rmtree(gdir)
    gdir.mkdir()
    names, inputs = [], []
    for k, it in enumerate(golden_items):
        name = f"{k}_{it.camera}_{it.variant}.png"
        shutil.copy(it.file, gdir / name)
        names.append(name)
        inputs.append(D.plain_input(D.read_rgb(it.file), side))
    x = torch.stack(inputs)
    with torch.no_grad():
        y = branch(x)
    x.numpy().astype("<f4").tofile(gdir / "input.f32")
    y.numpy().astype("<f4").tofile(gdir / "output.f32")
    (gdir / "golden.json").write_text(json.dumps(
        {"crops": names, "input_px": side, "dim": int(y.shape[1]), "onnx_ops": ops}, indent=2) + "\n")
    if half_weights:
        from .half import halve_file

        ops = halve_file(path, path)["onnx_ops"]
    return ops
