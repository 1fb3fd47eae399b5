"""Type stubs of the compiled extension ``nimbus._nimbus`` (python/src/*.rs).

``python/tests/test_stubs.py`` checks that these names and signatures are
the module's, and the other way round; the docstrings live in the Rust
sources (``help(nimbus.render)``).
"""

import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Optional, Union, final

import numpy
import numpy.typing

__version__: str

_Path = Union[str, "os.PathLike[str]"]
_Scene = Union[str, "os.PathLike[str]", Mapping[str, Any]]
_Set = Union[Mapping[str, Any], Sequence[str]]
_Crop = tuple[int, int, int, int]
_F32Array = numpy.typing.NDArray[numpy.float32]
# A field spec: (array, (min, max)) or a dict with data, box or matrix,
# sparse, block_order (see write_f3d).
_FieldSpec = Union[tuple[numpy.typing.ArrayLike, tuple[Sequence[float], Sequence[float]]], Mapping[str, Any]]

class ShaderError(Exception):
    """A shader or group that does not compile or link."""

    diagnostics: list[Diagnostic]

class SceneError(Exception):
    """A scene that does not load."""

    diagnostics: list[Diagnostic]

@final
class Diagnostic:
    """One problem found in a shader or scene: where, what and how bad."""

    @property
    def file(self) -> Optional[str]: ...
    @property
    def line(self) -> Optional[int]: ...
    @property
    def col(self) -> Optional[int]: ...
    @property
    def message(self) -> str: ...
    @property
    def severity(self) -> str: ...

@final
class Image:
    """A rendered image, as ``nimbus.render`` returns it."""

    @property
    def beauty(self) -> _F32Array:
        """(height, width, 4) float32 RGBA, the EXR's channels bit for bit."""
    @property
    def aovs(self) -> dict[str, _F32Array]:
        """AOV name to (height, width, 3) float32, and ``sample_count`` (height, width)."""
    @property
    def light_groups(self) -> dict[str, _F32Array]:
        """Light group name to (height, width, 3) float32 (the EXR's ``light_<name>``); empty without groups."""
    @property
    def summary(self) -> dict[str, Any]:
        """The figures of ``nimbus render``'s end-of-render summary."""
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    def denoise(self) -> _F32Array:
        """(height, width, 3) float32: the beauty denoised by Intel Open Image Denoise."""
    def write(self, path: Optional[_Path] = None) -> list[str]:
        """Writes the image as ``nimbus render`` writes it; the paths written."""
    def _repr_png_(self) -> bytes:
        """The PNG ``nimbus render`` writes for this render, as bytes."""

@final
class Shader:
    """A compiled OSL shader or shader group, evaluated at points."""

    @staticmethod
    def compile(
        path_or_source: _Path,
        *,
        include: Optional[Sequence[_Path]] = None,
        name: Optional[str] = None,
    ) -> Shader:
        """Compiles a ``.osl`` file, OSL source text, or a ``.group`` file."""
    @property
    def params(self) -> list[dict[str, Any]]: ...
    @property
    def name(self) -> str: ...
    def shade(
        self,
        P: numpy.typing.ArrayLike,
        *,
        params: Optional[Mapping[str, Any]] = None,
        fields: Optional[Mapping[str, Union[VolumeFile, tuple[VolumeFile, str], _FieldSpec]]] = None,
        time: float = 0.0,
        interp: bool = False,
    ) -> dict[str, Union[numpy.ndarray, list[Any]]]:
        """Evaluates the shader at each point, as ``nimbus shade`` does."""

@final
class VolumeFile:
    """An opened volume file (.f3d, .vdb, or .raw with its .json sidecar)."""

    @property
    def fields(self) -> list[dict[str, Any]]: ...
    @property
    def path(self) -> str: ...
    def load(self, name: str) -> tuple[numpy.ndarray, dict[str, Any]]:
        """Loads one field's voxels: (array indexed [k, j, i], its fields entry)."""

def render(
    scene: _Scene,
    *,
    spp: Optional[int] = None,
    resolution: Optional[tuple[int, int]] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = None,
    quality: Optional[str] = None,
    set: Optional[_Set] = None,
    progress: Optional[Callable[[float], object]] = None,
    frame: Optional[int] = None,
    crop: Optional[_Crop] = None,
    target_error: Optional[float] = None,
    min_spp: Optional[int] = None,
    max_spp: Optional[int] = None,
    time_limit: Optional[float] = None,
    preview: bool = False,
    field_level: Optional[int] = None,
    output: Optional[_Path] = None,
    denoise: bool = False,
) -> Image:
    """Renders a scene as ``nimbus render`` does and returns the image."""

def scene_info(
    scene: _Scene,
    *,
    spp: Optional[int] = None,
    resolution: Optional[tuple[int, int]] = None,
    seed: Optional[int] = None,
    threads: Optional[int] = None,
    quality: Optional[str] = None,
    set: Optional[_Set] = None,
    frame: Optional[int] = None,
    crop: Optional[_Crop] = None,
    target_error: Optional[float] = None,
    min_spp: Optional[int] = None,
    max_spp: Optional[int] = None,
    time_limit: Optional[float] = None,
    preview: bool = False,
    field_level: Optional[int] = None,
    output: Optional[_Path] = None,
    denoise: bool = False,
) -> dict[str, Any]:
    """Image size and resolved outputs of a scene, without rendering it."""

def read_exr(path: _Path) -> dict[str, _F32Array]:
    """Every channel of an EXR's first layer as (height, width) float32."""

def merge(inputs: Sequence[_Path], output: _Path) -> dict[str, Any]:
    """Assembles crops of one render into the whole image (``nimbus merge``)."""

def parse_frames(frames: str) -> list[int]:
    """The frames of ``A-B[xSTEP]`` (``nimbus render --frames``)."""

def tile_crops(width: int, height: int, n: int) -> list[_Crop]:
    """``n`` crops (x0, y0, x1, y1) that tile the image exactly."""

def tile_output(output: _Path, i: int) -> str:
    """Where tile ``i`` of the EXR ``output`` goes (``NAME.tileI.exr``)."""

def resolve_frame(path: str, frame: Optional[int]) -> str:
    """``path`` with its frame tokens replaced for ``frame``."""

def open_volume(path: _Path) -> VolumeFile:
    """Opens a volume file (.f3d, .vdb, or .raw with its .json sidecar)."""

def write_f3d(path: _Path, fields: Mapping[str, _FieldSpec]) -> None:
    """Writes fields to a Field3D file that Nimbus and Field3D read."""

def _farm_args(argv: list[str]) -> dict[str, Any]:
    """``python -m nimbus.farm``'s command line, parsed (nimbus.farm)."""
