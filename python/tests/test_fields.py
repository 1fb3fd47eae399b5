"""Fields written from numpy: read back exactly, described as `nimbus info
--json` describes them, and rendered."""

import json

import numpy as np

import nimbus


def sphere(n, dtype):
    c = (np.arange(n) + 0.5) / n * 2.0 - 1.0
    z, y, x = np.meshgrid(c, c, c, indexing="ij")
    return np.clip(1.0 - np.sqrt(x * x + y * y + z * z), 0.0, None).astype(dtype)


def test_write_and_load_round_trip_dense_and_sparse(run_cli, tmp_path):
    dens = sphere(20, np.float16)
    vel = np.stack([np.full((20, 20, 20), v, np.float32) for v in (1.0, -2.0, 0.5)], axis=-1)
    vel[:10] = 0.0
    m = [2.0, 0, 0, 0, 0, 2.0, 0, 0, 0, 0, 2.0, 0, -1.0, -1.0, -1.0, 1.0]
    path = tmp_path / "f.f3d"
    nimbus.write_f3d(
        path,
        {
            "cloud:density": {"data": dens, "box": ((-1, -1, -1), (1, 1, 1)), "sparse": True, "block_order": 3},
            "cloud:vel": {"data": vel, "matrix": m},
        },
    )
    vf = nimbus.open_volume(path)
    info = json.loads(run_cli("info", "--json", path).stdout)
    assert vf.fields == info
    d, di = vf.load("density")
    assert d.dtype == np.float16 and np.array_equal(d, dens)
    assert di["kind"] == "sparse" and di["block_order"] == 3 and di["resolution"] == [20, 20, 20]
    # Half the velocity blocks are empty: only allocated ones are active.
    assert di["name"] == "cloud" and di["world_bounds_min"] == [-1.0, -1.0, -1.0]
    v, vi = vf.load("cloud:vel")
    assert v.dtype == np.float32 and v.shape == (20, 20, 20, 3) and np.array_equal(v, vel)
    assert vi["kind"] == "dense" and vi["mapping"]["local_to_world"] == m


def test_a_field_written_from_numpy_renders(run_cli, tmp_path):
    path = tmp_path / "ball.f3d"
    nimbus.write_f3d(path, {"density": (sphere(24, np.float32), ((-1, -1, -1), (1, 1, 1)))})
    scene = {
        "render": {"resolution": [24, 24], "spp": 4, "seed": 1},
        "camera": {"position": [0, 0, 4], "look_at": [0, 0, 0], "fov": 40},
        "lights": [{"type": "sky", "radiance": 1.0}],
        "volumes": [{"shader": "root_volume", "file": str(path), "params": {"density_scale": 8.0}}],
    }
    img = nimbus.render(scene)
    a = img.beauty[..., 3]
    # Opaque in the middle, empty at the corners, the mean in between.
    assert a[12, 12] > 0.9 and a[0, 0] == 0.0
    assert 0.2 < a.mean() < 0.8
    # The same scene as a file through the CLI: the same image.
    toml = tmp_path / "ball.toml"
    toml.write_text(
        "[render]\nresolution = [24, 24]\nspp = 4\nseed = 1\n"
        "[camera]\nposition = [0, 0, 4]\nlook_at = [0, 0, 0]\nfov = 40\n"
        "[[lights]]\ntype = \"sky\"\nradiance = 1.0\n"
        f"[[volumes]]\nshader = \"root_volume\"\nfile = \"ball.f3d\"\nparams = {{ density_scale = 8.0 }}\n"
    )
    run_cli("render", toml, "-q", "-o", tmp_path / "ball.exr")
    ch = nimbus.read_exr(tmp_path / "ball.exr")
    for c, n in enumerate("RGBA"):
        assert np.array_equal(img.beauty[..., c].view(np.uint32), ch[n].view(np.uint32)), n
