"""Shader.shade against `nimbus shade --json`: the same values bit for
bit, for shaders, source text, groups, fields from files and from numpy,
in the JIT and the interpreter; and the parameters' metadata."""

import numpy as np
import pytest

import nimbus

POINTS = np.array([[0.1, 0.2, 0.3], [-0.5, 1.25, 0.0], [0.4, 0.9, -0.2]], dtype=np.float32)


def at_args(points):
    args = []
    for p in points:
        args += ["--at", ",".join(repr(float(x)) for x in p)]
    return args


def bits(x):
    return np.asarray(x, dtype=np.float32).view(np.uint32)


def assert_same(res, cli):
    n = len(cli)
    assert res["sigma_a"].shape == (n, 3)
    for i, line in enumerate(cli):
        for name, v in line["outputs"].items():
            if isinstance(v, (int, float)) or (isinstance(v, list) and all(isinstance(x, float) for x in v)):
                assert np.array_equal(bits(res[name][i]), bits(v)), (name, i)
            else:
                assert res[name][i] == v, (name, i)
        ci = line["Ci"]
        assert np.array_equal(bits(res["sigma_a"][i]), bits(ci["sigma_a"])), i
        assert np.array_equal(bits(res["emission"][i]), bits(ci["emission"])), i
        lobes = ci["lobes"]
        assert res["sigma_s"].shape[1] >= len(lobes)
        for j, lobe in enumerate(lobes):
            assert np.array_equal(bits(res["sigma_s"][i, j]), bits(lobe["sigma_s"])), (i, j)
            assert np.array_equal(bits(res["g"][i, j]), bits(lobe["g"])), (i, j)
        assert not res["sigma_s"][i, len(lobes) :].any()


@pytest.mark.parametrize("interp", [False, True])
def test_library_shader_with_params_equals_cli(root, shade_cli, interp):
    path = root / "shaders" / "lib" / "fbm_fog.osl"
    params = {"frequency": 1.7, "octaves": 3, "amplitude": 2.5}
    flags = ["--interp"] if interp else []
    cli = shade_cli(path, *at_args(POINTS), *[f"--param={k}={v}" for k, v in params.items()], "--time", 0.5, *flags)
    sh = nimbus.Shader.compile(path)
    res = sh.shade(POINTS, params=params, time=0.5, interp=interp)
    assert_same(res, cli)
    # The noise varies: the test compares real values, not zeros.
    assert len(set(res["density"].tolist())) == len(POINTS)


def test_source_text_with_outputs_and_lobes_equals_cli(root, shade_cli, tmp_path):
    src = """
    volume lobes(float k = 2, output color tint = 0, output float dist = 0, output int n = 0) {
        dist = length(P);
        tint = color(P[0], P[1] * k, 0.5);
        n = (int) (dist * 10);
        Ci = henyey_greenstein(0.3) * color(dist) + isotropic() * tint * 0.5 + emission() * k;
    }
    """
    f = tmp_path / "lobes.osl"
    f.write_text(src)
    cli = shade_cli(f, *at_args(POINTS), "--param", "k=3")
    res = nimbus.Shader.compile(src, name="lobes.osl").shade(POINTS, params={"k": 3})
    assert res["n"].dtype == np.int32 and res["tint"].shape == (3, 3)
    assert res["sigma_s"].shape == (3, 2, 3) and res["g"].shape == (3, 2)
    assert_same(res, cli)


def test_group_with_file_fields_equals_cli(root, shade_cli):
    group = root / "shaders" / "groups" / "fire.group"
    f3d = root / "examples" / "data" / "fire.f3d"
    pts = np.array([[0.1, 0.6, 0.0], [0.0, 1.0, 0.1], [0.2, 0.3, -0.1], [5.0, 5.0, 5.0]], dtype=np.float32)
    cli = shade_cli(
        group, *at_args(pts), "--field", f"heat={f3d}", "--field", f"density={f3d}", "--param", "flame.intensity=4.5"
    )
    vf = nimbus.open_volume(f3d)
    sh = nimbus.Shader.compile(group)
    res = sh.shade(pts, fields={"heat": vf, "density": (vf, "density")}, params={"flame.intensity": 4.5})
    assert_same(res, cli)
    assert res["emission"][:3].max() > 0.0


def test_group_with_numpy_field_equals_cli_with_the_written_file(root, shade_cli, tmp_path):
    # A heat ramp along x over a world box, as a numpy grid and as a
    # .f3d written from it: both bind to the group's `heat` alike.
    nz, ny, nx = 4, 5, 6
    heat = np.broadcast_to(np.linspace(0.0, 1.0, nx, dtype=np.float32), (nz, ny, nx)).copy()
    box = ((-1.0, 0.0, -1.0), (1.0, 2.0, 1.0))
    f3d = tmp_path / "heat.f3d"
    nimbus.write_f3d(f3d, {"heat": (heat, box)})
    group = root / "shaders" / "groups" / "fire.group"
    cli = shade_cli(group, *at_args(POINTS), "--field", f"heat={f3d}")
    res = nimbus.Shader.compile(group).shade(POINTS, fields={"heat": (heat, box)})
    assert_same(res, cli)
    assert res["emission"].max() > 0.0


def test_params_list_types_defaults_outputs_and_metadata():
    src = """
    shader meta(
        float gain = 0.5 [[ float min = 0, float max = 2, string help = "How much" ]],
        color tint = color(1, 0.5, 0.25),
        int steps = 4 [[ int min = 1 ]],
        string mode = "fast",
        output float result = 0)
    {
        result = gain * steps;
    }
    """
    sh = nimbus.Shader.compile(src)
    ps = {p["name"]: p for p in sh.params}
    assert list(ps) == ["gain", "tint", "steps", "mode", "result"]
    assert ps["gain"] == {
        "name": "gain",
        "type": "float",
        "default": 0.5,
        "output": False,
        "metadata": {"min": 0.0, "max": 2.0, "help": "How much"},
    }
    assert ps["tint"]["type"] == "color" and ps["tint"]["default"] == (1.0, 0.5, 0.25)
    assert ps["steps"]["default"] == 4 and ps["steps"]["metadata"] == {"min": 1}
    assert ps["mode"]["default"] == "fast"
    assert ps["result"]["output"] is True
    assert sh.shade(np.zeros((1, 3)), params={"gain": 0.25})["result"][0] == 1.0


def test_group_params_name_their_layer_and_connections(root):
    sh = nimbus.Shader.compile(root / "shaders" / "groups" / "fire.group")
    ps = {p["name"]: p for p in sh.params}
    assert ps["root.emission"]["connected"] is True
    assert ps["flame.intensity"]["connected"] is False
    assert ps["flame.heat"]["metadata"]["min"] == 0.0 and ps["flame.heat"]["metadata"]["max"] == 1.0
