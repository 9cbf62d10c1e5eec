"""Type stubs of the compiled module (hand-written; keep in step with python/src/*.rs)."""

from __future__ import annotations

import os
from typing import Any, Literal, Sequence, Union, overload

import numpy as np
import numpy.typing as npt

_F64 = npt.NDArray[np.float64]
_ArrayLike = npt.ArrayLike
_Path = Union[str, "os.PathLike[str]"]

__version__: str
FEATURE_NAMES: tuple[str, str, str, str, str]
FEATURE_UNITS: tuple[str, str, str, str, str]
SURFACE_NAMES: tuple[str, ...]
ESTIMATE_FLAG_BITS: list[tuple[str, int]]
PASS_FLAG_BITS: list[tuple[str, int]]
DEFAULT_MIN_CONFIDENCE: float

class TireFrictionError(Exception): ...

class ConfigError(TireFrictionError):
    kind: str

class ModelFormatError(TireFrictionError):
    path: str
    field: str | None

class ProtocolError(TireFrictionError):
    path: str
    topic: str
    sequence: int
    partial: dict[str, Any] | None

class RecordingError(TireFrictionError):
    path: str
    topic: str | None
    offset_bytes: int | None
    partial: dict[str, Any] | None

class SimulationError(TireFrictionError):
    field: str | None

class TrainingError(TireFrictionError):
    row: int | None
    feature: str | None

class CalibrationError(TireFrictionError):
    reason: str | None

class CalibrationFormatError(TireFrictionError):
    path: str | None
    field: str | None

def savgol_coeffs(
    window_length: int,
    polyorder: int,
    deriv: int = 0,
    delta: float = 1.0,
    use: Literal["conv", "dot"] = "conv",
) -> _F64: ...
def savgol(
    x: _ArrayLike, window_length: int = 51, polyorder: int = 2, *, out: _F64 | None = None
) -> _F64: ...

class SavitzkyGolay:
    def __init__(self, window_length: int = 51, polyorder: int = 2) -> None: ...
    def push(self, x: float) -> float | None: ...
    def process(self, x: _ArrayLike) -> _F64: ...
    def reset(self) -> None: ...
    @property
    def delay(self) -> int: ...
    @property
    def window_length(self) -> int: ...
    @property
    def polyorder(self) -> int: ...
    @property
    def coefficients(self) -> _F64: ...

class ContactPatch:
    entry_s: float
    exit_s: float
    entry_slope_mps3: float
    exit_slope_mps3: float
    entry_peak_mps2: float
    exit_peak_mps2: float
    min_mps2: float
    period_s: float | None
    flags: int
    @property
    def duration_s(self) -> float: ...
    @property
    def trusted(self) -> bool: ...

def detect_contact_patches(
    radial: _ArrayLike,
    fs: float = 8000.0,
    circumference_m: float | None = None,
    *,
    window_length: int = 51,
    polyorder: int = 2,
) -> list[ContactPatch]: ...
def extract_features(
    radial: _ArrayLike,
    strain: _ArrayLike,
    fs: float = 8000.0,
    circumference_m: float | None = None,
    speed_mps: float | _ArrayLike | None = None,
    *,
    window_length: int = 51,
    polyorder: int = 2,
    trusted_only: bool = True,
) -> _F64: ...

class Model:
    @staticmethod
    def load(path: _Path) -> Model: ...
    @staticmethod
    def default() -> Model: ...
    @staticmethod
    def from_json(text: str, path: str = "<string>") -> Model: ...
    def to_json(self) -> str: ...
    def save(self, path: _Path) -> None: ...
    @overload
    def predict(self, features: Sequence[float]) -> float: ...
    @overload
    def predict(self, features: _ArrayLike) -> _F64 | float: ...
    def confidence(self, features: _ArrayLike) -> _F64 | float: ...
    def out_of_domain(self, features: _ArrayLike) -> npt.NDArray[np.bool_] | bool: ...
    def predict_details(self, features: _ArrayLike) -> dict[str, npt.NDArray[Any]]: ...
    @property
    def feature_min(self) -> _F64: ...
    @property
    def feature_max(self) -> _F64: ...
    @property
    def weights(self) -> dict[str, Any]: ...
    @property
    def surfaces(self) -> list[str]: ...
    @property
    def provenance(self) -> dict[str, Any]: ...

