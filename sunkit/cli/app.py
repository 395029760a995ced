"""The ``sunkit`` application object and what every command shares: error guard, options, enums.

Each command is a thin wrapper around a library function; errors of the :class:`SunkitError` family
become one line on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import functools
import logging
from enum import StrEnum
from typing import Annotated

import typer

from sunkit.errors import SunkitError

app = typer.Typer(
    name="sunkit",
    help="Non-contact phenotyping of sunflower heads from RGB-D captures.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
dataset_app = typer.Typer(help="Dataset cards: build and verify datasets.", no_args_is_help=True)
app.add_typer(dataset_app, name="dataset")

log = logging.getLogger("sunkit")


class MaskSource(StrEnum):
    labels = "labels"
    model = "model"


class Fuse(StrEnum):
    front = "front"
    mean = "mean"
    max = "max"


def _fail(message: str, code: int = 2) -> None:
    typer.echo(f"sunkit: error: {message}", err=True)
    raise typer.Exit(code)


def guarded(fn):
    """Turn sunkit errors into one stderr line and exit status 2; so too a file system error (a full
    disk, an unwritable folder), as one line naming the path."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except SunkitError as e:
            _fail(str(e))
        except OSError as e:
            where = e.filename if e.filename is not None else "a file"
            _fail(f"{where}: {e.strerror or e} (what was written before stays valid; free space or fix the "
                  "folder, then run the same command again, with --resume where it has one)")
        except KeyboardInterrupt:
            _fail("interrupted", code=130)

    return wrapper


Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bars.")]


def _print_version(value: bool) -> None:
    if value:
        from sunkit import __version__

        typer.echo(f"sunkit {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="Debug logging.")] = False,
    version: Annotated[bool, typer.Option("--version", callback=_print_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
) -> None:
    logging.basicConfig(level=logging.DEBUG if verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
