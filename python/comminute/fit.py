"""Fits to laboratory data, as ``comminute fit ...``.

Each fit takes its data as ``data`` (a CSV file, a pandas DataFrame or a mapping of columns,
with the column names of the command line's CSV files) or as the columns themselves, given as
keyword arguments (NumPy arrays or sequences). The data goes through the command line's readers,
so the checks, the messages and the numbers are the command line's; a message about a
DataFrame or columns names a row as the line it would have in a CSV file (header = line 1).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Dict, List, Mapping, Optional, Sequence

import numpy as np

from . import _native
from ._data import table_source
from ._results import Result, array, optional_array, results


@dataclasses.dataclass(eq=False)
class JkFit(Result):
    """JK drop-weight model t10 = A (1 - exp(-b Ecs)) (M-1): A (%), b (t/kWh), A*b, their
    standard errors (``None`` when not identifiable), R^2 and RMSE (% t10); ``per_size`` holds
    the fit of each feed size when the data has ``size_mm`` (each with its ``size_mm``)."""

    A_pct: float
    A_std_error_pct: Optional[float]
    b_t_per_kwh: float
    b_std_error_t_per_kwh: Optional[float]
    Axb: float
    Axb_std_error: Optional[float]
    r2: float
    rmse_pct: float
    n: int
    A_at_bound: bool
    size_mm: Optional[float] = None
    per_size: Optional[List["JkFit"]] = None

    def __post_init__(self) -> None:
        if self.per_size is not None:
            self.per_size = results(JkFit, self.per_size)

    def to_dict(self) -> dict:
        d = super().to_dict()
        for k in ("size_mm", "per_size"):
            if d[k] is None:
                del d[k]
        return d


@dataclasses.dataclass(eq=False)
class KingTestFit(Result):
    """One test's own King fit: alpha and t10 (fraction), with standard errors."""

    test: str
    alpha: float
    alpha_std_error: Optional[float]
    t10: float
    t10_std_error: Optional[float]
    r2: float
    rmse_pct: float


@dataclasses.dataclass(eq=False)
class KingFit(Result):
    """King t-family (M-3): one alpha common to the tests and one t10 (fraction) per test."""

    alpha: float
    alpha_std_error: Optional[float]
    t10: np.ndarray
    t10_std_error: List[Optional[float]]
    tests: List[str]
    r2: float
    rmse_pct: float
    n_points: int
    per_test: List[KingTestFit]

    def __post_init__(self) -> None:
        self.t10 = array(self.t10)
        self.t10_std_error = [None if v is None else float(v) for v in self.t10_std_error]
        self.tests = list(self.tests)
        self.per_test = results(KingTestFit, self.per_test)


@dataclasses.dataclass(eq=False)
class AlphaFit(Result):
    """King's alpha as a function of Ecs, size and work index (M-3): coefficients by name with
    standard errors, the terms dropped, R^2 (on alpha and on ln alpha) and RMSE."""

    form: str
    coefficients: Dict[str, float]
    std_errors: Dict[str, Optional[float]]
    dropped: List[str]
    r2: float
    r2_ln: Optional[float]
    rmse: float
    n: int


@dataclasses.dataclass(eq=False)
class TavaresFit(Result):
    """Tavares t10 = A (1 - exp(-b' E/E50)) (M-2): A (%), b', standard errors, R^2, RMSE."""

    A_pct: float
    A_std_error_pct: Optional[float]
    b_prime: float
    b_prime_std_error: Optional[float]
    A_b_prime: float
    r2: float
    rmse_pct: float
    n: int
    A_at_bound: bool


@dataclasses.dataclass(eq=False)
class BetaNFit(Result):
    """The incomplete-beta parameters a_n, b_n at one n (M-4)."""

    n: float
    a: float
    a_std_error: Optional[float]
    b: float
    b_std_error: Optional[float]
    r2: float
    rmse_pct: float
    points: int


@dataclasses.dataclass(eq=False)
class BetaFamilyFit(Result):
    """The incomplete-beta t-family (M-4): one :class:`BetaNFit` per n."""

    t_family: List[BetaNFit]
    skipped_n10_rows: int

    def __post_init__(self) -> None:
        self.t_family = results(BetaNFit, self.t_family)