class Estimate:
    @property
    def time_s(self) -> float: ...
    @property
    def mu(self) -> float: ...
    @property
    def confidence(self) -> float: ...
    @property
    def valid(self) -> bool: ...
    @property
    def flags(self) -> int: ...
    @property
    def flag_names(self) -> list[str]: ...
    @property
    def out_of_domain(self) -> bool: ...
    @property
    def features(self) -> _F64: ...
    @property
    def clamped_features(self) -> int: ...
    @property
    def patch(self) -> ContactPatch: ...

class Estimator:
    def __init__(
        self,
        model: Model | None = None,
        fs: float = 8000.0,
        circumference_m: float | None = None,
        *,
        window_length: int = 51,
        polyorder: int = 2,
        min_confidence: float | None = None,
        calibration: Calibration | None = None,
    ) -> None: ...
    def process(
        self,
        radial: _ArrayLike,
        strain: _ArrayLike,
        saturated: _ArrayLike | None = None,
        sample_index: _ArrayLike | None = None,
        source_flags: _ArrayLike | None = None,
    ) -> list[Estimate]: ...
    def gap(self, missing_samples: int) -> None: ...
    def set_external_speed(self, speed_mps: float | None) -> None: ...
    def reset(self) -> None: ...
    @property
    def delay(self) -> int: ...
    @property
    def samples_seen(self) -> int: ...
    @property
    def fs(self) -> float: ...
    @property
    def min_confidence(self) -> float: ...

class Calibration:
    @staticmethod
    def load(path: str | os.PathLike[str]) -> Calibration: ...
    def save(self, path: str | os.PathLike[str]) -> None: ...
    def to_json(self) -> str: ...
    @property
    def passes(self) -> int: ...
    @property
    def exponents_fitted(self) -> bool: ...
    @property
    def surface(self) -> str: ...
    @property
    def speed_range_mps(self) -> tuple[float, float]: ...
    def reference(self, speed_mps: float) -> tuple[float, float, float, float]: ...

def calibrate(
    runs: Sequence[tuple[_ArrayLike, _ArrayLike]],
    *,
    fs: float = 8000.0,
    circumference_m: float | None = None,
    surface: str = "cement",
    model: Model | None = None,
) -> Calibration: ...

def train(
    features: _ArrayLike,
    labels: _ArrayLike,
    surfaces: Sequence[str] | None = None,
    *,
    seed: int = 1,
    max_epochs: int = 500,
    learning_rate: float = 1e-3,
    batch_size: int = 8,
    split: tuple[float, float, float] = (0.7, 0.1, 0.2),
    folds: int = 10,
    early_stop_delta: float = 1e-5,
    early_stop_patience: int = 20,
    threads: int | None = None,
    dataset_seed: int = 0,
) -> Model: ...
def simulate(
    speed_kmh: float = 20.0,
    *,
    braking: bool = False,
    duration_s: float | None = None,
    road: str | Sequence[tuple[float, str]] | None = None,
    seed: int = 0,
    nuisance: bool = True,
    fs: float = 8000.0,
    scenario: str | None = None,
) -> dict[str, Any]: ...
def features_from_recording(
    path: _Path,
    labels: _Path | Sequence[_Path],
    *,
    min_speed_kmh: float | None = None,
    calibration: Calibration | Sequence[Calibration] | None = None,
) -> dict[str, Any]: ...
def read_mcap(path: _Path, strict: bool = False) -> dict[str, dict[str, Any]]: ...
def read_mcap_metadata(path: _Path) -> dict[str, dict[str, str]]: ...
