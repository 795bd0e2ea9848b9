"""The planner page's web application: one page, its scripts, and a small JSON API (Starlette).

Routes (every ``POST`` takes a JSON body carrying the page's whole scenario, ``{"scenario": {...}, ...}``;
docs/guide/serve.md lists their fields):

* ``GET /`` the page; ``GET /static/<file>`` its script and style, and ``plotly.min.js`` from the installed
  ``plotly`` package (nothing from the network);
* ``GET /api/initial`` the scenario the server was started with (or ``scenarios/ridge.toml``'s world);
* ``POST /api/validate`` the scenario validated by its schema (422 with ``{"error": {"field", "message"}}``);
* ``POST /api/view`` the layers at one altitude and time: the terrain picture (on request), the coverage
  slice, the exposure field, where each radar is and whether it is on;
* ``POST /api/plan`` the take-off plan and what the page shows of it (:mod:`radarfly.serve.planning`);
* ``POST /api/fly`` starts a flight (its id); ``GET /api/fly/<id>/events`` its progress as server-sent
  events, ending with its result; ``POST /api/fly/<id>/cancel``;
* ``POST /api/scene`` the 3-D view (plotly figure JSON, the report's traces);
* ``POST /api/export`` the route as ``.plan`` / WPL / KML / GeoJSON (also written into the output folder);
  ``POST /api/save`` the scenario as TOML; ``POST /api/load`` a TOML document validated into a scenario.

A body over :data:`MAX_BODY_BYTES` is refused (413) before it is read whole; a failure answers with its
one-line reason (``{"error": {"message": ...}}``).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import threading
import time
from collections import OrderedDict
from collections.abc import AsyncIterator, Callable
from contextlib import AbstractAsyncContextManager
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.responses import FileResponse, HTMLResponse, JSONResponse, Response, StreamingResponse
from starlette.routing import Route

from radarfly.errors import PlanningError, RadarflyError, ScenarioError
from radarfly.serve.flights import FlightJobs
from radarfly.serve.planning import PlanCache, export_route, plan_summary, prepare
from radarfly.serve.scenarios import (
    Folders,
    WorldCache,
    content_key,
    parse_scenario,
    parse_toml,
    scenario_json,
    scenario_toml,
    world_key,
)

if TYPE_CHECKING:
    from radarfly.pipeline import PreparedMission
    from radarfly.scenario import Scenario

#: Largest request body, bytes (a scenario of a few hundred radars is ~100 kB).
MAX_BODY_BYTES = 1_000_000
#: The page's files in the package.
STATIC_FILES = {"app.js": "text/javascript", "app.css": "text/css", "index.html": "text/html"}
#: Controllers the page offers.
CONTROLLERS = ("lpv-mpc-itasmc", "pid", "lqr")
#: Validated scenarios kept by content (a slider's requests carry the same scenario each time).
PARSED_CACHE_SIZE = 32
#: Seconds between two progress events of a flight.
EVENT_PERIOD_S = 0.25


class RequestError(Exception):
    """A request the API refuses (status and one-line message)."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status


def plotly_js() -> Path:
    """plotly.js as the installed ``plotly`` package ships it."""
    try:
        import plotly
    except ImportError as exc:
        raise RequestError(404, "the 3-D view needs plotly (pip install radarfly[report])") from exc
    return Path(plotly.__file__).parent / "package_data" / "plotly.min.js"


def _error(status: int, message: str, field: str | None = None) -> JSONResponse:
    err: dict[str, Any] = {"message": message}
    if field is not None:
        err["field"] = field
    return JSONResponse({"error": err}, status_code=status)


async def read_json(request: Request) -> dict[str, Any]:
    """The request's JSON object, at most :data:`MAX_BODY_BYTES` (RequestError 413 / 400 otherwise)."""
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > MAX_BODY_BYTES:
        raise RequestError(413, f"request of {int(declared):,} bytes; at most {MAX_BODY_BYTES:,}")
    body = bytearray()
    async for chunk in request.stream():
        body += chunk
        if len(body) > MAX_BODY_BYTES:
            raise RequestError(413, f"request over {MAX_BODY_BYTES:,} bytes")
    try:
        data = json.loads(body or b"{}")
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RequestError(400, f"not a JSON body ({exc})") from None
    if not isinstance(data, dict):
        raise RequestError(400, "the body must be a JSON object")
    return data


