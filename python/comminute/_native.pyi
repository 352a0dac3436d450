"""Type stubs of the native module ``comminute._native`` (built from Rust with PyO3).

The functions return plain values: dicts with the keys of the command line's ``--json``
output, numbers, lists, and NumPy ``float64`` arrays for numeric lists (2-D for matrices). The
public API is the pure-Python package (``comminute``), which wraps them in result classes.
"""

from typing import Any, Callable, Mapping, Optional, Sequence, Tuple, Union

__version__: str

# A table for a CSV reader: (label, path or None, CSV text or None).
_TableSource = Tuple[str, Optional[str], Optional[str]]
# A material library: (label, [material dict, ...]) per file or group, searched last first.
_LibrarySpec = Optional[Sequence[Tuple[str, Sequence[Mapping[str, Any]]]]]
_Material = Union[str, Mapping[str, Any]]

def read_materials(path: str) -> list[dict[str, Any]]: ...
def parse_materials(doc: Mapping[str, Any], label: str = "<dict>") -> list[dict[str, Any]]: ...
def library_all(library: _LibrarySpec = None) -> list[dict[str, Any]]: ...
def library_get(name: str, library: _LibrarySpec = None) -> dict[str, Any]: ...
def tn(
    material: _Material,
    t10_pct: float,
    family: str = "beta",
    alpha: Optional[float] = None,
    table: Optional[_TableSource] = None,
    n: Optional[Sequence[float]] = None,
    library: _LibrarySpec = None,
) -> dict[str, Any]: ...
def breakage_matrix(
    model: str = "beta",
    material: Optional[_Material] = None,
    *,
    sieves_mm: Optional[Sequence[float]] = None,
    top_mm: float = 4.75,
    ratio: Union[str, float, None] = None,
    classes: int = 13,
    t10_pct: Optional[float] = None,
    energy_j_kg: Optional[float] = None,
    ecs_kwh_t: Optional[float] = None,
    alpha: Optional[float] = None,
    table: Optional[_TableSource] = None,
    phi: Optional[float] = None,
    gamma: Optional[float] = None,
    beta: Optional[float] = None,
    delta: float = 0.0,
    form: str = "density",
    library: _LibrarySpec = None,
) -> dict[str, Any]: ...
def fit_jk(data: _TableSource) -> dict[str, Any]: ...
def fit_king(data: _TableSource) -> dict[str, Any]: ...
def fit_alpha(data: _TableSource, form: str = "power", terms: Sequence[str] = ...) -> dict[str, Any]: ...
def fit_tavares(data: _TableSource) -> dict[str, Any]: ...
def fit_beta(data: _TableSource) -> dict[str, Any]: ...
def fit_fracture(data: _TableSource, e_max: bool = False) -> dict[str, Any]: ...
def fit_austin(data: _TableSource) -> dict[str, Any]: ...
def fit_selection(
    data: _TableSource, fix: Sequence[Tuple[str, float]] = ..., fit_delta: bool = False
) -> dict[str, Any]: ...
def fit_rate(data: _TableSource) -> dict[str, Any]: ...
def pbm_batch(config: Union[str, Mapping[str, Any]], library: _LibrarySpec = None) -> dict[str, Any]: ...
def pbm_continuous(config: Union[str, Mapping[str, Any]], library: _LibrarySpec = None) -> dict[str, Any]: ...
def pbm_circuit(config: Union[str, Mapping[str, Any]], library: _LibrarySpec = None) -> dict[str, Any]: ...
def _progress_probe(
    steps: int, progress: Optional[Callable[[float], Any]] = None, pause_s: float = 0.0
) -> int: ...
def default_simulate_config() -> str: ...
def simulate(
    config: Union[None, str, Mapping[str, Any]] = None,
    *,
    threads: int = 0,
    allow_large: bool = False,
    progress: Optional[Callable[[float], Any]] = None,
    library: _LibrarySpec = None,
) -> dict[str, Any]: ...
def sweep(
    config: Union[str, Mapping[str, Any]],
    *,
    cache: Optional[str] = None,
    allow_large: bool = False,
    progress: Optional[Callable[[float], Any]] = None,
    library: _LibrarySpec = None,
) -> dict[str, Any]: ...
def dem_mill(
    config: Union[None, str, Mapping[str, Any]] = None,
    *,
    threads: int = 0,
    allow_large: bool = False,
    progress: Optional[Callable[[float], Any]] = None,
    resume: Optional[str] = None,
    **keys: Any,
) -> dict[str, Any]: ...
def dem_scene(
    config: Union[str, Mapping[str, Any]],
    *,
    threads: Optional[int] = None,
    progress: Optional[Callable[[float], Any]] = None,
    resume: Optional[str] = None,
    library: _LibrarySpec = None,
) -> dict[str, Any]: ...
def drum_stl_triangles(path: str, scale_m_per_unit: float = 1.0) -> int: ...
