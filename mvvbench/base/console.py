"""What the ``mvvbench`` command prints: quiet libraries, one-line warnings and one-line errors.

:func:`configure` runs once at CLI start-up (and again in every job process a launcher starts):
it lowers the loggers of libraries that announce routine facts at INFO (Lightning's accelerator
lines and its advert, MLflow's database set-up) to WARNING and ignores the one deprecation
warning Lightning's own code triggers in torch. Nothing is silenced wholesale: a library's
warnings and errors still show, in one line each. :func:`one_line` and :func:`is_known` turn the
failures a user can fix (a bad file, a bad config value, a missing capture, an unreachable
tracking server) into ``mvvbench CMD: message``; anything else keeps its traceback.

This module imports nothing heavy: the CLI calls it before it knows what it will load.
"""

from __future__ import annotations

import logging
import os
import re
import sys
import traceback
import warnings
from types import TracebackType

# Loggers that report routine facts at INFO on every fit. Lightning resets the level of its
# package loggers ("lightning.pytorch", ...) to INFO when it is imported, so the leaves that
# actually log are set instead: a leaf's own level wins over its parent's.
QUIET_LOGGERS = (
    "lightning.pytorch.utilities.rank_zero",  # GPU/TPU available, the litlogger tip, "Trainer.fit stopped"
    "lightning.fabric.utilities.rank_zero",
    "lightning_utilities.core.rank_zero",
    "lightning.pytorch.accelerators.cuda",  # LOCAL_RANK: 0 - CUDA_VISIBLE_DEVICES
    "lightning.fabric.utilities.seed",  # Seed set to ...
    "lightning.pytorch.trainer.connectors.checkpoint_connector",  # weights_only defaulting on resume
)
# Lightning's pytree helper still builds torch's deprecated LeafSpec; nothing a user can act on.
_IGNORED_WARNINGS = ((r"`isinstance\(treespec, LeafSpec\)` is deprecated", FutureWarning),)
_MLFLOW_LEVEL_VAR = "MLFLOW_LOGGING_LEVEL"


def configure(*, debug: bool = False) -> None:
    """Quiet the libraries' INFO chatter and print warnings in one line (``debug``: as Python does).

    Idempotent; call it before the libraries log anything (their import does not undo it).
    """
    for name in QUIET_LOGGERS:
        logging.getLogger(name).setLevel(logging.WARNING)
    # MLflow sets its logger's level from this variable when imported ("Creating initial MLflow
    # database tables..."); a user's own setting wins, and job processes inherit it.
    os.environ.setdefault(_MLFLOW_LEVEL_VAR, "WARNING")
    for name, value in MLFLOW_HTTP_DEFAULTS.items():
        os.environ.setdefault(name, value)
    if "mlflow" in sys.modules:
        logging.getLogger("mlflow").setLevel(os.environ[_MLFLOW_LEVEL_VAR].upper())
    for message, category in _IGNORED_WARNINGS:
        warnings.filterwarnings("ignore", message=message, category=category)
    if not debug:
        warnings.showwarning = _show_warning_in_one_line


def _show_warning_in_one_line(
    message: Warning | str, category: type[Warning], filename: str, lineno: int, file: object = None, line: str | None = None
) -> None:
    """``warnings.showwarning`` without the source line: ``warning: <message>`` (and the category
    when it is not a plain UserWarning), on stderr."""
    kind = "" if category is UserWarning else f" ({category.__name__})"
    stream = file if file is not None else sys.stderr
    try:
        print(f"warning: {_flatten(str(message))}{kind}", file=stream)  # type: ignore[call-overload]
    except OSError:  # a closed stream, as warnings' own printer tolerates
        pass


# Exception types whose message says what is wrong and what to do: printed as one line.
_KNOWN_TYPES = frozenset(
    {
        "mvvbench.capture.errors.CaptureError",
        "mvvbench.skeleton.bvh_file.BvhError",
        "mvvbench.report.errors.ReportError",
        "mvvbench.capture.images.ImageHeaderError",
        "mlflow.exceptions.MlflowException",
        "requests.exceptions.ConnectionError",
        "builtins.FileNotFoundError",
        "builtins.NotADirectoryError",
        "builtins.IsADirectoryError",
        "builtins.PermissionError",
        "builtins.ConnectionError",
    }
)
# Config errors: a key that does not exist, a value of the wrong type, a missing group option.
_KNOWN_MODULES = ("omegaconf.", "hydra.")


def is_known(error: BaseException) -> bool:
    """True for a failure the user can fix from its message alone (a bad file, config value, missing
    capture, unreachable server): an error of a known type, or a ``ValueError``/``KeyError`` that
    mvvbench's own code raised (our checks put the offending value in the message)."""
    for cls in type(error).__mro__:
        name = f"{cls.__module__}.{cls.__qualname__}"
        if name in _KNOWN_TYPES or cls.__module__.startswith(_KNOWN_MODULES) and cls is not Exception:
            return True
    if isinstance(error, (ValueError, KeyError)):
        return _raised_in_mvvbench(error.__traceback__)
    return False


