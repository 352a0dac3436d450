"""Materials: the six built-in materials of de Carvalho & Tavares (2013), materials of TOML
files (the schema of the command line's ``--materials`` files, e.g. ``examples/my-ore.toml``)
and materials defined from dicts in the same schema, in the field's units (mm, J/kg, g/cm3, %).
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

from . import _native


@dataclasses.dataclass(frozen=True)
class TFamilyParams:
    """The incomplete-beta t-family of a material (M-4): ``a_n`` and ``b_n`` at each ``n``."""

    n: Tuple[float, ...]
    a: Tuple[float, ...]
    b: Tuple[float, ...]


@dataclasses.dataclass(frozen=True)
class JkParams:
    """JK drop-weight parameters A (%) and b (t/kWh) of M-1."""

    A_pct: float
    b_t_per_kwh: float


@dataclasses.dataclass(frozen=True)
class Material:
    """The breakage parameters of one material, named as the keys of a materials TOML file's
    ``[[material]]`` entry (units in the names). Build one with :func:`material_from_dict`,
    :func:`read_materials` or :func:`get_material`, which check it as the command line does."""

    name: str
    source: str
    e_inf_j_kg: float
    d0_mm: float
    phi: float
    sigma_inf: float
    d0_sigma_mm: float
    theta: float
    e_max_j_kg: Optional[float]
    gamma: float
    density_g_cm3: float
    beta_shape: float
    A_pct: float
    b_prime: float
    ta_pct: float
    jk_ta: Optional[float]
    kappa: Optional[float]
    kappa_source: str
    dA_mm: float
    k: float
    bond_wi_kwh_t: Optional[float]
    king_alpha: Optional[float]
    jk: Optional[JkParams]
    notes: str
    t_family: TFamilyParams

    def to_dict(self) -> dict:
        """The material in the schema of a ``[[material]]`` entry (``None`` for keys not set);
        :func:`material_from_dict` reads it back."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["jk"] = None if self.jk is None else dataclasses.asdict(self.jk)
        d["t_family"] = {k: list(v) for k, v in dataclasses.asdict(self.t_family).items()}
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Material":
        """Same as :func:`material_from_dict`."""
        return material_from_dict(d)


def _from_native(d: dict) -> Material:
    d = dict(d)
    d["jk"] = None if d.get("jk") is None else JkParams(**d["jk"])
    tf = d["t_family"]
    d["t_family"] = TFamilyParams(*(tuple(float(x) for x in tf[k]) for k in ("n", "a", "b")))
    return Material(**d)


def material_from_dict(d: Mapping[str, Any]) -> Material:
    """A material from a dict in the schema of a ``[[material]]`` entry of a materials TOML
    file (``e_inf_j_kg``, ``d0_mm``, ..., ``t_family = {"n": [...], "a": [...], "b": [...]}``),
    checked as the command line checks a file's: an unknown key or a bad value raises
    ``ValueError`` naming the key."""
    if isinstance(d, Material):
        return d
    return parse_materials({"version": 1, "material": [dict(d)]})[0]


def parse_materials(doc: Mapping[str, Any], label: str = "<dict>") -> List[Material]:
    """The materials of a whole materials document given as a dict (``{"version": 1,
    "material": [...]}``); ``label`` names it in messages."""
    return [_from_native(m) for m in _native.parse_materials(doc, label)]


def read_materials(path: Union[str, os.PathLike]) -> List[Material]:
    """The materials of a TOML file (the command line's ``--materials`` schema); a bad file
    raises ``ValueError`` naming file, line and key."""
    return [_from_native(m) for m in _native.read_materials(os.fspath(path))]


MaterialArg = Union[str, Material, Mapping[str, Any]]
"""A material argument: a name looked up in the library, a :class:`Material` or a dict."""


class MaterialLibrary:
    """The materials a call may name: the built-in six and, searched first (the last added
    first), materials of files and of Python, as the command line's library (a
    configuration's ``material_file``, then ``--materials``, then the built-in materials).
    A library is immutable: ``with_file`` and ``with_materials`` return a new one."""

    def __init__(self, *files: Union[str, os.PathLike]) -> None:
        self._entries: Tuple[Tuple[str, Tuple[Material, ...]], ...] = ()
        for f in files:
            self._entries = self.with_file(f)._entries

    def with_file(self, path: Union[str, os.PathLike]) -> "MaterialLibrary":
        """This library with the materials of the TOML file ``path`` searched first."""
        return self._with(os.fspath(path), read_materials(path))

    def with_materials(self, materials: Iterable[Union[Material, Mapping[str, Any]]],
                       label: str = "<python>") -> "MaterialLibrary":
        """This library with ``materials`` (Materials or dicts) searched first; ``label``
        names them in messages."""
        return self._with(label, [material_from_dict(m) for m in materials])

    def _with(self, label: str, materials: Sequence[Material]) -> "MaterialLibrary":
        lib = MaterialLibrary()
        lib._entries = self._entries + ((str(label), tuple(materials)),)
        return lib

    def _spec(self) -> list:
        return [(label, [m.to_dict() for m in ms]) for label, ms in self._entries]

    def get(self, name: str) -> Material:
        """The material ``name`` (the built-in ones also answer to ``Copper ore`` or
        ``copper-ore``); ``ValueError`` says where it was looked for."""
        return _from_native(_native.library_get(name, self._spec()))

    def all(self) -> List[Material]:
        """Every material: the built-in ones, then the added ones in the order added."""
        return [_from_native(m) for m in _native.library_all(self._spec())]

    def names(self) -> List[str]:
        """The names of :meth:`all`."""
        return [m.name for m in self.all()]

    def user(self) -> List[Material]:
        """The added materials (not the built-in ones), in the order searched."""
        return [m for _, ms in reversed(self._entries) for m in ms]

    def __repr__(self) -> str:
        return f"MaterialLibrary({', '.join(repr(label) for label, _ in self._entries)})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, MaterialLibrary) and self._entries == other._entries

    def __hash__(self) -> int:
        return hash(self._entries)


LibraryArg = Union[None, MaterialLibrary, str, os.PathLike]
"""A library argument: ``None`` (the built-in materials), a library, or a materials file."""


def library_spec(library: LibraryArg) -> Optional[list]:
    """The form of a library that the native functions take."""
    if library is None:
        return None
    if isinstance(library, (str, os.PathLike)):
        library = MaterialLibrary(library)
    if not isinstance(library, MaterialLibrary):
        raise TypeError(f"library must be a MaterialLibrary or a materials file, not {type(library).__name__}")
    return library._spec()


def material_arg(material: MaterialArg) -> Union[str, dict]:
    """The form of a material argument that the native functions take."""
    if isinstance(material, str):
        return material
    if isinstance(material, Material):
        return material.to_dict()
    if isinstance(material, Mapping):
        return dict(material)
    raise TypeError(f"material must be a name, a Material or a dict, not {type(material).__name__}")


def list_materials(library: LibraryArg = None) -> List[Material]:
    """Every material of ``library`` (default: the six built-in ones), as ``comminute
    materials list``."""
    return [_from_native(m) for m in _native.library_all(library_spec(library))]


def get_material(name: str, library: LibraryArg = None) -> Material:
    """The material ``name`` of ``library`` (default: the built-in ones), as ``comminute
    materials show NAME``."""
    return _from_native(_native.library_get(name, library_spec(library)))
