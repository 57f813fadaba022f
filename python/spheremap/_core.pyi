"""The compiled core. Called by the public modules with validated, C-contiguous arrays."""

from typing import Callable, Dict, List, Optional, Tuple, Union

import numpy as np
from typing_extensions import final

__all__ = [
    "ENVMAP_KINDS",
    "ENVMAP_MAX_SAMPLES",
    "ENVMAP_MAX_SIZE",
    "ENVMAP_TARGETS",
    "FILTERS",
    "MAPPINGS",
    "MAX_IMAGE_PIXELS",
    "MAX_REFINE_LEVEL",
    "MAX_REFINE_TRIANGLES",
    "MAX_SAMPLES",
    "MAX_SIDE",
    "MAX_SUPERSAMPLE",
    "MAX_TRIANGLES",
    "MODES",
    "Material",
    "PRECISIONS",
    "REFINE_SCHEMES",
    "PreparedMesh",
    "RenderOptions",
    "Texture",
    "_profile_render",
    "_render_stages",
    "default_sky",
    "envmap_mip_levels",
    "envmap_pixel_directions",
    "envmap_read",
    "envmap_resample",
    "fake_texcoords_into",
    "get_num_threads",
    "isa",
    "normal_matrix",
    "normalize_into",
    "png_decode",
    "png_encode",
    "reflect_into",
    "refine",
    "render",
    "render_coverage",
    "rsqrt_into",
    "sample_envmap",
    "set_num_threads",
    "sphere_directions_into",
    "sphere_texcoords",
    "sphere_texcoords_plain",
    "srgb_transfer_into",
    "supported_isas",
    "tonemap_into",
    "transform_normals_into",
    "transform_points_into",
]

# The option names and the limits the core enforces (rust/src/python/info.rs).
MODES: Tuple[str, ...]
FILTERS: Tuple[str, ...]
MAPPINGS: Tuple[str, ...]
PRECISIONS: Tuple[str, ...]
REFINE_SCHEMES: Tuple[str, ...]
ENVMAP_KINDS: Tuple[str, ...]
ENVMAP_TARGETS: Tuple[str, ...]
MAX_SIDE: int
MAX_SAMPLES: int
MAX_SUPERSAMPLE: int
MAX_TRIANGLES: int
MAX_REFINE_LEVEL: int
MAX_REFINE_TRIANGLES: int
ENVMAP_MAX_SIZE: int
ENVMAP_MAX_SAMPLES: int

def isa() -> str: ...
def supported_isas() -> List[str]: ...
def set_num_threads(n: int) -> None: ...
def get_num_threads() -> int: ...
def sphere_texcoords(
    positions: np.ndarray,
    normals: np.ndarray,
    out: np.ndarray,
    precision_name: str,
    modelview: Optional[np.ndarray] = None,
    frame: Optional[np.ndarray] = None,
    isa_name: Optional[str] = None,
) -> None: ...
def sphere_texcoords_plain(
    positions: object, normals: object, out: object, precision_name: object
) -> Optional[np.ndarray]: ...
def rsqrt_into(x: np.ndarray, out: np.ndarray, precision_name: str, isa_name: Optional[str] = None) -> None: ...
def normalize_into(v: np.ndarray, out: np.ndarray, precision_name: str, isa_name: Optional[str] = None) -> None: ...
def reflect_into(incident: np.ndarray, normal: np.ndarray, out: np.ndarray, isa_name: Optional[str] = None) -> None: ...
def fake_texcoords_into(
    mapping: str,
    positions: np.ndarray,
    normals: np.ndarray,
    out: np.ndarray,
    scale: float = 0.5,
    isa_name: Optional[str] = None,
) -> None: ...
def normal_matrix(m: np.ndarray) -> List[List[float]]: ...
def transform_points_into(m: np.ndarray, p: np.ndarray, out: np.ndarray) -> None: ...
def transform_normals_into(m: np.ndarray, n: np.ndarray, out: np.ndarray, renormalize: bool) -> None: ...
def sphere_directions_into(st: np.ndarray, out: np.ndarray) -> None: ...
def render(
    vertices: Union[np.ndarray, PreparedMesh],
    normals: Optional[np.ndarray],
    triangles: Optional[np.ndarray],
    envmap: Union[np.ndarray, Texture],
    options: RenderOptions,
    out: Optional[np.ndarray] = None,
    depth_out: Optional[np.ndarray] = None,
    behind: Optional[np.ndarray] = None,
) -> Tuple[Optional[np.ndarray], Optional[np.ndarray]]: ...

