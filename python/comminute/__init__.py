"""comminute: comminution (crushing and grinding) simulation from Python.

The Python face of the comminute libraries (written in Rust): materials, breakage
distributions, fits to laboratory data, population balances, the DEM of grinding media
(mills, scenes, checkpoints) and the main job (``simulate``: DEM -> collision spectra -> the
mechanistic ball mill model; ``sweep``), with the inputs, schemas,
checks and numbers of the ``comminute`` command line. Inputs are in the field's units, with the
units in the names (``size_mm``, ``energy_j_kg``, ``t10_pct``); results are dataclasses of
numbers and NumPy ``float64`` arrays, picklable, with ``to_dict()``. A bad input raises
``ValueError`` with the command line's message.

>>> import comminute as cm
>>> cm.get_material("copper_ore").A_pct
67.7
"""

from . import _native
from .dem import DemRun, MillRun, dem_mill, dem_scene
from .simulate import DemSpectra, Simulation, Spectrum, Sweep, default_config, simulate, sweep
from .breakage import BreakageMatrixResult, TnResult, breakage_matrix, tn
from .fit import (
    AlphaFit,
    AustinFit,
    BetaFamilyFit,
    BetaNFit,
    Estimate,
    FractureFit,
    JkFit,
    KingFit,
    KingTestFit,
    RateFit,
    RatesFit,
    SelectionFit,
    TavaresFit,
    fit_alpha,
    fit_austin,
    fit_beta,
    fit_fracture,
    fit_jk,
    fit_king,
    fit_rate,
    fit_selection,
    fit_tavares,
)
from .materials import (
    JkParams,
    Material,
    MaterialLibrary,
    TFamilyParams,
    get_material,
    list_materials,
    material_from_dict,
    parse_materials,
    read_materials,
)
from .pbm import BatchResult, CircuitResult, ContinuousResult, DynamicResult, Stream, pbm_batch, pbm_circuit, pbm_continuous
from .progress import reporter

__version__: str = _native.__version__

__all__ = [
    "__version__",
    "DemRun", "DemSpectra", "MillRun", "Simulation", "Spectrum", "Sweep", "default_config", "dem_mill", "dem_scene",
    "simulate", "sweep",
    "AlphaFit", "AustinFit", "BatchResult", "BetaFamilyFit", "BetaNFit", "BreakageMatrixResult", "CircuitResult",
    "ContinuousResult", "DynamicResult", "Estimate", "FractureFit", "JkFit", "JkParams", "KingFit", "KingTestFit",
    "Material", "MaterialLibrary", "RateFit", "RatesFit", "SelectionFit", "Stream", "TFamilyParams", "TavaresFit",
    "TnResult", "breakage_matrix", "fit_alpha", "fit_austin", "fit_beta", "fit_fracture", "fit_jk", "fit_king",
    "fit_rate", "fit_selection", "fit_tavares", "get_material", "list_materials", "material_from_dict",
    "parse_materials", "pbm_batch", "pbm_circuit", "pbm_continuous", "read_materials", "reporter", "tn",
]
