"""`python -m nimbus.farm` on a local Ray cluster: tiles and frames render
as tasks that merge into exactly the whole render, also when a worker is
killed mid-job (Ray retries its task). Needs the `farm` extra (Ray); under
CI=1 a missing Ray is a failure, elsewhere the tests skip."""

import os
import subprocess
import sys

import numpy as np
import pytest

import nimbus

if os.environ.get("CI"):
    import ray  # noqa: F401  (CI installs the farm extra: a missing Ray fails)
else:
    pytest.importorskip("ray")

SCENE = """
[render]
resolution = [20, 14]
spp = 2
[camera]
position = [0, 0, 5]
look_at = [0, 0, 0]
fov = 40
[[lights]]
type = "distant"
direction = [0.3, -1, -0.2]
irradiance = 3
[[volumes]]
shader = "root_volume"
file = "smoke.$F4.f3d"
"""


@pytest.fixture
def shot(tmp_path):
    """A two-frame shot whose volume file changes per frame."""
    for frame, value in [(1, 0.5), (2, 3.0)]:
        density = np.full((6, 6, 6), value, dtype=np.float32)
        nimbus.write_f3d(tmp_path / f"smoke.{frame:04d}.f3d", {"density": (density, ((-1, -1, -1), (1, 1, 1)))})
    scene = tmp_path / "shot.toml"
    scene.write_text(SCENE)
    return scene


def farm(*args):
    p = subprocess.run([sys.executable, "-m", "nimbus.farm", "render", *map(str, args)], capture_output=True, text=True)
    assert p.returncode == 0, f"farm {args} failed ({p.returncode}):\n{p.stderr}"
    return p.stderr


def assert_same_channels(a, b):
    ca, cb = nimbus.read_exr(a), nimbus.read_exr(b)
    assert sorted(ca) == sorted(cb)
    for name in ca:
        assert np.array_equal(ca[name].view(np.uint32), cb[name].view(np.uint32)), f"{name} differs"


def whole(scene, frame, path):
    nimbus.render(str(scene), frame=frame).write(str(path))
    return path


def test_tiles_of_frames_merge_into_the_whole_render(shot, tmp_path):
    log = farm(shot, "--frames", "1-2", "--tiles", "4", "--workers", "2", "-o", tmp_path / "out.$F4.exr")
    for frame in (1, 2):
        assert f"frame {frame} tile 4/4 done" in log or f"frame {frame} tile" in log, log
        assert f"frame {frame}: merged 4 tiles" in log, log
        assert_same_channels(tmp_path / f"out.{frame:04d}.exr", whole(shot, frame, tmp_path / f"whole{frame}.exr"))
    assert not list(tmp_path.glob("*.tile*.exr")), "tiles are removed once merged"
    a, b = nimbus.read_exr(tmp_path / "out.0001.exr"), nimbus.read_exr(tmp_path / "out.0002.exr")
    assert not np.array_equal(a["G"], b["G"]), "each frame reads its own volume file"


def test_a_killed_worker_is_retried_and_changes_nothing(shot, tmp_path):
    marker = tmp_path / "killed"
    farm(shot, "--frames", "2", "--tiles", "4", "--workers", "2", "-o", tmp_path / "out.exr", "--kill-one-worker", marker)
    assert marker.exists(), "one task killed its worker"
    assert_same_channels(tmp_path / "out.exr", whole(shot, 2, tmp_path / "whole.exr"))


def test_bad_jobs_fail_clearly(shot, tmp_path):
    p = subprocess.run(
        [sys.executable, "-m", "nimbus.farm", "render", str(shot), "--frames", "3", "-o", str(tmp_path / "x.exr")],
        capture_output=True,
        text=True,
    )
    assert p.returncode != 0
    assert "smoke.0003.f3d" in p.stderr and "frame 3" in p.stderr, p.stderr
    assert not (tmp_path / "x.exr").exists()
