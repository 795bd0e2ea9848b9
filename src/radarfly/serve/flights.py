"""Flights run for the page: one thread each, progress polled by the page's event stream, cancellable.

A flight is :func:`radarfly.pipeline.fly_prepared` of the page's plan (the cached prepared mission, so it
flies the route the page shows) with the controller and the disturbance section the page chose. Its
``progress(t, duration)`` callback records the simulated time and raises :class:`FlightCancelled` once the
page cancelled it, which ends the closed loop at its next progress call (every 0.1 s of wall time).
Each flight is its own :class:`FlightJob` under a random id: two tabs flying at once share nothing.
"""

from __future__ import annotations

import secrets
import threading
import time
from collections import OrderedDict
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from radarfly.pipeline import PreparedMission
    from radarfly.sim.flightlog import FlightResult

#: Most flights kept (finished ones are dropped first, oldest first).
MAX_JOBS = 16
#: Most points of a flown track sent to the page.
TRACK_POINTS = 2000


class FlightCancelled(Exception):
    """Raised in the flight's progress callback after the page cancelled it."""


class FlightJob:
    """One flight in a thread: its state (``running``, ``done``, ``failed``, ``cancelled``) and progress."""

    def __init__(self, prep: PreparedMission, controller: str) -> None:
        self.id = secrets.token_hex(8)
        self.prep = prep
        self.controller = controller
        self.state = "running"
        self.t_sim = 0.0
        self.duration = float(prep.duration)
        self.started = time.perf_counter()
        self.result: dict[str, Any] | None = None
        self.error: str | None = None
        self._cancel = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"flight-{self.id}", daemon=True)

    def start(self) -> FlightJob:
        """Start the flight's thread; returns the job."""
        self._thread.start()
        return self

    def cancel(self) -> None:
        """Ask the flight to stop at its next progress call."""
        self._cancel.set()

    def join(self, timeout: float | None = None) -> None:
        """Wait for the flight's thread."""
        self._thread.join(timeout)

    def _progress(self, t: float, duration: float) -> None:
        self.t_sim, self.duration = float(t), float(duration)
        if self._cancel.is_set():
            raise FlightCancelled

    def _run(self) -> None:
        from radarfly.pipeline import fly_prepared

        try:
            res = fly_prepared(self.prep, self.controller, progress=self._progress)
            self.result = flight_summary(res)
            self.state = "done"
        except FlightCancelled:
            self.state = "cancelled"
        except Exception as exc:  # noqa: BLE001 - any failure is shown to the page as its one line
            self.error = f"{type(exc).__name__}: {exc}".splitlines()[0]
            self.state = "failed"

    def status(self) -> dict[str, Any]:
        """The job's state for the page (the result once done)."""
        out: dict[str, Any] = {
            "id": self.id,
            "state": self.state,
            "t": self.t_sim,
            "duration": self.duration,
            "wall_s": time.perf_counter() - self.started,
        }
        if self.error is not None:
            out["error"] = self.error
        if self.result is not None:
            out["result"] = self.result
        return out


def flight_summary(result: FlightResult) -> dict[str, Any]:
    """The flown track (decimated), the metrics the page shows and the replans of the flight."""
    log, m = result.log, result.metrics
    n = len(log)
    step = max(1, int(np.ceil(n / TRACK_POINTS)))
    idx = np.unique(np.append(np.arange(0, n, step), n - 1)) if n else np.zeros(0, int)
    pos = np.where(np.isfinite(log.pos[idx]), log.pos[idx], np.nan) if n else np.zeros((0, 3))
    keys = (
        "detected_steps",
        "detection_probability",
        "min_radar_margin_m",
        "min_terrain_clearance_m",
        "rmse_pos_m",
        "flight_time_s",
        "reached_goal",
        "cbf_active_fraction",
    )
    metrics = {k: m.get(k) for k in keys}
    metrics["detection_probability_per_radar"] = list(m.get("detection_probability_per_radar", []))
    replans = [
        {"t": float(e["t"]), "cause": str(e["cause"]), "adopted": bool(e["adopted"])}
        for e in result.info.get("replans", [])
    ]
    return {
        "status": str(result.status),
        "t": np.round(log.t[idx], 3).tolist() if n else [],
        "xyz": [[None if not np.isfinite(v) else round(float(v), 2) for v in p] for p in pos],
        "metrics": {k: (float(v) if isinstance(v, np.floating) else v) for k, v in metrics.items()},
        "replans": replans,
    }


class FlightJobs:
    """The flights of this server by id (at most :data:`MAX_JOBS`, finished ones dropped first)."""

    def __init__(self) -> None:
        self._jobs: OrderedDict[str, FlightJob] = OrderedDict()
        self._lock = threading.Lock()

    def start(self, prep: PreparedMission, controller: str) -> FlightJob:
        """Start a flight; refuses (RuntimeError) when :data:`MAX_JOBS` are still running."""
        with self._lock:
            for jid in [j for j, job in self._jobs.items() if job.state != "running"]:
                if len(self._jobs) < MAX_JOBS:
                    break
                del self._jobs[jid]
            if len(self._jobs) >= MAX_JOBS:
                raise RuntimeError(f"{MAX_JOBS} flights are running; cancel one first")
            job = FlightJob(prep, controller).start()
            self._jobs[job.id] = job
            return job

    def get(self, job_id: str) -> FlightJob | None:
        """The job of that id, if any."""
        with self._lock:
            return self._jobs.get(job_id)

    def cancel_all(self, wait: bool = True) -> None:
        """Cancel every running flight and (``wait``) wait for them briefly (the server's shutdown)."""
        with self._lock:
            jobs = list(self._jobs.values())
        for job in jobs:
            job.cancel()
        for job in jobs if wait else ():
            job.join(timeout=2.0)


__all__ = ["MAX_JOBS", "FlightCancelled", "FlightJob", "FlightJobs", "flight_summary"]
