"""``radarfly serve``: the mission on a page, an interactive planner in the browser.

A local web server (Starlette on uvicorn, :mod:`radarfly.serve.app`) serving one page and a small JSON API:
the terrain's top view, each radar's visible coverage at an altitude the page picks, the exposure field,
start, goal and radars to drag and edit, plan, fly, a 3-D view, a timeline, export and save. The page's
script and style ship in the package (``radarfly/serve/static``); plotly.js comes from the installed
``plotly`` package. See docs/guide/serve.md.
"""

from __future__ import annotations

from radarfly.serve.app import make_app

__all__ = ["make_app"]
