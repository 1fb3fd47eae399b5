"""Type stubs of the ``nimbus`` package: the names ``nimbus/__init__.py``
re-exports from the compiled extension (typed in ``_nimbus.pyi``)."""

from ._nimbus import Diagnostic as Diagnostic
from ._nimbus import Image as Image
from ._nimbus import SceneError as SceneError
from ._nimbus import Shader as Shader
from ._nimbus import ShaderError as ShaderError
from ._nimbus import VolumeFile as VolumeFile
from ._nimbus import __version__ as __version__
from ._nimbus import merge as merge
from ._nimbus import open_volume as open_volume
from ._nimbus import parse_frames as parse_frames
from ._nimbus import read_exr as read_exr
from ._nimbus import render as render
from ._nimbus import resolve_frame as resolve_frame
from ._nimbus import scene_info as scene_info
from ._nimbus import tile_crops as tile_crops
from ._nimbus import tile_output as tile_output
from ._nimbus import write_f3d as write_f3d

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
