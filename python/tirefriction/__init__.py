"""Real-time road-friction estimation from intelligent-tire signals.

The Rust chain of the ``tire-friction`` project with numpy arrays in and out (float64; the
chain itself runs in f32, as on the ECU):

- :func:`savgol_coeffs`, :func:`savgol`, :class:`SavitzkyGolay` — Savitzky–Golay smoothing
  (equal to scipy's coefficients and interior);
- :func:`detect_contact_patches`, :func:`extract_features` — contact-patch edges and the five
  per-revolution features (``FEATURE_NAMES``, SI units: W in metres);
- :class:`Model`, :class:`Estimator`, :class:`Estimate`, :func:`train` — the 5-7-1 network
  and THE per-wheel chain the daemon runs;
- :func:`calibrate`, :class:`Calibration` — a wheel's calibration on the reference surface
  (docs/calibration.md);
- :func:`simulate` — the in-tire signal simulator with ground truth (all data simulated);
- :func:`read_mcap` — MCAP recordings of the daemon or ``tire sim --out``;
- :func:`features_from_recording` — labelled training rows from your own recording, as
  ``tire dataset --recording`` writes them (docs/field-data.md).

Every error derives from :class:`TireFrictionError`.
"""

from __future__ import annotations

import enum as _enum

from tirefriction._tirefriction import (
    DEFAULT_MIN_CONFIDENCE,
    ESTIMATE_FLAG_BITS,
    FEATURE_NAMES,
    FEATURE_UNITS,
    PASS_FLAG_BITS,
    SURFACE_NAMES,
    Calibration,
    CalibrationError,
    CalibrationFormatError,
    ConfigError,
    ContactPatch,
    Estimate,
    Estimator,
    Model,
    ModelFormatError,
    ProtocolError,
    RecordingError,
    SavitzkyGolay,
    SimulationError,
    TireFrictionError,
    TrainingError,
    __version__,
    calibrate,
    detect_contact_patches,
    extract_features,
    features_from_recording,
    read_mcap,
    read_mcap_metadata,
    savgol,
    savgol_coeffs,
    simulate,
    train,
)

#: Flags of an :class:`Estimate` (``EstimateFlag(estimate.flags)``); bit values are those of
#: the Rust ``tire_nn::EstimateFlags`` and of the daemon's payload.
EstimateFlag = _enum.IntFlag("EstimateFlag", dict(ESTIMATE_FLAG_BITS), module=__name__)

#: Flags of a :class:`ContactPatch` (``PassFlag(patch.flags)``), Rust ``tire_dsp::PassFlags``.
PassFlag = _enum.IntFlag("PassFlag", dict(PASS_FLAG_BITS), module=__name__)
EstimateFlag.__doc__ = (
    "Flags of an Estimate: publish mu as trustworthy only with VALID; every other bit says why "
    "not (or how V was measured). Same bits as tire_nn::EstimateFlags and the daemon payload."
)
PassFlag.__doc__ = (
    "Flags of a ContactPatch pass (tire_dsp::PassFlags): SATURATED, GAP, CLIPPED, NON_FINITE, "
    "NO_SPEED, SENSOR_FAULT, IMPLAUSIBLE_PERIOD, UNVERIFIED_PERIOD make its features untrusted; "
    "NO_PERIOD and EXTERNAL_SPEED say where V came from."
)

__all__ = [
    "DEFAULT_MIN_CONFIDENCE",
    "FEATURE_NAMES",
    "FEATURE_UNITS",
    "SURFACE_NAMES",
    "Calibration",
    "CalibrationError",
    "CalibrationFormatError",
    "ConfigError",
    "ContactPatch",
    "Estimate",
    "EstimateFlag",
    "Estimator",
    "Model",
    "ModelFormatError",
    "PassFlag",
    "ProtocolError",
    "RecordingError",
    "SavitzkyGolay",
    "SimulationError",
    "TireFrictionError",
    "TrainingError",
    "__version__",
    "calibrate",
    "detect_contact_patches",
    "extract_features",
    "features_from_recording",
    "read_mcap",
    "read_mcap_metadata",
    "savgol",
    "savgol_coeffs",
    "simulate",
    "train",
]


def __getattr__(name: str):
    # `ipc` needs the optional iceoryx2 client; import it only when asked for.
    if name == "ipc":
        import importlib

        module = importlib.import_module("tirefriction.ipc")
        globals()["ipc"] = module
        return module
    raise AttributeError(f"module 'tirefriction' has no attribute {name!r}")