class PlannerApp:
    """The server's state: its folders, the initial scenario, the world and plan caches, the flights."""

    def __init__(self, scenario: Path | None, out_dir: Path) -> None:
        from radarfly.scenario import load_scenario

        if scenario is None:  # a source checkout's ridge
            scenario = Path(__file__).resolve().parents[3] / "scenarios" / "ridge.toml"
            if not scenario.is_file():
                raise ScenarioError(
                    "<file>", "no scenario given and no scenarios/ridge.toml beside the package"
                )
        self.initial = load_scenario(scenario)
        self.folders = Folders(scenario.parent, out_dir)
        self.worlds = WorldCache()
        self.plans = PlanCache()
        self.flights = FlightJobs()
        self.terrains: dict[str, Any] = {}
        self.stopping = False
        self._page_html: str | None = None  # the page never changes while the server runs: built once
        self._parsed: OrderedDict[str, Scenario] = OrderedDict()
        self._parsed_lock = threading.Lock()

    def stop(self) -> None:
        """The server is stopping: end the event streams and cancel the flights (without waiting)."""
        self.stopping = True
        self.flights.cancel_all(wait=False)

    def warm(self) -> None:
        """Build the initial scenario's world, its tables and its terrain picture before the first request."""
        from radarfly.serve.layers import grid_ground, terrain_picture

        world = self.worlds.get(self.initial)
        grid_ground(world)
        self.terrains = {world_key(self.initial): terrain_picture(world, self.initial)}
        self._page_html = self._page()

    # ---- helpers ------------------------------------------------------------------------------------

    def scenario(self, data: dict[str, Any]) -> Scenario:
        """The request's scenario, validated (ScenarioError naming the field); the last few are kept."""
        if "scenario" not in data:
            raise ScenarioError("<root>", "the request carries no scenario")
        key = content_key(data["scenario"])
        with self._parsed_lock:
            if key in self._parsed:
                self._parsed.move_to_end(key)
                return self._parsed[key]
        scn = parse_scenario(data["scenario"], self.folders)  # a scenario is not changed once validated
        with self._parsed_lock:
            self._parsed[key] = scn
            while len(self._parsed) > PARSED_CACHE_SIZE:
                self._parsed.popitem(last=False)
        return scn

    @staticmethod
    def seed(data: dict[str, Any], scn: Scenario) -> int:
        """The request's planner seed (default: the scenario's)."""
        seed = data.get("seed", scn.seed)
        if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**63:
            raise ScenarioError("seed", f"must be an integer >= 0 (got {seed!r})")
        return seed

    # ---- routes -------------------------------------------------------------------------------------

    async def index(self, request: Request) -> Response:
        """The page, with its style, its script and the initial scenario and layers inlined.

        One response holds everything the first paint needs: no further round trip before it.
        """
        if self._page_html is None:
            self._page_html = await run_in_threadpool(self._page)
        return HTMLResponse(self._page_html, headers={"Cache-Control": "no-cache"})

    def _page(self) -> str:
        files = resources.files("radarfly.serve").joinpath("static")
        initial = self._initial()
        bounds = self.initial.world.bounds
        altitude = float(round(0.75 * (bounds[2][0] + bounds[2][1])))
        initial["view"] = self._view(
            {"scenario": initial["scenario"], "altitude": altitude, "mode": "z", "terrain": True}
        )
        data = json.dumps(initial).replace("</", "<\\/")  # no "</script>" inside the script element
        html = files.joinpath("index.html").read_text()
        html = html.replace("/*APP_CSS*/", files.joinpath("app.css").read_text())
        html = html.replace("/*INITIAL*/", data)
        return html.replace("/*APP_JS*/", files.joinpath("app.js").read_text())

    def static_file(self, name: str) -> Response:
        """One of the page's files from the package."""
        text = resources.files("radarfly.serve").joinpath("static", name).read_text()
        return Response(text, media_type=STATIC_FILES[name], headers={"Cache-Control": "no-cache"})

    async def static(self, request: Request) -> Response:
        """The page's script, style, or plotly.js from the plotly package."""
        name = request.path_params["name"]
        if name == "plotly.min.js":
            return FileResponse(plotly_js(), media_type="text/javascript")
        if name not in STATIC_FILES:
            raise RequestError(404, f"no file {name!r}")
        return self.static_file(name)

    def _initial(self) -> dict[str, Any]:
        return {
            "scenario": scenario_json(self.initial),
            "source": Path(self.initial.source or "").name,
            "controllers": list(CONTROLLERS),
        }

    async def initial_scenario(self, request: Request) -> Response:
        """The scenario the server was started with and the controllers offered."""
        return JSONResponse(self._initial())

    async def validate(self, request: Request) -> Response:
        """The scenario validated by its schema (422 naming the field otherwise)."""
        data = await read_json(request)
        scn = await run_in_threadpool(self.scenario, data)
        return JSONResponse({"scenario": scenario_json(scn)})

    def _view(self, data: dict[str, Any]) -> dict[str, Any]:
        from radarfly.serve.layers import coverage_layer, exposure_layer, radars_at, terrain_picture

        scn = self.scenario(data)
        world = self.worlds.get(scn)
        altitude = float(data.get("altitude", 0.5 * sum(world.bounds[2])))
        mode = str(data.get("mode", "z"))
        t = data.get("t")
        t = None if t is None else float(t)
        layers = data.get("layers", ["coverage"])
        out: dict[str, Any] = {"bounds": world.bounds.tolist(), "altitude": altitude, "mode": mode, "t": t}
        if data.get("terrain"):
            key = world_key(scn)
            if key not in self.terrains:
                self.terrains = {key: terrain_picture(world, scn)}  # the last terrain drawn
            out["terrain"] = self.terrains[key]
        if "coverage" in layers:
            out["coverage"] = coverage_layer(world, altitude, mode, t)
        if "exposure" in layers:
            out["exposure"] = exposure_layer(world, altitude, mode, t)
        out["radars"] = radars_at(world, 0.0 if t is None else t)
        return out

    async def view(self, request: Request) -> Response:
        """The layers at one altitude and time (:meth:`_view`)."""
        data = await read_json(request)
        return JSONResponse(await run_in_threadpool(self._view, data))

    def _prepare(self, data: dict[str, Any]) -> PreparedMission:
        scn = self.scenario(data)
        return prepare(scn, self.seed(data, scn), self.worlds.get(scn), self.plans)

    async def plan(self, request: Request) -> Response:
        """Plan (or reuse the cached plan) and summarise it."""
        data = await read_json(request)

        def planned() -> dict[str, Any]:
            t0 = time.perf_counter()
            out = plan_summary(self._prepare(data))
            out["server_s"] = time.perf_counter() - t0  # validation, plan (or the cached one), summary
            return out

        return JSONResponse(await run_in_threadpool(planned))

    async def fly(self, request: Request) -> Response:
        """Start a flight of the page's plan; its id."""
        data = await read_json(request)
        controller = str(data.get("controller", "lpv-mpc-itasmc"))
        if controller not in CONTROLLERS:
            raise RequestError(400, f"unknown controller {controller!r}; one of {', '.join(CONTROLLERS)}")
        prep = await run_in_threadpool(self._prepare, data)
        try:
            job = self.flights.start(prep, controller)
        except RuntimeError as exc:
            raise RequestError(429, str(exc)) from None
        return JSONResponse({"id": job.id, "duration": job.duration})

    async def fly_events(self, request: Request) -> Response:
        """The flight's progress as server-sent events, ending with an ``end`` event."""
        job = self.flights.get(request.path_params["job"])
        if job is None:
            raise RequestError(404, "no such flight")

        async def events() -> AsyncIterator[str]:
            while True:
                status = job.status()
                final = status["state"] != "running"
                yield f"event: {'end' if final else 'progress'}\ndata: {json.dumps(status)}\n\n"
                if final or self.stopping or await request.is_disconnected():
                    return
                await asyncio.sleep(EVENT_PERIOD_S)

        return StreamingResponse(
            events(), media_type="text/event-stream", headers={"Cache-Control": "no-cache"}
        )

    async def fly_cancel(self, request: Request) -> Response:
        """Ask a flight to stop."""
        job = self.flights.get(request.path_params["job"])
        if job is None:
            raise RequestError(404, "no such flight")
        job.cancel()
        return JSONResponse({"id": job.id, "state": "cancelling"})

    def _scene(self, data: dict[str, Any]) -> str:
        from radarfly.serve.scene import scene_json

        scn = self.scenario(data)
        world = self.worlds.get(scn)
        route = data.get("route")
        track = data.get("track")
        return scene_json(world, scn, route, track)

    async def scene(self, request: Request) -> Response:
        """The 3-D view's plotly figure."""
        data = await read_json(request)
        return Response(await run_in_threadpool(self._scene, data), media_type="application/json")

    def _export(self, data: dict[str, Any]) -> tuple[bytes, str]:
        fmt = str(data.get("format", "plan"))
        path = export_route(self._prepare(data), fmt, self.folders.out_dir)
        return path.read_bytes(), path.name

    async def export(self, request: Request) -> Response:
        """The planned route as a file (the ``radarfly export`` writers)."""
        data = await read_json(request)
        body, name = await run_in_threadpool(self._export, data)
        return Response(
            body,
            media_type="application/octet-stream",
            headers={"Content-Disposition": f'attachment; filename="{name}"'},
        )

    async def save(self, request: Request) -> Response:
        """The scenario as a TOML download."""
        data = await read_json(request)
        scn = await run_in_threadpool(self.scenario, data)
        return Response(
            scenario_toml(scn),
            media_type="application/toml",
            headers={"Content-Disposition": f'attachment; filename="{scn.name}.toml"'},
        )

    async def load(self, request: Request) -> Response:
        """An uploaded TOML document validated into a scenario."""
        data = await read_json(request)
        text = data.get("toml")
        if not isinstance(text, str):
            raise RequestError(400, "the body needs a 'toml' text")
        scn = await run_in_threadpool(parse_toml, text, self.folders)
        return JSONResponse({"scenario": scenario_json(scn)})


