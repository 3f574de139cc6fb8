"""Shared fixtures: the release binary (built by `cargo build --release` before these run) and a
local Ray cluster of this machine's cores."""

import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def binary() -> str:
    path = Path(os.environ.get("GAZEPICK_BIN", REPO / "target" / "release" / "gazepick"))
    if not path.is_file():
        pytest.fail(f"{path}: not built (cargo build --release first, or set GAZEPICK_BIN)")
    return str(path)


@pytest.fixture(scope="session")
def ray_local():
    try:
        import ray
    except ImportError as e:  # the only reason to skip: Ray could not be installed
        pytest.skip(f"ray is not installed ({e}); pip install -r distributed/requirements.txt")
    from gazepick_ray.run import runtime_env

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, runtime_env=runtime_env())
    yield ray
    ray.shutdown()


def run(cmd, **kw):
    p = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    assert p.returncode == 0, f"{' '.join(map(str, cmd))} exited {p.returncode}:\n{p.stderr[-3000:]}"
    return p
