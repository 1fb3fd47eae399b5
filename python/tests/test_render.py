"""nimbus.render against `nimbus render`: the same film bit for bit, the
summary's figures, progress, Ctrl-C, scene dicts and overrides."""

import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import nimbus

RGBA = ["R", "G", "B", "A"]


def bits(a):
    return np.ascontiguousarray(a, dtype=np.float32).view(np.uint32)


def cli_exr(run_cli, tmp_path, scene, *args):
    out = tmp_path / "cli.exr"
    run_cli("render", scene, "-q", "-o", out, *args)
    return nimbus.read_exr(out)


def test_beauty_equals_cli_exr_bit_for_bit(root, run_cli, tmp_path):
    scene = root / "examples" / "fog_box.toml"
    ch = cli_exr(run_cli, tmp_path, scene, "--spp", 3, "--res", "40x24", "--seed", 7)
    img = nimbus.render(scene, spp=3, resolution=(40, 24), seed=7)
    assert img.beauty.shape == (24, 40, 4) and img.beauty.dtype == np.float32
    for c, name in enumerate(RGBA):
        assert np.array_equal(bits(img.beauty[..., c]), bits(ch[name])), name
    # Every AOV too, and the image is not trivially empty.
    for name, a in img.aovs.items():
        if a.ndim == 3:
            for c, s in enumerate("RGB"):
                assert np.array_equal(bits(a[..., c]), bits(ch[f"{name}.{s}"])), name
        else:
            assert np.array_equal(bits(a), bits(ch[name])), name
    assert img.beauty[..., :3].mean() > 0.01
    # write() writes the same EXR the CLI wrote, byte for byte.
    assert img.write(tmp_path / "py.exr") == [str(tmp_path / "py.exr")]
    assert (tmp_path / "py.exr").read_bytes() == (tmp_path / "cli.exr").read_bytes()


def test_shaded_scene_with_group_and_fields_equals_cli(root, run_cli, tmp_path):
    scene = root / "examples" / "fire.toml"
    ch = cli_exr(run_cli, tmp_path, scene, "--spp", 2, "--res", "24x32", "--set", "render.max_volume_bounces=2")
    img = nimbus.render(scene, spp=2, resolution=(24, 32), set={"render.max_volume_bounces": 2})
    for c, name in enumerate(RGBA):
        assert np.array_equal(bits(img.beauty[..., c]), bits(ch[name])), name
    assert img.aovs["emission"].mean() > 0.0


def test_summary_figures(root):
    img = nimbus.render(root / "examples" / "fog_box.toml", spp=4, resolution=(32, 16), threads=1)
    s = img.summary
    assert s["samples"] == 32 * 16 * 4
    assert s["spp_min"] == s["spp_max"] == 4
    assert s["pixels"] == 32 * 16
    assert s["tiles_done"] == s["tiles_total"] == 2 * 1
    assert s["threads"] == 1
    assert s["stop"] == "done" and s["interrupted"] is False
    assert s["camera_rays"] == 32 * 16 * 4
    assert s["nan_samples"] == 0
    assert 0.0 < s["rel_rmse"] < 1.0
    assert set(s["times"]) == {"load+build", "render"}
    assert s["text"].startswith("summary:\n") and "samples      2048" in s["text"]
    assert img.aovs["sample_count"].min() == 4


def test_progress_reports_fractions_up_to_one(root):
    seen = []
    nimbus.render(root / "examples" / "fog_box.toml", spp=8, resolution=(64, 48), progress=seen.append)
    assert seen[-1] == 1.0
    assert all(0.0 <= f <= 1.0 for f in seen)
    assert seen == sorted(seen)


def test_scene_dict_equals_scene_file(root, tmp_path):
    tomllib = pytest.importorskip("tomllib")
    path = root / "examples" / "fog_box.toml"
    doc = tomllib.loads(path.read_text())
    a = nimbus.render(path, spp=2, resolution=(20, 12))
    b = nimbus.render(doc, spp=2, resolution=(20, 12))
    assert np.array_equal(bits(a.beauty), bits(b.beauty))
    # `set` is `--set`: the same as spp=.
    c = nimbus.render(doc, resolution=(20, 12), set={"render.spp": 2})
    assert np.array_equal(bits(a.beauty), bits(c.beauty))
    # Paths in a dict resolve in the working directory; write() with no
    # path writes the scene's outputs there.
    doc["output"] = {"exr": str(tmp_path / "d.exr"), "png": str(tmp_path / "d.png")}
    d = nimbus.render(doc, spp=1, resolution=(8, 8))
    assert d.write() == [str(tmp_path / "d.exr"), str(tmp_path / "d.png")]
    assert (tmp_path / "d.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_ctrl_c_raises_keyboard_interrupt(root):
    # A render of many seconds; the child reports when it has started, the
    # parent sends SIGINT, the child must raise KeyboardInterrupt.
    script = textwrap.dedent(
        f"""
        import sys, nimbus
        started = []
        def progress(f):
            if not started:
                started.append(f)
                print("started", flush=True)
        try:
            nimbus.render({str(root / "examples" / "fog_box.toml")!r}, spp=4096, resolution=(320, 200),
                          progress=progress)
            print("finished")
        except KeyboardInterrupt:
            print("KeyboardInterrupt")
        """
    )
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "started"
    os.kill(p.pid, signal.SIGINT)
    out, _ = p.communicate(timeout=120)
    assert out.strip() == "KeyboardInterrupt"
    assert p.returncode == 0


def test_exception_in_progress_stops_the_render(root):
    class Stop(Exception):
        pass

    def progress(f):
        raise Stop("from progress")

    with pytest.raises(Stop):
        nimbus.render(root / "examples" / "fog_box.toml", spp=4096, resolution=(320, 200), progress=progress)
