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


def test_light_groups_sum_to_the_beauty_and_equal_the_cli(run_cli, tmp_path):
    scene = tmp_path / "groups.toml"
    scene.write_text(
        textwrap.dedent(
            """
            [render]
            resolution = [16, 12]
            spp = 2
            [camera]
            position = [0, 1, 4]
            look_at = [0, 0.5, 0]
            [[lights]]
            type = "point"
            position = [1, 2, 1]
            intensity = 5
            group = "key"
            [[lights]]
            type = "sky"
            radiance = 0.3
            [[volumes]]
            shape = "sphere"
            center = [0, 0.5, 0]
            radius = 0.5
            sigma_s = 1
            emission = 2
            light_group = "fire"
            """
        )
    )
    ch = cli_exr(run_cli, tmp_path, scene)
    img = nimbus.render(scene)
    assert list(img.light_groups) == ["default", "key", "fire"]
    assert not any(k.startswith("light_") for k in img.aovs)
    total = sum(g.astype(np.float64) for g in img.light_groups.values())
    rgb = img.beauty[..., :3].astype(np.float64)
    assert np.all(np.abs(total - rgb) <= 16 * np.finfo(np.float32).eps * np.abs(rgb) + 1e-30)
    for name, a in img.light_groups.items():
        assert a.shape == (12, 16, 3) and a.dtype == np.float32
        assert a.mean() > 0.0, name
        for c, s in enumerate("RGB"):
            assert np.array_equal(bits(a[..., c]), bits(ch[f"light_{name}.{s}"])), name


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


def png_size(data):
    """(width, height) of a PNG, from its IHDR, after checking it decodes:
    the zlib stream of its IDAT chunks holds height rows of 1 + 3 * width
    bytes (8-bit RGB)."""
    import struct
    import zlib

    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, ihdr = 8, b"", None
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + n]
        if kind == b"IHDR":
            ihdr = struct.unpack(">IIBB", body[:10])
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    w, h, depth, color = ihdr
    assert (depth, color) == (8, 2), "8-bit RGB"
    assert len(zlib.decompress(idat)) == h * (1 + 3 * w)
    return w, h


@pytest.mark.parametrize("crop", [None, (8, 4, 30, 20)])
def test_repr_png_is_the_cli_png(root, run_cli, tmp_path, crop):
    scene = root / "examples" / "fog_box.toml"
    args = ["--spp", 2, "--res", "40x24", "--seed", 3]
    if crop:
        args += ["--crop", ",".join(map(str, crop))]
    run_cli("render", scene, "-q", "-o", tmp_path / "cli.png", *args)
    img = nimbus.render(scene, spp=2, resolution=(40, 24), seed=3, crop=crop)
    png = img._repr_png_()
    assert isinstance(png, bytes)
    assert png == (tmp_path / "cli.png").read_bytes()
    assert png_size(png) == (img.width, img.height) == (img.beauty.shape[1], img.beauty.shape[0])


def test_every_render_flag_means_what_the_cli_flag_means(root, run_cli, tmp_path):
    # Adaptive sampling, a preset, --set as KEY=VALUE strings and the
    # field level: each keyword argument is its flag.
    scene = root / "examples" / "cloud64.toml"
    flags = ["--res", "24x16", "--seed", 5, "--quality", "draft", "--target-error", 0.2, "--min-spp", 2,
             "--max-spp", 8, "--field-level", 1, "--set", "render.max_volume_bounces=2"]
    ch = cli_exr(run_cli, tmp_path, scene, *flags)
    img = nimbus.render(scene, resolution=(24, 16), seed=5, quality="draft", target_error=0.2, min_spp=2,
                        max_spp=8, field_level=1, set=["render.max_volume_bounces=2"])
    for c, name in enumerate(RGBA):
        assert np.array_equal(bits(img.beauty[..., c]), bits(ch[name])), name
    assert np.array_equal(bits(img.aovs["sample_count"]), bits(ch["sample_count"]))
    assert img.aovs["sample_count"].min() >= 2 and img.aovs["sample_count"].max() <= 8


def test_preview_and_output_as_the_cli(root, run_cli, tmp_path):
    scene = root / "examples" / "fog_box.toml"
    # The same `set` for both (the scene's keys name the render).
    png = tmp_path / "quick.png"
    run_cli("render", scene, "-q", "--preview", "--spp", 1, "-o", tmp_path / "cli.$F4.exr", "--frame", 7,
            "--set", f"output.png={png}")
    cli_png = (tmp_path / "quick.preview.png").read_bytes()
    img = nimbus.render(scene, preview=True, spp=1, output=tmp_path / "py.$F4.exr", frame=7,
                        set={"output.png": str(png)})
    assert max(img.width, img.height) == 160
    # The explicit EXR keeps its name; the scene's PNG is renamed.
    assert img.write() == [str(tmp_path / "py.0007.exr"), str(tmp_path / "quick.preview.png")]
    assert (tmp_path / "py.0007.exr").read_bytes() == (tmp_path / "cli.0007.exr").read_bytes()
    assert (tmp_path / "quick.preview.png").read_bytes() == cli_png
    info = nimbus.scene_info(scene, preview=True, output=tmp_path / "x.png")
    assert info["png"] == str(tmp_path / "x.png") and (info["width"], info["height"]) == (img.width, img.height)


def test_usd_stage_renders_as_its_scene_file(root, run_cli, tmp_path):
    """A USD stage is a scene path like any other (docs/usd.md):
    examples/cloud64.usda gives cloud64.toml's pixels, in Python and on the
    command line alike."""
    stage = root / "examples" / "cloud64.usda"
    img = nimbus.render(stage, spp=2, resolution=(24, 24), seed=3)
    toml = nimbus.render(root / "examples" / "cloud64.toml", spp=2, resolution=(24, 24), seed=3)
    assert img.beauty[..., :3].mean() > 0.01
    assert np.array_equal(bits(img.beauty), bits(toml.beauty))
    ch = cli_exr(run_cli, tmp_path, stage, "--spp", 2, "--res", "24x24", "--seed", 3)
    for c, name in enumerate(RGBA):
        assert np.array_equal(bits(img.beauty[..., c]), bits(ch[name])), name


def test_denoise_is_the_clis(root, run_cli, tmp_path):
    """Image.denoise() is the beauty `nimbus render --denoise` writes, bit
    for bit, and render(denoise=True).write() keeps the noisy beauty as the
    `noisy` layer."""
    scene = root / "examples" / "cloud64_ms.toml"
    png = f"output.png={tmp_path / 'cli.png'}"
    ch = cli_exr(run_cli, tmp_path, scene, "--spp", 4, "--res", "24x24", "--denoise", "--set", png)
    img = nimbus.render(scene, spp=4, resolution=(24, 24), denoise=True, set=[png])
    d = img.denoise()
    assert d.shape == (24, 24, 3) and d.dtype == np.float32
    for c, name in enumerate("RGB"):
        assert np.array_equal(bits(d[..., c]), bits(ch[name])), name
        assert np.array_equal(bits(img.beauty[..., c]), bits(ch[f"noisy.{name}"])), name
    out = tmp_path / "py.exr"
    img.write(out)
    assert np.array_equal(bits(nimbus.read_exr(out)["R"]), bits(ch["R"]))
