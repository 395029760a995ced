"""Build the HTML reference of sunkit's public API with pdoc (``make docs``).

Usage::

    .venv/bin/python docs/build.py [--out docs/_build] [--strict]

Every module of the package gets a page, grouped by subpackage; docstrings are read as numpydoc.
The front page is the package docstring of ``sunkit/__init__.py`` (units, frames, shapes). With
``--strict`` any warning pdoc raises while reading a module or a docstring (a broken docstring, a
module that fails to import) is an error: the build stops with exit status 1 and names it.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _resolve_lazy_exports(package: str) -> None:
    """Bind the names a package loads lazily (a module-level ``__getattr__``) so pdoc sees them.

    pdoc reads a module's ``__dict__``; ``sunkit.seg`` keeps ``import sunkit.seg`` light by loading
    its ``__all__`` on first access instead.
    """
    import importlib
    import pkgutil

    root = importlib.import_module(package)
    for info in pkgutil.iter_modules(root.__path__, prefix=f"{package}."):
        if not info.ispkg:
            continue
        mod = importlib.import_module(info.name)
        if "__getattr__" in vars(mod):
            for name in getattr(mod, "__all__", ()):
                setattr(mod, name, getattr(mod, name))


def build(out: Path, *, strict: bool) -> list[str]:
    """Render the docs into ``out``; return the problems: a module that fails to import, and (strict)
    every warning pdoc raised while rendering."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import pdoc
    import pdoc.render

    try:
        _resolve_lazy_exports("sunkit")
    except (ImportError, SyntaxError) as exc:
        return [f"Error importing a sunkit subpackage ({type(exc).__name__}: {exc})"]

    pdoc.render.configure(docformat="numpy", show_source=False, search=True,
                          footer_text="sunkit: measure sunflower heads from RGB-D captures")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            pdoc.pdoc("sunkit", output_directory=out)
        except RuntimeError as exc:  # pdoc's "Error importing <module>": a module that does not import
            cause = f" ({type(exc.__cause__).__name__}: {exc.__cause__})" if exc.__cause__ else ""
            return [f"{exc}{cause}"]
    found = [f"{w.category.__name__}: {w.message}" for w in caught
             if w.filename.startswith(str(Path(pdoc.__file__).parent)) or not issubclass(
                 w.category, (DeprecationWarning, PendingDeprecationWarning))]
    return found if strict else []


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=ROOT / "docs" / "_build")
    p.add_argument("--strict", action="store_true", help="fail on any pdoc warning")
    ns = p.parse_args(argv)
    problems = build(ns.out, strict=ns.strict)
    for line in problems:
        print(f"docs: {line}", file=sys.stderr)
    if problems:
        print(f"docs: {len(problems)} warning(s); the reference was not accepted", file=sys.stderr)
        return 1
    print(f"wrote {ns.out / 'index.html'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
