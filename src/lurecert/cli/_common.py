"""Shared CLI plumbing: exit codes and one-line error reporting."""

from __future__ import annotations

import json
import re
import sys
from collections.abc import Callable
from functools import wraps
from pathlib import Path
from typing import Any, NoReturn, TypeVar

import typer

from lurecert.errors import LurecertError

EXIT_OK = 0
EXIT_ERROR = 1
EXIT_USAGE = 2
EXIT_NOT_CERTIFIED = 3
#: Interrupted (Ctrl-C): 128 + SIGINT, as shells report it.
EXIT_INTERRUPTED = 130

F = TypeVar("F", bound=Callable[..., Any])


_NUMPY_SCALAR = re.compile(r"\bnp\.(?:float|int|uint|complex|bool)\w*\(([^()]*)\)")
_ERRNO = re.compile(r"\[Errno -?\d+\]\s*")


def one_line(message: object) -> str:
    """``message`` as one line, without Python internals (``np.float64(...)``, ``[Errno 17]``)."""
    text = _NUMPY_SCALAR.sub(r"\1", str(message))
    return " ".join(_ERRNO.sub("", text).split())


def error_line(message: object) -> None:
    """Print ``lurecert: error: <message>`` as one line on stderr."""
    print(f"lurecert: error: {one_line(message)}", file=sys.stderr)


def fail(message: str, code: int = EXIT_ERROR) -> NoReturn:
    """Print one line ``lurecert: error: ...`` on stderr and exit."""
    error_line(message)
    raise typer.Exit(code)


def os_error_text(exc: OSError) -> str:
    """``<file>: <what went wrong>`` for an operating-system error, without its class name."""
    what = (exc.strerror or str(exc) or "input/output error").lower()
    names = [str(f) for f in (exc.filename, exc.filename2) if f is not None]
    return f"{' -> '.join(names)}: {what}" if names else what


def output_file(option: str, path: Path | None) -> Path | None:
    """Refuse an output file whose directory does not exist (or that is a directory).

    Only ``--out DIR`` options create directories; a file option never does, so a typo
    in a path is an error instead of a new directory tree.
    """
    if path is None:
        return None
    parent = path.parent
    if not parent.exists():
        fail(f"{option} {path}: directory {str(parent)!r} does not exist")
    if not parent.is_dir():
        fail(f"{option} {path}: {str(parent)!r} is not a directory")
    if path.is_dir():
        fail(f"{option} {path}: is a directory, expected a file name")
    return path


def guarded(func: F) -> F:
    """Turn every lurecert error into one stderr line and exit code 1, never a traceback."""

    @wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except (typer.Exit, typer.Abort, SystemExit, typer.TyperException):
            raise  # typer reports usage errors itself, with exit code 2
        except KeyboardInterrupt:
            # typer would turn it into a silent exit 130; say so (outputs are atomic, so
            # nothing half-written is left behind)
            fail("interrupted", EXIT_INTERRUPTED)
        except LurecertError as exc:
            fail(str(exc))
        except OSError as exc:
            fail(os_error_text(exc))
        except ValueError as exc:  # lurecert's input errors name their argument
            fail(str(exc))
        except Exception as exc:  # noqa: BLE001 - a bug must still not print a traceback
            fail(f"internal error ({str(exc) or 'no message'}); please report it with the "
                 "command line")

    return wrapper  # type: ignore[return-value]


def print_json(doc: Any) -> None:
    sys.stdout.write(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    sys.stdout.flush()
