# Type stub of the magcal extension module (python/magcal_module.cpp; docs/python.md).
#
# Model: m_cal = W (m_raw - b). b (hard iron) in the input's units, subtracted; W (soft iron)
# symmetric positive definite, det(W) = 1 unless field_strength rescales it; F = |m_cal|.
# Frames: NED body frame (x forward, y right, z down); the accelerometer reads specific force,
# (0, 0, -g) when level. Names and defaults are those of the magcal CLI's options.
import datetime
import os
from typing import Any, List, Optional, Sequence, Tuple, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str

ArrayN3 = npt.ArrayLike  # an (N, 3) array of numbers, any float dtype, C or Fortran order

class Refused(Exception):
    """The samples cannot support the calibration."""

    kind: str  # too_few_samples, identical, collinear, planar, degenerate, not_an_ellipsoid,
    # non_finite, ill_conditioned, out_of_range, lost_precision
    reason: str  # why, and what to record instead

class InputError(ValueError):
    """An unreadable sample or calibration file: the message names the file and line."""

class Calibration:
    """A calibration as magcal's JSON file holds it."""

    @staticmethod
    def from_json(path_or_str: Union[str, os.PathLike[str]]) -> Calibration: ...
    def apply(self, samples: ArrayN3) -> npt.NDArray[np.float64]:
        """m_cal = W (m_raw - b) per row (after the recorded input.axes remap); (N, 3)."""
    def to_json(self, pretty: bool = True) -> str: ...
    def save(self, path: str) -> None:
        """Writes the calibration file atomically."""
    def to_dict(self) -> dict[str, Any]: ...
    @property
    def hard_iron(self) -> npt.NDArray[np.float64]:
        """b, shape (3,), input units, subtracted."""
    @property
    def soft_iron(self) -> npt.NDArray[np.float64]:
        """W, shape (3, 3), symmetric positive definite, dimensionless."""
    @property
    def field_strength(self) -> float:
        """F, the expected |m_cal|."""
    @property
    def model(self) -> str: ...
    @property
    def method(self) -> str: ...
    @property
    def quality(self) -> dict[str, Any]:
        """The JSON's "quality" object (docs/quality.md)."""

class FitResult:
    """An accepted fit."""

    calibration: Calibration
    verdict: str  # good, acceptable, poor
    reasons: list[str]
    warning: str
    note: str
    outliers: int
    @property
    def hard_iron(self) -> npt.NDArray[np.float64]: ...
    @property
    def soft_iron(self) -> npt.NDArray[np.float64]: ...
    @property
    def field_strength(self) -> float: ...
    @property
    def model(self) -> str: ...
    @property
    def method(self) -> str: ...
    @property
    def quality(self) -> dict[str, Any]: ...
    def apply(self, samples: ArrayN3) -> npt.NDArray[np.float64]: ...
    def to_json(self, pretty: bool = True) -> str: ...
    def save(self, path: str) -> None: ...

def fit(
    samples: ArrayN3,
    method: str = "ml",  # ml, ellipsoid, ellipsoid-rls, sphere-newton, minmax
    model: str = "auto",  # auto, offset, diagonal, full, offset-2d (ml)
    robust: str = "auto",  # auto, none, huber, cauchy (ml)
    field_strength: Optional[float] = None,  # rescale W so |m_cal| = F
    *,
    sensor: str = "mag",  # mag or accel
    dip: Optional[float] = None,  # degrees, for the predicted heading error (default 60)
    max_iterations: int = 0,  # 0: the method's default
    tolerance: float = 0.0,  # 0: 1e-10 (normalised units)
    forgetting_factor: float = 1.0,  # ellipsoid-rls, (0, 1]
    fix_radius: bool = False,  # sphere-newton, needs field_strength
    tasks: int = 0,  # chunks per ml pass; 0 = one per hardware thread (the CLI's count)
    name: str = "<array>",  # input.file in the record
    columns: Sequence[str] = ("x", "y", "z"),  # input.columns in the record
    first_row: int = 1,  # 1-based row of samples[0], for the outlier row ranges
    units: Optional[str] = None,  # the record's "units" (read()'s: gauss, mG, uT), or omitted
    frame: Optional[str] = None,  # the record's "frame" (read()'s: sensor, ardupilot-body, ...)
) -> FitResult: ...

