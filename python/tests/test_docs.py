"""Every public function, class and method documents itself: `help()`
shows its parameters (a text signature) and a docstring of more than one
line that mentions each parameter by name; `help(nimbus.render)` answers
what, every parameter, returns, raises and an example."""

import inspect

import pytest

import nimbus


def public_callables():
    """(label, object) of every public function, class and method."""
    out = []
    for name in nimbus.__all__:
        obj = getattr(nimbus, name)
        out.append((name, obj))
        if inspect.isclass(obj) and not issubclass(obj, Exception):
            for m, a in vars(obj).items():
                if m.startswith("_") and m != "_repr_png_":
                    continue
                if inspect.isgetsetdescriptor(a) or inspect.ismemberdescriptor(a):
                    continue
                out.append((f"{name}.{m}", getattr(obj, m)))
    return out


CALLABLES = public_callables()


def test_the_list_is_complete():
    labels = {label for label, _ in CALLABLES}
    assert {"render", "Image", "Image.write", "Image._repr_png_", "Shader.compile", "Shader.shade"} <= labels
    assert len(labels) >= 20


@pytest.mark.parametrize("label, obj", CALLABLES, ids=[label for label, _ in CALLABLES])
def test_docstring_explains_every_parameter(label, obj):
    doc = inspect.getdoc(obj)
    assert doc, f"{label} has no docstring"
    assert len(doc.strip().splitlines()) > 1, f"{label}: a one-line docstring: {doc!r}"
    if inspect.isclass(obj):
        return
    params = [p for p in inspect.signature(obj).parameters.values() if p.name != "self"]
    for p in params:
        assert p.name in doc, f"{label}: the docstring does not mention `{p.name}`"


def test_attributes_are_documented():
    for cls in [nimbus.Image, nimbus.Shader, nimbus.VolumeFile, nimbus.Diagnostic]:
        for m, a in vars(cls).items():
            if inspect.isgetsetdescriptor(a) or inspect.ismemberdescriptor(a):
                assert a.__doc__, f"{cls.__name__}.{m} has no docstring"


def test_help_render_answers():
    doc = nimbus.render.__doc__
    assert nimbus.render.__text_signature__.startswith("(scene, *, spp=None, resolution=None")
    for section in ["Parameters", "Returns", "Raises", "Example", ">>> img = nimbus.render("]:
        assert section in doc, section
    for p in inspect.signature(nimbus.render).parameters:
        assert f"\n{p} : " in doc, f"render's docstring has no entry `{p} : TYPE`"
    for error in ["FileNotFoundError", "SceneError", "TypeError", "ValueError", "KeyboardInterrupt"]:
        assert error in doc, error
