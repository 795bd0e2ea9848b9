"""``radarfly serve [SCENARIO] [--host 127.0.0.1] [--port 8765] [--out DIR]``: the interactive planner page.

Starts a local web server (Starlette on uvicorn, :mod:`radarfly.serve`) on ``--host`` (localhost by default)
and prints the page's URL; it opens nothing by itself. It reads the scenario's folder and writes exports
into ``--out`` (default ``out/serve``), nothing else. ``--port 0`` picks a free port (the URL printed says
which). Ctrl-C stops it: running flights are cancelled, no process is left.
"""

from __future__ import annotations

import argparse
import socket
import sys
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING

from radarfly.errors import RadarflyError

if TYPE_CHECKING:
    import uvicorn


class ServeError(RadarflyError):
    """The server cannot start (the port is taken, the extra is missing)."""


def _server(config: uvicorn.Config, on_exit: Callable[[], None]) -> uvicorn.Server:
    """A uvicorn server that first tells the application it is stopping (its event streams end at once)."""
    import uvicorn

    class Server(uvicorn.Server):
        def handle_exit(self, sig: int, frame: FrameType | None) -> None:
            on_exit()
            super().handle_exit(sig, frame)

    return Server(config)


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``serve`` parser."""
    p = sub.add_parser("serve", help="the interactive planner page: a local web server; prints its URL")
    p.add_argument(
        "scenario", nargs="?", default=None, help="scenario TOML file (default: scenarios/ridge.toml)"
    )
    p.add_argument(
        "--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1: this machine)"
    )
    p.add_argument("--port", type=int, default=8765, help="port (default 8765; 0: a free one)")
    p.add_argument("--out", default=None, help="folder the exports are written into (default out/serve)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Load the scenario, bind the port, print the URL and serve until Ctrl-C; 0 on a clean stop."""
    try:
        import uvicorn

        from radarfly.serve import make_app
    except ImportError as exc:
        raise ServeError(
            f"radarfly serve needs the 'serve' extra (pip install radarfly[serve]): {exc}"
        ) from None
    if not 0 <= int(args.port) <= 65535:
        raise ServeError(f"--port must be in 0..65535, got {args.port}")
    scenario = None if args.scenario is None else Path(args.scenario)
    out = Path(args.out) if args.out else Path("out") / "serve"
    app = make_app(scenario, out)  # loads and validates the scenario, builds its tables
    family = socket.AF_INET6 if ":" in args.host else socket.AF_INET
    # proto IPPROTO_TCP: asyncio sets TCP_NODELAY only on such sockets (else each small response waits for
    # the client's delayed ACK, ~40 ms)
    sock = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((args.host, int(args.port)))
        sock.listen(128)  # connections made once the URL is printed wait for the server
    except OSError as exc:
        sock.close()
        raise ServeError(f"cannot listen on {args.host}:{args.port}: {exc.strerror or exc}") from None
    port = sock.getsockname()[1]
    shown = f"[{args.host}]" if family == socket.AF_INET6 else args.host
    print(f"radarfly serve: http://{shown}:{port}/  (Ctrl-C stops)", flush=True)
    config = uvicorn.Config(app, log_level="warning", timeout_graceful_shutdown=2, lifespan="on")
    server = _server(config, app.state.planner.stop)
    try:
        server.run(sockets=[sock])
    finally:
        sock.close()
    print("radarfly serve: stopped", file=sys.stderr, flush=True)
    return 0
