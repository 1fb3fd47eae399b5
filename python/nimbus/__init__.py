"""Nimbus: a volume shading language and path-traced volume renderer.

The bindings live in the compiled extension ``nimbus._nimbus``, over the same
Rust crates as the ``nimbus`` command line; this file only re-exports them.
Every function and class documents itself (``help(nimbus.render)``), and
the package ships type stubs (``__init__.pyi``, ``_nimbus.pyi``, ``py.typed``)
for IDEs and type checkers. See docs/python.md for a tour.
"""

from ._nimbus import (
    Diagnostic,
    Image,
    SceneError,
    Shader,
    ShaderError,
    VolumeFile,
    __version__,
    merge,
    open_volume,
    parse_frames,
    read_exr,
    render,
    resolve_frame,
    scene_info,
    tile_crops,
    tile_output,
    write_f3d,
)

__all__ = [
    "Diagnostic",
    "Image",
    "SceneError",
    "Shader",
    "ShaderError",
    "VolumeFile",
    "merge",
    "open_volume",
    "parse_frames",
    "read_exr",
    "render",
    "resolve_frame",
    "scene_info",
    "tile_crops",
    "tile_output",
    "write_f3d",
]
