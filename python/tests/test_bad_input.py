"""Bad input raises a Python exception with a clear message; nothing
crashes the interpreter (a crash would end this pytest run)."""

import numpy as np
import pytest

import nimbus


@pytest.fixture(scope="module")
def fog(root):
    return nimbus.Shader.compile(root / "shaders" / "lib" / "fog_box.osl")


@pytest.mark.parametrize(
    "points, error, text",
    [
        (np.zeros((4, 2)), ValueError, "expected an (N, 3) array of points, got shape [4, 2]"),
        (np.zeros(3), ValueError, "got shape [3]"),
        (np.zeros((2, 3, 1)), ValueError, "got shape [2, 3, 1]"),
        (np.zeros((2, 3), dtype=complex), TypeError, "got dtype complex128"),
        (np.array([["a", "b", "c"]]), TypeError, "expected a float or integer array"),
        (np.array([[0.0, np.nan, 1.0]]), ValueError, "P[0] = (0, NaN, 1): coordinates must be finite"),
        (np.array([[0, 0, 0], [np.inf, 0, 0]]), ValueError, "P[1] = (inf, 0, 0)"),
        ("not points", ValueError, "got shape []"),
    ],
)
def test_bad_points(fog, points, error, text):
    with pytest.raises(error) as e:
        fog.shade(points)
    assert text in str(e.value)


def test_bad_params(fog):
    with pytest.raises(ValueError, match=r"shader `fog_box` has no parameter `nope` \(its parameters: box_min"):
        fog.shade(np.zeros((1, 3)), params={"nope": 1})
    with pytest.raises(ValueError, match=r"--param box_min: cannot parse `1,2`; expected point"):
        fog.shade(np.zeros((1, 3)), params={"box_min": (1, 2)})
    with pytest.raises(TypeError, match="expected a number, a sequence of numbers or a string"):
        fog.shade(np.zeros((1, 3)), params={"box_min": object()})
    with pytest.raises(ValueError, match="fields binds fields to shader-group parameters"):
        fog.shade(np.zeros((1, 3)), fields={"density": (np.zeros((2, 2, 2), np.float32), ((0, 0, 0), (1, 1, 1)))})


def test_missing_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="shader file not found"):
        nimbus.Shader.compile(tmp_path / "none.osl")
    with pytest.raises(FileNotFoundError, match="shader file not found"):
        nimbus.Shader.compile(str(tmp_path / "none.group"))
    with pytest.raises(FileNotFoundError, match="scene file not found"):
        nimbus.render(tmp_path / "none.toml")
    with pytest.raises(FileNotFoundError, match="volume file not found"):
        nimbus.open_volume(tmp_path / "none.f3d")
    with pytest.raises(FileNotFoundError):
        nimbus.read_exr(tmp_path / "none.exr")


def test_a_scene_naming_a_missing_file_is_a_scene_error(tmp_path):
    scene = {
        "camera": {"position": [0, 0, 5], "look_at": [0, 0, 0]},
        "volumes": [{"shader": "root_volume", "file": str(tmp_path / "gone.f3d")}],
    }
    with pytest.raises(nimbus.SceneError, match="file not found"):
        nimbus.render(scene)


def test_bad_render_arguments(root):
    scene = root / "examples" / "fog_box.toml"
    with pytest.raises(ValueError, match="spp: must be 1..=65536, got 0"):
        nimbus.render(scene, spp=0)
    with pytest.raises(ValueError, match="resolution: image size must be between"):
        nimbus.render(scene, resolution=(0, 10))
    with pytest.raises(ValueError, match="quality: unknown `best`"):
        nimbus.render(scene, quality="best")
    with pytest.raises(TypeError, match="progress: expected a callable"):
        nimbus.render(scene, progress=3)
    with pytest.raises(TypeError, match="scene: expected a path or a dict"):
        nimbus.render(42)
    with pytest.raises(TypeError, match=r"scene.camera.position.0: cannot put a object in a scene"):
        nimbus.render({"camera": {"position": [object(), 0, 0]}})
    with pytest.raises(nimbus.SceneError, match=r"key `spp`: .* \(after --set overrides\)"):
        nimbus.render(scene, set={"render.spp": "lots"})


def test_bad_fields_for_write_f3d(tmp_path):
    p = tmp_path / "x.f3d"
    box = ((0, 0, 0), (1, 1, 1))
    with pytest.raises(TypeError, match="data must be float16, float32 or float64, got dtype int32"):
        nimbus.write_f3d(p, {"density": (np.zeros((2, 2, 2), np.int32), box)})
    with pytest.raises(ValueError, match=r"data must have shape \(nz, ny, nx\) or \(nz, ny, nx, 3\), got \[2, 2\]"):
        nimbus.write_f3d(p, {"density": (np.zeros((2, 2), np.float32), box)})
    with pytest.raises(ValueError, match="box max"):
        nimbus.write_f3d(p, {"density": (np.zeros((2, 2, 2), np.float32), ((0, 0, 0), (1, 0, 1)))})
    with pytest.raises(ValueError, match="give exactly one of box and matrix"):
        nimbus.write_f3d(p, {"density": {"data": np.zeros((2, 2, 2), np.float32)}})
    with pytest.raises(ValueError, match="unknown key `bx`"):
        nimbus.write_f3d(p, {"density": {"data": np.zeros((2, 2, 2), np.float32), "bx": box}})
    with pytest.raises(ValueError, match="nothing to write"):
        nimbus.write_f3d(p, {})
    with pytest.raises(ValueError, match="sparse block order 9"):
        nimbus.write_f3d(p, {"d": {"data": np.zeros((2, 2, 2), np.float32), "box": box, "sparse": True, "block_order": 9}})
    assert not p.exists()


def test_bad_volume_file_and_field_name(tmp_path, root):
    junk = tmp_path / "junk.f3d"
    junk.write_bytes(b"not an hdf5 file at all")
    with pytest.raises(OSError):
        nimbus.open_volume(junk)
    vf = nimbus.open_volume(root / "examples" / "data" / "fire.f3d")
    with pytest.raises(ValueError, match="no such field; the file holds"):
        vf.load("temperature")


@pytest.mark.parametrize(
    "kwargs, error, text",
    [
        ({"target_error": 0.0}, ValueError, "target_error: expected a positive number, got 0"),
        ({"time_limit": float("inf")}, ValueError, "time_limit: expected a positive number, got inf"),
        ({"min_spp": 0}, ValueError, "min_spp: must be 1..=65536, got 0"),
        ({"max_spp": 65537}, ValueError, "max_spp: must be 1..=65536, got 65537"),
        ({"field_level": 11}, ValueError, "field_level: must be 0..=10, got 11"),
        ({"set": "render.spp=4"}, TypeError, 'set: expected a dict of key to value or a list of "KEY=VALUE"'),
        ({"set": ["render.spp"]}, nimbus.SceneError, "expected key.path=value"),
    ],
)
def test_bad_render_flags(root, kwargs, error, text):
    with pytest.raises(error) as e:
        nimbus.render(root / "examples" / "fog_box.toml", resolution=(8, 8), spp=1, **kwargs)
    assert text in str(e.value)
