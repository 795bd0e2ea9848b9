"""Open a page in Debian's headless chromium (driven by Playwright) and report what a person would see.

Chromium comes from the system (``/usr/bin/chromium``, installed by ``scripts/install-system-packages``,
which ``make test`` runs); Playwright never downloads a browser of its own here. WebGL renders through
SwiftShader (software), so the 3-D view needs no GPU.
"""

from __future__ import annotations

import io
import shutil
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
]


@dataclass
class PageCheck:
    errors: list[str]
    webgl_renderer: str | None
    screenshot: np.ndarray  # (h, w, 3) float in [0, 1]
    requests: list[str]
    traces: list[str] = field(default_factory=list)  # names of the plotly traces drawn in the selector's div
    found: dict[str, int] = field(default_factory=dict)  # extra selector -> number of matching elements


def chromium_path() -> str:
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        raise RuntimeError(
            "chromium is not installed: run scripts/install-system-packages as root (`make test` does it)"
        )
    return path


def open_page(html_path: Path, selector: str = "#scene3d", wait_for: Sequence[str] = ()) -> PageCheck:
    """Load ``html_path`` from disk; wait for the WebGL canvas in ``selector`` and each of ``wait_for``."""
    import matplotlib.image as mpimg
    from playwright.sync_api import sync_playwright

    errors: list[str] = []
    requests: list[str] = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium_path(), args=CHROMIUM_ARGS, headless=True)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("request", lambda r: requests.append(r.url))
            # a report inlines plotly.js (~4.6 MB): parsing it in software takes 5-40 s on 2 loaded cores,
            # past Playwright's 30 s default (measured: the same page 26-42 s at load 6-7)
            page.goto(html_path.resolve().as_uri(), timeout=180_000)
            page.wait_for_selector(f"{selector} canvas", timeout=60_000)
            for extra in wait_for:
                page.wait_for_selector(extra, timeout=60_000)
            page.wait_for_timeout(1500)
            traces = page.evaluate(
                """(sel) => { const d = document.querySelector(sel);
                   return d && d.data ? d.data.map(t => String(t.name || '')) : []; }""",
                selector,
            )
            found = {extra: page.locator(extra).count() for extra in wait_for}
            renderer = page.evaluate(
                """(sel) => { const c = document.querySelector(sel + ' canvas');
                   const g = c && (c.getContext('webgl') || c.getContext('webgl2'));
                   return g ? g.getParameter(g.RENDERER) : null; }""",
                selector,
            )
            png = page.locator(selector).screenshot()
        finally:
            browser.close()
    img = mpimg.imread(io.BytesIO(png))[..., :3]
    return PageCheck(errors, renderer, img, requests, list(traces), found)
