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


def farm_process(*args):
    return subprocess.run([sys.executable, "-m", "nimbus.farm", "render", *map(str, args)], capture_output=True, text=True)


def farm(*args):
    p = farm_process(*args)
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


# `nimbus render` flags the farm passes to every frame's render.
FLAGS = ["--res", "24x16", "--spp", 3, "--seed", 9, "--quality", "draft", "--set", "render.max_volume_bounces=2"]


def test_render_flags_pass_through_to_every_frame(shot, tmp_path, run_cli):
    farm(shot, "--frames", "1-2", "--tiles", "3", "--workers", "2", "-o", tmp_path / "out.$F4.exr", *FLAGS)
    for frame in (1, 2):
        run_cli("render", shot, "-q", "--frame", frame, "-o", tmp_path / f"cli{frame}.exr", *FLAGS)
        assert_same_channels(tmp_path / f"out.{frame:04d}.exr", tmp_path / f"cli{frame}.exr")
    assert nimbus.read_exr(tmp_path / "out.0001.exr")["R"].shape == (16, 24)


def test_crop_of_one_frame_and_quiet(shot, tmp_path, run_cli):
    flags = ["--frame", 2, "--crop", "4,2,20,12", "--threads", 2, "--spp", 3, "--set", "render.seed=4"]
    log = farm(shot, "--workers", "2", "-q", "-o", tmp_path / "crop.exr", *flags)
    assert "tile" not in log and "merged" not in log, log
    run_cli("render", shot, "-q", "-o", tmp_path / "cli.exr", *flags)
    assert (tmp_path / "crop.exr").read_bytes() == (tmp_path / "cli.exr").read_bytes()


@pytest.mark.parametrize(
    "bad",
    [
        ["--res", "abc"],
        ["--res", "0x10"],
        ["--spp", "0"],
        ["--quality", "best"],
        ["--target-error", "abc"],
        ["--time-limit", "0"],
        ["--crop", "1,2"],
        ["--field-level", "99"],
        ["--min-spp", "70000"],
        ["--threads", "-1"],
        ["--frame", "1", "--frames", "1-2"],
        ["--bogus"],
    ],
    ids=lambda bad: " ".join(bad),
)
def test_bad_flags_fail_as_nimbus_render_fails(shot, run_cli, bad):
    p = farm_process(shot, *bad)
    cli = run_cli("render", shot, *bad, check=False)
    assert p.returncode == cli.returncode == 2, (p.stderr, cli.stderr)
    # The same error line (the usage lines name each program).
    assert p.stderr.splitlines()[0] == cli.stderr.splitlines()[0], (p.stderr, cli.stderr)


def test_farm_only_refusals(shot, tmp_path):
    p = farm_process(shot, "--tiles", "2", "--crop", "0,0,10,10", "-o", tmp_path / "x.exr")
    assert p.returncode == 1 and "--crop and --tiles do not combine" in p.stderr, p.stderr
    p = farm_process(shot, "-o", tmp_path / "x.png")
    assert p.returncode == 1 and "the farm writes EXR frames" in p.stderr, p.stderr
    p = farm_process(shot, "--frames", "1-2", "-o", tmp_path / "same.exr")
    assert p.returncode == 1 and "was written by an earlier frame" in p.stderr, p.stderr
    p = farm_process(shot, "--frames", "2-1", "-o", tmp_path / "x.$F.exr")
    assert p.returncode == 1 and "error: --frames: the frame range `2-1` ends before it starts" in p.stderr
    h = farm_process("--help")
    assert h.returncode == 0 and "--target-error" in h.stdout and "--workers" in h.stdout, h.stdout
