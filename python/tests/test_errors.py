"""ShaderError and SceneError carry their locations, and their text is the
CLI's."""

import pytest

import nimbus


def test_shader_error_location_and_text_equal_nimbus_check(run_cli, tmp_path):
    f = tmp_path / "bad.osl"
    f.write_text("volume bad(float k = 1)\n{\n    float x = k +;\n    Ci = emission() * x;\n}\n")
    with pytest.raises(nimbus.ShaderError) as e:
        nimbus.Shader.compile(f)
    d = e.value.diagnostics
    assert len(d) >= 1
    assert (d[0].file, d[0].line, d[0].severity) == (str(f), 3, "error")
    assert d[0].col == 18
    cli = run_cli("check", f, check=False)
    assert cli.returncode == 1
    # The CLI prints the diagnostics, then a count line.
    assert cli.stderr.startswith(str(e.value))
    assert cli.stderr[len(str(e.value)) :].strip() == f"{f}: 1 error"


def test_source_text_errors_name_the_given_file():
    with pytest.raises(nimbus.ShaderError) as e:
        nimbus.Shader.compile("shader s()\n{\n  float y = undefined_name;\n}\n", name="inline.osl")
    d = e.value.diagnostics[0]
    assert (d.file, d.line, d.col) == ("inline.osl", 3, 13)
    assert "undefined_name" in d.message
    assert "inline.osl:3:13" in str(e.value)


def test_group_errors_are_located(tmp_path):
    g = tmp_path / "bad.group"
    g.write_text("shader fire_ramp flame ;\nconnect flame.nope root.emission ;\n")
    with pytest.raises(nimbus.ShaderError) as e:
        nimbus.Shader.compile(g)
    d = e.value.diagnostics[0]
    assert d.file == str(g) and d.line == 2 and d.severity == "error"


def test_scene_error_names_file_line_and_key(run_cli, tmp_path):
    s = tmp_path / "bad.toml"
    s.write_text('[render]\nresolution = [8, 8]\nspp = "many"\n\n[camera]\nposition = [0, 0, 5]\nlook_at = [0, 0, 0]\n')
    with pytest.raises(nimbus.SceneError) as e:
        nimbus.render(s)
    d = e.value.diagnostics[0]
    assert (d.file, d.line) == (str(s), 3)
    assert d.message.startswith("key `spp`:")
    cli = run_cli("render", s, check=False)
    assert cli.returncode == 1
    assert cli.stderr.strip() == f"error: {e.value}"


def test_scene_dict_errors_name_the_key():
    with pytest.raises(nimbus.SceneError) as e:
        nimbus.render({"camera": {"position": [0, 0, 5], "look_at": [0, 0, 0]}, "render": {"sppp": 3}})
    d = e.value.diagnostics[0]
    assert d.line is None
    assert "sppp" in d.message