@dataclasses.dataclass(eq=False)
class FractureFit(Result):
    """The fracture-energy distribution (M-9): median E50 and spread sigma, E_max when fitted,
    in ``unit`` (``"j"``: J per particle, ``"j_kg"``: J/kg, after the data's column)."""

    unit: str
    E50: float
    sigma: float
    E_max: Optional[float]
    fitted_e_max: bool
    n: int
    log_likelihood: float
    ks_statistic: float

    def to_dict(self) -> dict:
        """The command line's keys: ``E50_j`` or ``E50_j_kg`` (and ``E_max_...`` when fitted)."""
        d = {f"E50_{self.unit}": self.E50, "sigma": self.sigma}
        if self.fitted_e_max:
            d[f"E_max_{self.unit}"] = self.E_max
        d.update(n=self.n, log_likelihood=self.log_likelihood, ks_statistic=self.ks_statistic)
        return d


@dataclasses.dataclass(eq=False)
class AustinFit(Result):
    """Klimpel-Austin B = phi r^gamma + (1 - phi) r^beta (M-7), with standard errors."""

    phi: float
    phi_std_error: Optional[float]
    gamma: float
    gamma_std_error: Optional[float]
    beta: float
    beta_std_error: Optional[float]
    r2: float
    rmse: float
    n: int
    phi_at_bound: bool


@dataclasses.dataclass(eq=False)
class Estimate(Result):
    """A fitted parameter and its standard error (``None`` when not identifiable)."""

    value: float
    std_error: Optional[float]


@dataclasses.dataclass(eq=False)
class SelectionFit(Result):
    """Austin selection (M-18) and breakage (M-7) parameters fitted to batch tests:
    ``parameters`` by name (``S1_per_min``, ``a``, ``mu_mm``, ``Lambda``, ``phi``, ``gamma``,
    ``beta``, ``delta``), the correlation of the free ones, R^2 and RMSE (fraction passing)."""

    parameters: Dict[str, Estimate]
    free_parameters: List[str]
    correlation: Optional[np.ndarray]
    r2: float
    rmse: float
    n_residuals: int
    starts: int
    converged_starts: int
    starts_at_best: int

    def __post_init__(self) -> None:
        self.parameters = {k: v if isinstance(v, Estimate) else Estimate(**v) for k, v in self.parameters.items()}
        self.free_parameters = list(self.free_parameters)
        self.correlation = optional_array(self.correlation)


@dataclasses.dataclass(eq=False)
class RateFit(Result):
    """A first-order disappearance rate (M-19) of one test (1/min), with its standard error."""

    test: str
    rate_per_min: float
    std_error_per_min: Optional[float]
    r2: float
    points_used: int


@dataclasses.dataclass(eq=False)
class RatesFit(Result):
    """The first-order rates of every test of the data, in order."""

    rates: List[RateFit]

    def __post_init__(self) -> None:
        self.rates = results(RateFit, self.rates)


def fit_jk(data: Any = None, *, ecs_kwh_t: Any = None, t10_pct: Any = None, size_mm: Any = None) -> JkFit:
    """JK A, b (M-1) from drop-weight results: columns ``ecs_kwh_t, t10_pct[, size_mm]``."""
    src = table_source(data, {"ecs_kwh_t": ecs_kwh_t, "t10_pct": t10_pct, "size_mm": size_mm})
    return JkFit._from_native(_native.fit_jk(src))


def fit_king(data: Any = None, *, test: Any = None, n: Any = None, tn_pct: Any = None) -> KingFit:
    """King's alpha and one t10 per test (M-3) from t_n data: columns ``test, n, tn_pct``."""
    src = table_source(data, {"test": test, "n": n, "tn_pct": tn_pct})
    return KingFit._from_native(_native.fit_king(src))


