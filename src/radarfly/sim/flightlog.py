"""The flight log (:class:`FlightLog`) and the flight's outcome (:class:`FlightResult`).

The log is the time series at the controller rate (CSV / Parquet); the result holds the log, the metrics
and the status.

Below both the simulator (:mod:`radarfly.sim`, which fills them) and the metrics (:mod:`radarfly.sim.metrics`,
which read a log), so neither imports the other's layer back.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from radarfly.interfaces import TrajectoryLike

_VEC3 = {
    "pos": ("x", "y", "z"),
    "vel": ("x", "y", "z"),
    "euler": ("phi", "theta", "psi"),
    "omega": ("p", "q", "r"),
    "ref_pos": ("x", "y", "z"),
    "ref_vel": ("x", "y", "z"),
    "euler_ref": ("phi", "theta", "psi"),
    "moments": ("u2", "u3", "u4"),
    "motor_speeds": ("w1", "w2", "w3", "w4"),
}
_SCALAR = (
    "t",
    "ref_yaw",
    "thrust",
    "step_time_s",
    "cbf_active",
    "cbf_slack",
    "exposure",
    "detected",
    "radar_margin",
    "terrain_clearance",
)
_BOOL = ("cbf_active", "detected")


@dataclass
class FlightLog:
    """Time series of one flight at the controller rate (SI units, inertial frame, z up).

    Vector fields are (n, 3) (``motor_speeds`` (n, 4)); the others (n,). ``exposure``, ``detected``,
    ``radar_margin`` (min over the radars in line of sight, m) and ``terrain_clearance`` (m) are computed
    vectorised after the flight (+inf margins / zeros without a world).
    """

    dt: float
    """Controller period, s."""
    t: np.ndarray
    """Time of each sample, s."""
    pos: np.ndarray
    """True position, m."""
    vel: np.ndarray
    """True velocity, m/s."""
    euler: np.ndarray
    """True (roll, pitch, yaw), rad."""
    omega: np.ndarray
    """True body rates (p, q, r), rad/s."""
    ref_pos: np.ndarray
    """Reference position, m."""
    ref_vel: np.ndarray
    """Reference velocity, m/s."""
    ref_yaw: np.ndarray
    """Reference yaw, rad."""
    euler_ref: np.ndarray
    """Attitude references the controller produced (roll, pitch, yaw), rad (NaN if it reports none)."""
    thrust: np.ndarray
    """U1 wanted, N."""
    moments: np.ndarray
    """(U2, U3, U4) wanted, N m."""
    motor_speeds: np.ndarray
    """Motor speeds commanded (after mixing and clamping), rad/s."""
    step_time_s: np.ndarray
    """Wall time of each ``ctrl.step``, s."""
    cbf_active: np.ndarray
    """The CBF filter changed v at this step."""
    cbf_slack: np.ndarray
    """CBF slack (0 when inactive / no filter)."""
    exposure: np.ndarray
    """Radar exposure (probability some radar detects), in [0, 1]."""
    detected: np.ndarray
    """``world.detected(pos)``."""
    radar_margin: np.ndarray
    """Smallest ``|p - antenna| - R`` over the radars in line of sight, m (+inf: none)."""
    terrain_clearance: np.ndarray
    """Height above the terrain, m (+inf without a world)."""

    @classmethod
    def empty(cls, n: int, dt: float) -> FlightLog:
        """Allocate a log with room for ``n`` samples (filled by the simulator, then :meth:`truncated`)."""
        arrays: dict[str, np.ndarray] = {}
        for name, comps in _VEC3.items():
            arrays[name] = np.full((n, len(comps)), np.nan)
        for name in _SCALAR:
            arrays[name] = np.zeros(n, bool) if name in _BOOL else np.zeros(n)
        arrays["radar_margin"][:] = np.inf
        arrays["terrain_clearance"][:] = np.inf
        return cls(dt=float(dt), **arrays)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def truncated(self, n: int) -> FlightLog:
        """Return the first ``n`` samples (copies)."""
        arrays = {name: getattr(self, name)[:n].copy() for name in (*_VEC3, *_SCALAR)}
        return FlightLog(dt=self.dt, **arrays)

    def columns(self) -> dict[str, np.ndarray]:
        """Return flat named columns (``pos_x``, ``euler_phi``, ``motor_speeds_w1``...) for CSV / Parquet."""
        cols: dict[str, np.ndarray] = {"t": self.t}
        for name, comps in _VEC3.items():
            arr = getattr(self, name)
            for i, c in enumerate(comps):
                cols[f"{name}_{c}"] = arr[:, i]
        for name in _SCALAR[1:]:
            cols[name] = getattr(self, name)
        return cols

    @classmethod
    def from_columns(cls, cols: dict[str, np.ndarray], dt: float | None = None) -> FlightLog:
        """Inverse of :meth:`columns`."""
        arrays: dict[str, np.ndarray] = {}
        for name, comps in _VEC3.items():
            arrays[name] = np.column_stack([np.asarray(cols[f"{name}_{c}"], float) for c in comps])
        for name in _SCALAR:
            v = np.asarray(cols[name])
            arrays[name] = v.astype(bool) if name in _BOOL else v.astype(float)
        t = arrays["t"]
        if dt is None:
            dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
        return cls(dt=float(dt), **arrays)

    def save(self, path: str | Path, extra: dict[str, np.ndarray] | None = None) -> Path:
        """Write the log by suffix: ``.csv`` or ``.parquet``.

        CSV: a ``# dt = ...`` comment line, a header of column names, then the rows; Parquet: dt in the schema
        metadata. ``extra``: more columns of one value per sample after the log's own (e.g. the
        geographic ``lat_deg``, ``lon_deg``, ``alt_amsl_m`` of radarfly.export.flight); :meth:`load`
        ignores them.
        """
        p = Path(path)
        cols = self.columns()
        for name, values in (extra or {}).items():
            if name in cols or np.shape(values) != (len(self),):
                raise ValueError(f"extra log column {name!r}: a new name with {len(self)} values")
            cols[name] = np.asarray(values)
        if p.suffix == ".csv":
            names = list(cols)
            data = (
                np.column_stack([np.asarray(cols[k], float) for k in names])
                if len(self)
                else np.zeros((0, len(names)))
            )
            with p.open("w") as fh:
                fh.write(f"# radarfly flight log; dt = {self.dt!r}\n")
                fh.write(",".join(names) + "\n")
                np.savetxt(fh, data, delimiter=",", fmt="%.17g")
        elif p.suffix == ".parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            table = pa.table({k: np.asarray(v) for k, v in cols.items()})
            table = table.replace_schema_metadata({b"radarfly.dt": repr(self.dt).encode()})
            pq.write_table(table, p)
        else:
            raise ValueError(f"unknown log format {p.suffix!r}: use .csv or .parquet")
        return p

    @classmethod
    def load(cls, path: str | Path) -> FlightLog:
        """Read a log written by :meth:`save`."""
        p = Path(path)
        if p.suffix == ".csv":
            with p.open() as fh:
                first = fh.readline()
                header = fh.readline().strip().split(",")
                data = np.loadtxt(fh, delimiter=",", ndmin=2)
            dt = float(first.split("dt =")[1]) if "dt =" in first else None
            if data.size == 0:
                data = np.zeros((0, len(header)))
            return cls.from_columns({k: data[:, i] for i, k in enumerate(header)}, dt)
        if p.suffix == ".parquet":
            import pyarrow.parquet as pq

            table = pq.read_table(p)
            meta = table.schema.metadata or {}
            dt = float(meta[b"radarfly.dt"]) if b"radarfly.dt" in meta else None
            return cls.from_columns({k: table.column(k).to_numpy() for k in table.column_names}, dt)
        raise ValueError(f"unknown log format {p.suffix!r}: use .csv or .parquet")


@dataclass
class FlightResult:
    """Outcome of one flight."""

    log: FlightLog
    """Time series at the controller rate."""
    metrics: dict[str, Any]
    """The metrics by binding name (see :mod:`radarfly.sim.metrics`)."""
    status: str
    """``"ok"`` or the reason the flight stopped."""
    reference: TrajectoryLike
    """The reference trajectory flown (``duration``, ``sample``)."""
    controller: str = ""
    """Name of the controller."""
    info: dict[str, Any] = field(default_factory=dict)
    """Extra facts: plant parameters, rates, the plan (when planned)."""

    @property
    def ok(self) -> bool:
        """True when the flight ran to its end."""
        return self.status == "ok"


__all__ = ["FlightLog", "FlightResult"]
