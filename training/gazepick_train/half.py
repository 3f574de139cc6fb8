"""Store an exported model's weights as float16 (half the bytes; the graph still computes in f32).

Every float32 initializer of 16 or more values becomes a float16 initializer followed by a `Cast`
to float32 under the old name, so the graph's inputs, outputs and arithmetic are unchanged and
any runtime (tract, onnxruntime) folds the casts once at load. The golden folder is brought along:
its `output.f32` becomes onnxruntime's output of the *new* file on the golden inputs (the weights
the runtimes see), the previous outputs are kept as `output_f32_weights.f32`, and `golden.json`
records both differences.

    python -m gazepick_train.half ../models/siamese-mobilenetv2.onnx --out ../models/siamese-mobilenetv2.onnx

`--out` may equal the input: the file is written beside it under a unique name and renamed.
"""

import argparse
import json
import os
import tempfile
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
from onnx import TensorProto, helper, numpy_helper

MIN_VALUES = 16


def halve(model: onnx.ModelProto) -> tuple[onnx.ModelProto, int]:
    """The model with its large f32 initializers stored as f16 behind casts; how many were halved."""
    graph = model.graph
    kept, casts, halved = [], [], 0
    for init in graph.initializer:
        values = numpy_helper.to_array(init)
        if values.dtype != np.float32 or values.size < MIN_VALUES:
            kept.append(init)
            continue
        if not np.all(np.isfinite(values)) or np.abs(values).max() > 65504.0:
            raise SystemExit(f"{init.name}: values outside float16's range")
        half_name = init.name + "__f16"
        kept.append(numpy_helper.from_array(values.astype(np.float16), half_name))
        casts.append(helper.make_node("Cast", [half_name], [init.name], to=TensorProto.FLOAT,
                                      name=init.name + "__cast"))
        halved += 1
    del graph.initializer[:]
    graph.initializer.extend(kept)
    nodes = casts + list(graph.node)
    del graph.node[:]
    graph.node.extend(nodes)
    onnx.checker.check_model(model)
    return model, halved


def run_onnxruntime(path: Path, x: np.ndarray) -> np.ndarray:
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    name = session.get_inputs()[0].name
    return session.run(None, {name: x})[0]


def write_atomically(path: Path, data: bytes):
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def halve_file(src: Path, out: Path) -> dict:
    """Write `src`'s model with float16 weights to `out` and its golden folder beside it; returns
    the golden record."""
    model = onnx.load(str(src))
    if any(i.data_type == TensorProto.FLOAT16 for i in model.graph.initializer):
        raise SystemExit(f"{src}: already has float16 initializers")
    src_golden = Path(str(src.with_suffix("")) + "-golden")
    meta = json.loads((src_golden / "golden.json").read_text())
    n, side = len(meta["crops"]), meta["input_px"]
    x = np.fromfile(src_golden / "input.f32", dtype="<f4").reshape(n, 3, side, side)
    before = np.fromfile(src_golden / "output.f32", dtype="<f4").reshape(n, -1)

    model, halved = halve(model)
    src_bytes = src.stat().st_size
    write_atomically(out, model.SerializeToString())
    after = run_onnxruntime(out, x).astype("<f4")
    out_golden = Path(str(out.with_suffix("")) + "-golden")
    if out_golden != src_golden:
        out_golden.mkdir(exist_ok=False)
        for name in meta["crops"] + ["input.f32"]:
            (out_golden / name).write_bytes((src_golden / name).read_bytes())
    (out_golden / "output_f32_weights.f32").write_bytes(before.astype("<f4").tobytes())
    (out_golden / "output.f32").write_bytes(after.tobytes())

    meta.update({
        "weights": "float16",
        "output": f"onnxruntime {ort.__version__} on the float16-weight file",
        "output_f32_weights": "the float32-weight model's outputs (PyTorch at export)",
        "max_abs_diff_to_f32_weights": float(np.abs(after - before).max()),
        "max_sq_dist_to_f32_weights": float(((after - before) ** 2).sum(axis=1).max()),
        "onnx_ops": sorted({node.op_type for node in model.graph.node}),
    })
    (out_golden / "golden.json").write_text(json.dumps(meta, indent=2) + "\n")
    print(f"{out}: {halved} initializers halved, {src_bytes} -> {out.stat().st_size} bytes; "
          f"golden outputs moved by at most {meta['max_abs_diff_to_f32_weights']:.2e} "
          f"(squared distance {meta['max_sq_dist_to_f32_weights']:.2e})")
    return meta


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("model", type=Path, help="STEM.onnx with STEM-golden/ beside it")
    p.add_argument("--out", type=Path, required=True, help="the halved STEM.onnx (may be the input)")
    a = p.parse_args()
    halve_file(a.model, a.out)


if __name__ == "__main__":
    main()