class ReadResult(TypedDict):
    mag: npt.NDArray[np.float64]  # (N, 3), the file's units, after axes
    accel: Optional[npt.NDArray[np.float64]]  # (N, 3) or None
    lines: npt.NDArray[np.uint64]  # 1-based line of each row (a log's: the sample number)
    columns: Tuple[str, str, str]
    accel_columns: Optional[Tuple[str, str, str]]
    format: str  # "csv", "ulog", "dataflash" or "serial" (detected by content)
    units: Optional[str]  # "gauss" (ULog), "mG" (DataFlash), "uT" (captures); None: not said
    frame: Optional[str]  # "sensor", "px4-body", "ardupilot-body"; None: not said
    source: Optional[str]  # a log's series, e.g. "sensor_mag[0]", "MAG[0]"; None for text
    warnings: List[str]  # a log reader's warnings (corrected data, a truncated log)
    bad_rows_skipped: int

def read(
    path: str,
    *,
    columns: str = "",
    axes: str = "",
    accel_columns: str = "",
    skip_bad_rows: bool = False,
    topic: str = "",  # a log's topic or message: sensor_mag, vehicle_magnetometer, MAG (--topic)
    instance: Optional[int] = None,  # its instance (ULog multi_id, DataFlash I) (--instance)
    autopilot_corrected: bool = False,  # DataFlash MAG as logged (--autopilot-corrected)
) -> ReadResult: ...

class HeadingResult(TypedDict):
    heading_deg: npt.NDArray[np.float64]  # magnetic, clockwise from north, [0, 360)
    pitch_deg: npt.NDArray[np.float64]  # NaN without accel
    roll_deg: npt.NDArray[np.float64]
    dip_deg: npt.NDArray[np.float64]
    reliable: npt.NDArray[np.bool_]
    true_heading_deg: Optional[npt.NDArray[np.float64]]

def heading(
    mag: ArrayN3,
    accel: Optional[ArrayN3],
    calibration: Calibration,
    declination: Optional[float] = None,  # degrees, east positive
    frame: str = "ned",  # ned or enu
    *,
    mag_axes: str = "",
    accel_axes: str = "",
    tilt: str = "standard",  # standard or seed
) -> HeadingResult: ...

class FieldResult(TypedDict):
    x_nt: float  # north
    y_nt: float  # east
    z_nt: float  # down
    h_nt: float
    f_nt: float
    declination_deg: float
    inclination_deg: float
    grid_variation_deg: float
    model: str
    year: float

def field(
    lat: float,  # geodetic degrees, north positive
    lon: float,  # degrees, east positive
    alt_km: float,  # km above the WGS-84 ellipsoid
    date: Union[str, float, datetime.date],
    model: str = "wmm2025",  # wmm2025, wmm2020, igrf14
) -> FieldResult: ...

class SimulationResult(TypedDict):
    mag: npt.NDArray[np.float64]
    accel: npt.NDArray[np.float64]
    heading_deg: npt.NDArray[np.float64]
    pitch_deg: npt.NDArray[np.float64]
    roll_deg: npt.NDArray[np.float64]
    outlier: npt.NDArray[np.bool_]
    truth: Calibration

def simulate(
    *,
    samples: int = 1000,
    seed: int = 1,
    motion: str = "tumble",  # tumble, figure8, cap, planar
    cap_deg: float = 45.0,
    field_strength: float = 50.0,
    dip: float = 60.0,
    noise_percent: float = 1.0,
    accel_noise: float = 0.02,
    hard_iron: Optional[ArrayN3] = None,
    offset_ratio: float = 3.0,
    soft_iron: Optional[ArrayN3] = None,
    soft_iron_ratio: float = 1.5,
    outliers_percent: float = 0.0,
    outlier_burst: int = 20,
    outlier_scale: float = 5.0,
) -> SimulationResult: ...