async def _request_error(request: Request, exc: Exception) -> Response:
    assert isinstance(exc, RequestError)
    return _error(exc.status, str(exc))


async def _scenario_error(request: Request, exc: Exception) -> Response:
    assert isinstance(exc, ScenarioError)
    return _error(422, str(exc), exc.field)


async def _failure(request: Request, exc: Exception) -> Response:
    if isinstance(exc, PlanningError):
        return _error(409, f"planning failed: {exc}".splitlines()[0])
    if isinstance(exc, RadarflyError | ValueError):
        return _error(409, str(exc).splitlines()[0])
    return _error(500, f"{type(exc).__name__}: {exc}".splitlines()[0])


def _lifespan(state: PlannerApp) -> Callable[[Starlette], AbstractAsyncContextManager[None]]:
    @contextlib.asynccontextmanager
    async def lifespan(app: Starlette) -> AsyncIterator[None]:
        yield
        state.flights.cancel_all()  # the server stops: no flight thread outlives it

    return lifespan


def make_app(scenario: Path | None = None, out_dir: Path | None = None, *, warm: bool = True) -> Starlette:
    """The planner page's application for ``scenario`` (None: ridge), writing into ``out_dir``."""
    state = PlannerApp(scenario, out_dir if out_dir is not None else Path("out") / "serve")
    if warm:
        state.warm()
    routes = [
        Route("/", state.index),
        Route("/static/{name}", state.static),
        Route("/favicon.ico", lambda request: Response(status_code=204)),
        Route("/api/initial", state.initial_scenario),
        Route("/api/validate", state.validate, methods=["POST"]),
        Route("/api/view", state.view, methods=["POST"]),
        Route("/api/plan", state.plan, methods=["POST"]),
        Route("/api/fly", state.fly, methods=["POST"]),
        Route("/api/fly/{job}/events", state.fly_events),
        Route("/api/fly/{job}/cancel", state.fly_cancel, methods=["POST"]),
        Route("/api/scene", state.scene, methods=["POST"]),
        Route("/api/export", state.export, methods=["POST"]),
        Route("/api/save", state.save, methods=["POST"]),
        Route("/api/load", state.load, methods=["POST"]),
    ]
    app = Starlette(
        routes=routes,
        exception_handlers={
            RequestError: _request_error,
            ScenarioError: _scenario_error,
            RadarflyError: _failure,
            ValueError: _failure,
            Exception: _failure,
        },
        lifespan=_lifespan(state),
    )
    app.state.planner = state
    return app


__all__ = ["MAX_BODY_BYTES", "PlannerApp", "RequestError", "make_app"]