@final
class Material:
    def __new__(
        cls, *, color: Tuple[float, float, float], reflectivity: float, light: Tuple[float, float, float], ambient: float
    ) -> "Material": ...

@final
class RenderOptions:
    def __new__(
        cls,
        *,
        modelview: np.ndarray,
        projection: np.ndarray,
        width: int,
        height: int,
        mode: str,
        filter: str,
        background: Tuple[int, int, int],
        cull: bool,
        supersample: int,
        material: Optional[Material],
        return_depth: bool,
        mapping: str,
        precision: str,
        max_anisotropy: int = ...,  # raster::DEFAULT_MAX_ANISOTROPY (16); the runtime signature shows no value
    ) -> "RenderOptions": ...

@final
class Texture:
    def __new__(cls, envmap: np.ndarray) -> "Texture": ...
    @property
    def size(self) -> Tuple[int, int]: ...

@final
class PreparedMesh:
    def __new__(cls, vertices: np.ndarray, normals: np.ndarray, triangles: np.ndarray) -> "PreparedMesh": ...
    def arrays(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]: ...
    @property
    def counts(self) -> Tuple[int, int]: ...

def render_coverage(
    vertices: np.ndarray,
    triangles: np.ndarray,
    modelview: np.ndarray,
    projection: np.ndarray,
    width: int,
    height: int,
    cull: bool = False,
    supersample: int = 1,
) -> np.ndarray: ...
def refine(
    vertices: np.ndarray,
    normals: np.ndarray,
    triangles: np.ndarray,
    level: Optional[int] = None,
    max_edge_pixels: Optional[float] = None,
    modelview: Optional[np.ndarray] = None,
    projection: Optional[np.ndarray] = None,
    width: int = 0,
    height: int = 0,
    max_level: int = ...,  # MAX_LEVEL, 64
    scheme: str = "pn",
) -> Optional[Tuple[np.ndarray, np.ndarray, np.ndarray]]: ...
def sample_envmap(envmap: np.ndarray, st: np.ndarray, filter: str) -> np.ndarray: ...
def envmap_resample(
    kind: str,
    images: List[Tuple[np.ndarray, Optional[np.ndarray]]],
    target: str,
    width: int,
    height: int,
    samples: int,
    eye_from_world: Optional[np.ndarray] = None,
    source_eye_from_world: Optional[np.ndarray] = None,
    progress: Optional[Callable[[float], object]] = None,
    levels: Optional[List[List[Tuple[np.ndarray, Optional[np.ndarray]]]]] = None,
    function: Optional[Tuple[Callable[[np.ndarray], np.ndarray], int]] = None,
) -> np.ndarray: ...
def envmap_mip_levels(
    image: Tuple[np.ndarray, Optional[np.ndarray]], wrap_x: bool
) -> List[Tuple[np.ndarray, Optional[np.ndarray]]]: ...
def envmap_read(
    kind: str,
    images: List[Tuple[np.ndarray, Optional[np.ndarray]]],
    levels: List[List[Tuple[np.ndarray, Optional[np.ndarray]]]],
    directions: np.ndarray,
    spacing: float,
    source_eye_from_world: Optional[np.ndarray] = None,
) -> np.ndarray: ...
def default_sky(directions: np.ndarray, sun: Tuple[float, float, float], sun_sigma: float) -> np.ndarray: ...
def envmap_pixel_directions(
    inverse: np.ndarray, width: int, height: int, eye_from_world: Optional[np.ndarray] = None
) -> Tuple[np.ndarray, float]: ...
def png_decode(data: bytes, max_pixels: int = ...) -> Optional[np.ndarray]: ...

MAX_IMAGE_PIXELS: int
def png_encode(image: np.ndarray, level: int) -> bytes: ...
def tonemap_into(
    radiance: np.ndarray, out: np.ndarray, channels: int, exposure_scale: float, tone_name: str
) -> None: ...
def srgb_transfer_into(x: np.ndarray, out: np.ndarray, to_linear: bool) -> None: ...
def _profile_render(enabled: bool) -> None: ...
def _render_stages() -> Optional[Dict[str, float]]: ...
