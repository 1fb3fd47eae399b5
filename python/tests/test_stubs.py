"""The type stubs (nimbus/__init__.pyi, nimbus/_nimbus.pyi, py.typed) ship
in the installed package and match the module: the same public names both
ways, the same members per class, and every function's and method's
parameters (names, kinds, defaults) as `inspect.signature` reads them from
the compiled module. Then mypy type-checks a small usage file against the
installed stubs (under CI a missing mypy is a failure, elsewhere it skips).
"""

import ast
import inspect
import os
import pathlib
import subprocess
import sys
import textwrap

import pytest

import nimbus
from nimbus import _nimbus

PKG = pathlib.Path(nimbus.__file__).parent


def stub(name):
    return ast.parse((PKG / name).read_text())


def public(names):
    return {n for n in names if not n.startswith("_")}


def test_stub_files_ship_in_the_package():
    for f in ["__init__.pyi", "_nimbus.pyi", "py.typed"]:
        assert (PKG / f).is_file(), f"{f} is missing from the installed package {PKG}"


def stub_names(tree):
    """Top-level names a stub defines or re-exports (private aliases aside)."""
    names = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.ImportFrom) and node.module == "_nimbus":
            names.update(a.asname or a.name for a in node.names)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
    return names


def test_package_stub_names_equal_the_package():
    tree = stub("__init__.pyi")
    assert public(stub_names(tree)) == public(dir(nimbus)) - {"farm"}
    all_ = next(n.value for n in tree.body if isinstance(n, ast.Assign) and n.targets[0].id == "__all__")
    assert ast.literal_eval(all_) == nimbus.__all__
    assert "__version__" in stub_names(tree)


def test_extension_stub_names_equal_the_extension():
    names = stub_names(stub("_nimbus.pyi"))
    assert public(names) == public(dir(_nimbus))
    # The private names the stub declares exist too (the farm's parser).
    for n in names - public(names) - {"__version__"}:
        assert hasattr(_nimbus, n), n


def is_property(cls, name):
    """Whether `cls.name` is an attribute (a pyo3 getter or a property)."""
    a = inspect.getattr_static(cls, name)
    return inspect.isgetsetdescriptor(a) or inspect.ismemberdescriptor(a) or isinstance(a, property)


def stub_classes():
    return {n.name: n for n in stub("_nimbus.pyi").body if isinstance(n, ast.ClassDef)}


def test_class_members_equal_the_classes():
    for name, cls in stub_classes().items():
        members = {n.name for n in cls.body if isinstance(n, ast.FunctionDef)}
        members |= {n.target.id for n in cls.body if isinstance(n, ast.AnnAssign)}
        runtime = getattr(_nimbus, name)
        if issubclass(runtime, Exception):
            assert members == {"diagnostics"}, name
            continue
        own = {m for m in vars(runtime) if m in ("_repr_png_",) or not m.startswith("_")}
        assert members == own, f"{name}: stub {sorted(members)} vs module {sorted(own)}"
        for n in cls.body:
            if isinstance(n, ast.FunctionDef):
                in_stub = any(isinstance(d, ast.Name) and d.id == "property" for d in n.decorator_list)
                assert in_stub == is_property(runtime, n.name), f"{name}.{n.name}: a property in only one"


KINDS = {
    "posonlyargs": inspect.Parameter.POSITIONAL_ONLY,
    "args": inspect.Parameter.POSITIONAL_OR_KEYWORD,
    "kwonlyargs": inspect.Parameter.KEYWORD_ONLY,
}


def stub_params(fn, method):
    """(name, kind, default) of a stub function's parameters."""
    a = fn.args
    out = []
    positional = [(p, KINDS["posonlyargs"]) for p in a.posonlyargs] + [(p, KINDS["args"]) for p in a.args]
    defaults = [None] * (len(positional) - len(a.defaults)) + list(a.defaults)
    for (p, kind), d in zip(positional, defaults):
        out.append((p.arg, kind, d))
    for p, d in zip(a.kwonlyargs, a.kw_defaults):
        out.append((p.arg, KINDS["kwonlyargs"], d))
    if method and out and out[0][0] == "self":
        out = out[1:]
    return [(n, k, inspect.Parameter.empty if d is None else ast.literal_eval(d)) for n, k, d in out]