def fit_alpha(data: Any = None, *, alpha: Any = None, ecs_kwh_t: Any = None, size_mm: Any = None,
              wi_kwh_t: Any = None, form: str = "power", terms: Sequence[str] = ("size", "wi")) -> AlphaFit:
    """King's alpha as a function of Ecs, feed size and work index (M-3): columns ``alpha,
    ecs_kwh_t, size_mm[, wi_kwh_t]``; ``form`` ``"power"`` (alpha = c0 Ecs^c1 size^c2 WI^c3) or
    ``"linear"`` (c0 + sum of c_k term_k over ``terms``: ecs, size, wi, ln_ecs, ln_size, ln_wi)."""
    src = table_source(data, {"alpha": alpha, "ecs_kwh_t": ecs_kwh_t, "size_mm": size_mm, "wi_kwh_t": wi_kwh_t})
    return AlphaFit._from_native(_native.fit_alpha(src, form, [str(t) for t in terms]))


def fit_tavares(data: Any = None, *, e_over_e50: Any = None, t10_pct: Any = None) -> TavaresFit:
    """Tavares t10 model A, b' (M-2): columns ``e_over_e50, t10_pct``."""
    src = table_source(data, {"e_over_e50": e_over_e50, "t10_pct": t10_pct})
    return TavaresFit._from_native(_native.fit_tavares(src))


def fit_beta(data: Any = None, *, t10_pct: Any = None, n: Any = None, tn_pct: Any = None) -> BetaFamilyFit:
    """Incomplete-beta t-family a_n, b_n (M-4): columns ``t10_pct, n, tn_pct``."""
    src = table_source(data, {"t10_pct": t10_pct, "n": n, "tn_pct": tn_pct})
    return BetaFamilyFit._from_native(_native.fit_beta(src))


def fit_fracture(data: Any = None, *, energy_j: Any = None, energy_j_kg: Any = None,
                 e_max: bool = False) -> FractureFit:
    """The fracture-energy distribution (M-9) by maximum likelihood: column ``energy_j`` (J per
    particle) or ``energy_j_kg`` (J/kg); ``e_max`` also fits the upper truncation."""
    src = table_source(data, {"energy_j": energy_j, "energy_j_kg": energy_j_kg})
    d = _native.fit_fracture(src, bool(e_max))
    unit = "j_kg" if "E50_j_kg" in d else "j"
    return FractureFit(unit=unit, E50=d[f"E50_{unit}"], sigma=d["sigma"], E_max=d.get(f"E_max_{unit}"),
                       fitted_e_max=bool(e_max), n=d["n"], log_likelihood=d["log_likelihood"],
                       ks_statistic=d["ks_statistic"])


def fit_austin(data: Any = None, *, size_ratio: Any = None, cumulative_pct: Any = None) -> AustinFit:
    """The Klimpel-Austin breakage function (M-7): columns ``size_ratio, cumulative_pct``."""
    src = table_source(data, {"size_ratio": size_ratio, "cumulative_pct": cumulative_pct})
    return AustinFit._from_native(_native.fit_austin(src))


def fit_selection(data: Any = None, *, time_min: Any = None, size_mm: Any = None, passing_pct: Any = None,
                  fix: Optional[Mapping[str, float]] = None, fit_delta: bool = False) -> SelectionFit:
    """Austin selection (M-18) and breakage (M-7) parameters from batch-grinding size
    distributions at several times: columns ``time_min, size_mm, passing_pct`` (time 0 = the
    feed). ``fix`` holds parameters at values, e.g. ``{"a": 1.0}``; ``fit_delta`` also fits
    delta. Runs with the interpreter released (a few seconds at most)."""
    src = table_source(data, {"time_min": time_min, "size_mm": size_mm, "passing_pct": passing_pct})
    fixed = [(str(k), float(v)) for k, v in (fix or {}).items()]
    return SelectionFit._from_native(_native.fit_selection(src, fixed, bool(fit_delta)))


def fit_rate(data: Any = None, *, time_min: Any = None, remaining_pct: Any = None, size_mm: Any = None) -> RatesFit:
    """First-order breakage rates from a disappearance plot (M-19): columns ``time_min,
    remaining_pct[, size_mm]`` (one test per size)."""
    src = table_source(data, {"time_min": time_min, "remaining_pct": remaining_pct, "size_mm": size_mm})
    return RatesFit._from_native(_native.fit_rate(src))
