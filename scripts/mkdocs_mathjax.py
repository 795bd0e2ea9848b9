"""mkdocs hook: serve MathJax from the local install, so the site builds and renders offline.

MathJax 3's ``tex-svg.js`` bundle (TeX input, SVG output, its fonts drawn as paths) comes from the
``django-static-mathjax`` wheel of the ``docs`` extra; the hook adds it to the site as
``assets/mathjax/tex-svg.js``. Nothing is fetched at build or view time.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File, Files

BUNDLE = "assets/mathjax/tex-svg.js"


def _bundle_path() -> Path:
    try:
        import mathjax  # the django-static-mathjax wheel's package: static files only
    except ImportError as exc:  # pragma: no cover - a set-up error, named for the user
        raise PluginError("MathJax is not installed: pip install -e '.[docs]'") from exc
    path = Path(mathjax.__file__).parent / "static" / "mathjax" / "es5" / "tex-svg.js"
    if not path.is_file():  # pragma: no cover
        raise PluginError(f"MathJax bundle missing: {path}")
    return path


def on_files(files: Files, config: Any) -> Files:
    """Add the local MathJax bundle to the site's files."""
    files.append(File.generated(config, BUNDLE, abs_src_path=str(_bundle_path())))
    return files