def runtime_params(obj):
    sig = inspect.signature(obj)
    # The compiled module reports plain parameters as positional-or-keyword
    # (or positional-only); the stub says the same or positional-or-keyword.
    return [(p.name, p.kind, p.default) for p in sig.parameters.values() if p.name != "self"]


def same_kind(a, b):
    pos = {inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD}
    return a == b or (a in pos and b in pos)


def assert_same_params(label, stub_fn, obj, method=False):
    s = stub_params(stub_fn, method)
    r = runtime_params(obj)
    assert [n for n, _, _ in s] == [n for n, _, _ in r], f"{label}: parameters {s} vs {r}"
    for (n, ks, ds), (_, kr, dr) in zip(s, r):
        assert same_kind(ks, kr), f"{label}({n}): kind {ks} vs {kr}"
        assert ds == dr, f"{label}({n}): default {ds!r} vs {dr!r}"


def test_function_signatures_equal_the_stubs():
    fns = [n for n in stub("_nimbus.pyi").body if isinstance(n, ast.FunctionDef)]
    assert fns
    for fn in fns:
        assert_same_params(fn.name, fn, getattr(_nimbus, fn.name))


def test_method_signatures_equal_the_stubs():
    checked = 0
    for name, cls in stub_classes().items():
        runtime = getattr(_nimbus, name)
        for fn in cls.body:
            if not isinstance(fn, ast.FunctionDef):
                continue
            if is_property(runtime, fn.name):
                continue
            assert_same_params(f"{name}.{fn.name}", fn, getattr(runtime, fn.name), method=True)
            checked += 1
    assert checked >= 4


USAGE = """
import os
import numpy
import numpy.typing
import nimbus

def look(scene: "str | os.PathLike[str]") -> bytes:
    img: nimbus.Image = nimbus.render(scene, spp=4, resolution=(64, 48), set={"render.seed": 3},
                                      progress=lambda f: None, crop=(0, 0, 32, 48))
    rgb: numpy.typing.NDArray[numpy.float32] = img.beauty[..., :3]
    n: int = img.width * img.height + int(rgb.size)
    paths: list[str] = img.write("out.exr")
    info = nimbus.scene_info({"render": {"spp": 1}}, frame=3, target_error=0.02, preview=True)
    sh = nimbus.Shader.compile("fog.osl", include=["lib"])
    out = sh.shade(numpy.zeros((2, 3)), params={"k": 1.0}, time=0.5)
    frames: list[int] = nimbus.parse_frames("1-9x2")
    crops: list[tuple[int, int, int, int]] = nimbus.tile_crops(64, 48, 4)
    vf = nimbus.open_volume("smoke.f3d")
    arr, field = vf.load("density")
    try:
        nimbus.render("bad.toml")
    except nimbus.SceneError as e:
        where: "str | None" = e.diagnostics[0].file
    return img._repr_png_()

BAD = nimbus.render(42)
"""


def test_mypy_checks_usage_against_the_stubs(tmp_path):
    if not os.environ.get("CI"):
        pytest.importorskip("mypy")
    usage = tmp_path / "usage.py"
    usage.write_text(textwrap.dedent(USAGE))
    p = subprocess.run(
        [sys.executable, "-m", "mypy", "--no-incremental", "--strict-optional",
         "--cache-dir", str(tmp_path / "cache"), str(usage)],
        capture_output=True, text=True, cwd=tmp_path,
    )
    out = p.stdout + p.stderr
    # Exactly one error: the int passed as a scene.
    errors = [line for line in out.splitlines() if ": error:" in line]
    assert len(errors) == 1, out
    assert 'Argument 1 to "render" has incompatible type "int"' in errors[0], out