def _raised_in_mvvbench(tb: TracebackType | None) -> bool:
    """Whether the innermost frame of ``tb`` is in the mvvbench package."""
    frames = traceback.extract_tb(tb)
    if not frames:
        return False
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # the package, above base/
    return os.path.abspath(frames[-1].filename).startswith(here + os.sep)


def one_line(error: BaseException) -> str:
    """The error's message as one line: Hydra's lists of options and search paths folded in,
    MLflow's JSON wrapping and connection-pool detail dropped."""
    text = str(error.args[0]) if isinstance(error, KeyError) and error.args else str(error)
    options = getattr(error, "options", None)
    if type(error).__name__ == "MissingConfigException" or "Available options" in text or options:
        head = text.split("\n", 1)[0].rstrip(".")
        available = options if options else re.findall(r"^\t(\S+)$", text, flags=re.MULTILINE)
        if available:
            return f"{head}; available: {', '.join(available)}"
        return head
    if type(error).__name__ == "MissingMandatoryValue" and getattr(error, "full_key", None):
        return f"no value for {error.full_key}: give {error.full_key}=... on the command line (--help lists the main ones)"
    text = text.split("\nConfig search path:", 1)[0]
    text = re.sub(r"\n\s*full_key: .*", "", text)  # OmegaConf repeats the key on its own lines
    text = re.sub(r"\n\s*(object_type|reference_type)=.*", "", text)
    if isinstance(error, OSError) and not text.strip() and error.filename:
        text = f"{error.filename}: {error.strerror or 'cannot open'}"
    text = _flatten(text)
    # An error that wraps another names the file once (CaptureError around a BvhError of the same file).
    text = re.sub(r"^(\S+): (\1: )+", r"\1: ", text)
    return text or type(error).__name__


# Schemes of the tracking stores MLflow opens (mlflow.store.db.db_types.DATABASE_ENGINES for the
# databases, optionally with a driver: postgresql+psycopg://).
_TRACKING_SCHEMES = frozenset({"", "file", "http", "https", "databricks", "databricks-uc", "uc", "postgresql", "mysql", "sqlite", "mssql"})
# MLflow's own retry settings (each a timeout of 120 s, then 7 retries with backoff: about 15 min
# against a host that accepts connections and never answers); a user's own setting wins.
MLFLOW_HTTP_DEFAULTS = {"MLFLOW_HTTP_REQUEST_TIMEOUT": "30", "MLFLOW_HTTP_REQUEST_MAX_RETRIES": "2"}
PROBE_TIMEOUT_S = 5.0


class TrackingUnavailable(ConnectionError):
    """The tracking URI names no store MLflow can use, or its server does not answer."""


def require_reachable(tracking_uri: str, *, timeout_s: float = PROBE_TIMEOUT_S) -> None:
    """Raise :class:`TrackingUnavailable` (one line naming the URI) at once when ``tracking_uri``
    has a scheme MLflow has no store for, or is an ``http(s)://`` server that does not answer
    MLflow's ``GET /health`` within ``timeout_s`` (MLflow itself retries for minutes first).

    The probe is one request with no retries; any answer but 200 (or 401/403: a server behind
    authentication, which MLflow's own requests then pass) counts as no MLflow server there.
    """
    from urllib.parse import urlparse

    parsed = urlparse(str(tracking_uri))
    if parsed.scheme.split("+", 1)[0] not in _TRACKING_SCHEMES:
        raise TrackingUnavailable(
            f"tracking_uri={tracking_uri}: MLflow has no store for the scheme {parsed.scheme!r}; use sqlite:///PATH, "
            "a folder, http(s)://HOST:PORT or postgresql://... (or set MLFLOW_TRACKING_URI)"
        )
    if parsed.scheme not in ("http", "https"):
        return
    import requests

    start = f"start it (`mlflow server --host {parsed.hostname} --port {parsed.port or 5000}`) or set tracking_uri=URI"
    try:
        answer = requests.get(f"{str(tracking_uri).rstrip('/')}/health", timeout=timeout_s, allow_redirects=False)
    except requests.Timeout:
        raise TrackingUnavailable(f"tracking server {tracking_uri} did not answer within {timeout_s:g} s; {start}") from None
    except requests.RequestException as error:
        errno = re.search(r"\[Errno -?\d+\] ([^'\")]+)", str(error))  # "Connection refused", not urllib3's wrapping
        reason = errno.group(1).strip() if errno else _flatten(str(error))
        raise TrackingUnavailable(f"tracking server {tracking_uri} is unreachable ({reason}); {start}") from None
    if answer.status_code not in (200, 401, 403):
        raise TrackingUnavailable(
            f"tracking server {tracking_uri} does not answer as an MLflow server (GET /health: HTTP {answer.status_code}); check the URI"
        )


def _flatten(text: str) -> str:
    """Whitespace runs (newlines included) as single spaces."""
    return " ".join(text.split())


def report(command: str, error: BaseException) -> None:
    """Print ``mvvbench COMMAND: message`` (``mvvbench: message`` for the main job) on stderr."""
    print(f"{' '.join(filter(None, ['mvvbench', command]))}: {one_line(error)}", file=sys.stderr)
