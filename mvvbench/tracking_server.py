"""A shared MLflow tracking server on a private PostgreSQL cluster, started and stopped by one command.

``python -m mvvbench.tracking_server start --dir DIR [--port 5000] [--auth]`` makes everything
under ``DIR`` (docs/tracking_server.md):

- ``DIR/postgres/data``: a PostgreSQL cluster (``initdb`` on the first start) whose server listens
  on no TCP port, only on a Unix socket in ``DIR/postgres`` (mode 0700, so only its owner and
  root can connect; connections on it are trusted). As root, ``initdb`` and ``postgres`` (which
  refuse to run as root) run as the system user ``postgres`` (created if missing).
- databases ``mlflow`` (runs, the model registry) and, with ``--auth``, ``mlflow_auth`` (users).
- ``DIR/artifacts``: the artifact root the server proxies (``--serve-artifacts``), so clients
  need no access to the folder.
- ``mlflow server`` on ``--host`` (default loopback) and ``--port``, optionally as MLflow's
  ``basic-auth`` app; its log in ``DIR/mlflow.log``, its process in ``DIR/server.json``.

``start`` returns once ``GET /health`` answers; ``stop --dir DIR`` ends the MLflow server's
process group and then PostgreSQL (fast shutdown: open transactions roll back).
"""

from __future__ import annotations

import argparse
import json
import os
import pwd
import secrets
import shutil
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from urllib.parse import quote

PG_USER = "postgres"  # the user the PostgreSQL processes run as when this runs as root
PG_PORT = 5432  # names the socket file only: the cluster listens on no TCP port
DB_NAME = "mlflow"
AUTH_DB_NAME = "mlflow_auth"
DB_ROLE = "mlflow"
_SOCKET_PATH_MAX = 100  # a Unix socket path must fit in 108 bytes (sun_path)
_STOP_TIMEOUT_S = 15.0


class TrackingServerError(RuntimeError):
    """The server could not be started or stopped; the message says why."""


@dataclass(frozen=True)
class ServerInfo:
    """A running server, as ``DIR/server.json`` records it."""

    url: str
    pid: int
    backend_store_uri: str
    artifacts: str
    auth: bool


def postgres_bin_dir() -> Path | None:
    """The folder with ``initdb`` and ``pg_ctl``: ``$PG_BIN``, the ``PATH``, else the newest
    ``/usr/lib/postgresql/<version>/bin`` (Debian keeps them off the ``PATH``); None if absent."""
    if os.environ.get("PG_BIN"):
        return Path(os.environ["PG_BIN"])
    on_path = shutil.which("initdb")
    if on_path:
        return Path(on_path).parent
    versions = [path.parent for path in Path("/usr/lib/postgresql").glob("*/bin/initdb") if path.parts[-3].isdigit()]
    return max(versions, key=lambda bin_dir: int(bin_dir.parts[-2])) if versions else None


def _paths(directory: Path) -> dict[str, Path]:
    pg = directory / "postgres"
    return {
        "pg": pg,
        "data": pg / "data",
        "log": pg / "postgres.log",
        "artifacts": directory / "artifacts",
        "auth_ini": directory / "basic_auth.ini",
        "mlflow_log": directory / "mlflow.log",
        "state": directory / "server.json",
    }


def database_uri(directory: Path, database: str = DB_NAME) -> str:
    """The SQLAlchemy URI of ``database`` in the cluster under ``directory`` (over its socket)."""
    return f"postgresql+psycopg://{DB_ROLE}@/{database}?host={quote(str(_paths(directory)['pg']))}&port={PG_PORT}"


def _as_postgres_user(command: Sequence[str]) -> list[str]:
    return ["runuser", "-u", PG_USER, "--", *command] if os.geteuid() == 0 else list(command)


def _run(command: Sequence[str], cwd: Path) -> None:
    result = subprocess.run(command, check=False, cwd=cwd, capture_output=True, text=True)
    if result.returncode != 0:
        raise TrackingServerError(f"{' '.join(command)} failed ({result.returncode}): {(result.stderr or result.stdout).strip()}")


def _prepare_owner(pg: Path) -> None:
    """As root: the ``postgres`` user (created if missing) owns ``pg`` and can reach it."""
    if os.geteuid() != 0:
        return
    try:
        pwd.getpwnam(PG_USER)
    except KeyError:
        _run(["useradd", "--system", "--no-create-home", "--shell", "/usr/sbin/nologin", PG_USER], pg)
    shutil.chown(pg, user=PG_USER, group=pwd.getpwnam(PG_USER).pw_gid)
    if subprocess.run(_as_postgres_user(["test", "-w", str(pg)]), check=False, cwd="/").returncode != 0:
        raise TrackingServerError(
            f"user {PG_USER} cannot write {pg}: every folder above it must be searchable by "
            f"{PG_USER} (chmod o+x), e.g. a folder under /srv or /tmp"
        )


def _init_cluster(bin_dir: Path, paths: dict[str, Path]) -> None:
    pg = paths["pg"]
    pg.mkdir(parents=True, exist_ok=True)
    pg.chmod(0o700)
    if len(str(pg / f".s.PGSQL.{PG_PORT}")) > _SOCKET_PATH_MAX:
        raise TrackingServerError(
            f"{pg}: too long a path for PostgreSQL's socket file (at most {_SOCKET_PATH_MAX} "
            "characters with the file's name); pick a shorter --dir"
        )
    _prepare_owner(pg)
    if (paths["data"] / "PG_VERSION").is_file():
        return
    _run(
        _as_postgres_user(
            [str(bin_dir / "initdb"), "-D", str(paths["data"]), "-U", DB_ROLE, "--auth=trust", "--encoding=UTF8", "--locale=C"]
        ),
        pg,
    )
    quoted = str(pg).replace("'", "''")  # a quote inside a postgresql.conf string is doubled
    with open(paths["data"] / "postgresql.conf", "a") as conf:
        conf.write(
            f"\n# mvvbench.tracking_server: the socket in {pg} only, no TCP\n"
            f"listen_addresses = ''\nunix_socket_directories = '{quoted}'\nport = {PG_PORT}\n"
        )


def _ensure_databases(directory: Path, names: Sequence[str]) -> None:
    import psycopg

    with psycopg.connect(host=str(_paths(directory)["pg"]), port=PG_PORT, user=DB_ROLE, dbname="postgres", autocommit=True) as connection:
        present = {row[0] for row in connection.execute("SELECT datname FROM pg_database")}
        for name in names:
            if name not in present:
                connection.execute(f'CREATE DATABASE "{name}"')


def _pg_ctl(bin_dir: Path, paths: dict[str, Path], *args: str) -> None:
    _run(_as_postgres_user([str(bin_dir / "pg_ctl"), "-D", str(paths["data"]), "-l", str(paths["log"]), "-w", *args]), paths["pg"])


def _read_state(directory: Path) -> ServerInfo | None:
    state = _paths(directory)["state"]
    return ServerInfo(**json.loads(state.read_text())) if state.is_file() else None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _healthy(url: str) -> bool:
    try:
        with urllib.request.urlopen(f"{url}/health", timeout=5) as response:
            return response.status == 200
    except (urllib.error.URLError, OSError):
        return False


def _log_tail(path: Path, lines: int = 20) -> str:
    return "\n".join(path.read_text(errors="replace").splitlines()[-lines:]) if path.is_file() else "(no log)"


def _auth_env(paths: dict[str, Path], directory: Path, default_permission: str) -> dict[str, str]:
    """The environment of a ``basic-auth`` server: its config file, written here, and a session key."""
    if not os.environ.get("MLFLOW_AUTH_ADMIN_PASSWORD"):
        raise TrackingServerError("--auth needs MLFLOW_AUTH_ADMIN_PASSWORD (the admin's password, set on the first start)")
    paths["auth_ini"].write_text(
        "[mlflow]\n"
        f"default_permission = {default_permission}\n"
        f"database_uri = {database_uri(directory, AUTH_DB_NAME)}\n"
        f"admin_username = {os.environ.get('MLFLOW_AUTH_ADMIN_USERNAME', 'admin')}\n"
        "authorization_function = mlflow.server.auth:authenticate_request_basic_auth\n"
    )
    # Flask signs sessions and CSRF tokens with it; every worker of one server must share it.
    key = os.environ.get("MLFLOW_FLASK_SERVER_SECRET_KEY") or secrets.token_hex(32)
    return {"MLFLOW_AUTH_CONFIG_PATH": str(paths["auth_ini"]), "MLFLOW_FLASK_SERVER_SECRET_KEY": key}


def _group_alive(pgid: int) -> bool:
    try:
        os.waitpid(pgid, os.WNOHANG)  # reap the leader if this process started it (start() then stop())
    except ChildProcessError:
        pass
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def _stop_process_group(pgid: int) -> None:
    """SIGTERM the server (``mlflow server`` forwards it to its workers), SIGKILL what outlives it."""
    try:
        os.kill(pgid, signal.SIGTERM)
    except ProcessLookupError:
        pass
    deadline = time.monotonic() + _STOP_TIMEOUT_S
    while _group_alive(pgid):
        if time.monotonic() > deadline:
            os.killpg(pgid, signal.SIGKILL)
            return
        time.sleep(0.2)


def start(
    directory: str | os.PathLike[str],
    *,
    host: str = "127.0.0.1",
    port: int = 5000,
    workers: int = 4,
    allowed_hosts: str | None = None,
    auth: bool = False,
    default_permission: str = "READ",
    timeout_s: float = 180.0,
) -> ServerInfo:
    """Start PostgreSQL and ``mlflow server`` under ``directory``; returns once ``/health`` answers.

    ``allowed_hosts``: the Host headers MLflow accepts besides localhost and private addresses
    (e.g. the server's DNS name). ``auth``: MLflow's ``basic-auth`` app (admin from
    ``MLFLOW_AUTH_ADMIN_USERNAME``, default ``admin``, and ``MLFLOW_AUTH_ADMIN_PASSWORD``, at least
    12 characters); ``default_permission`` on experiments a user did not create (READ, EDIT,
    MANAGE, NO_PERMISSIONS). Raises :class:`TrackingServerError` with the
    reason, having stopped whatever it had started.
    """
    directory = Path(directory).resolve()
    paths = _paths(directory)
    running = _read_state(directory)
    if running is not None and _alive(running.pid):
        raise TrackingServerError(f"a server from {directory} is running at {running.url} (pid {running.pid}); stop it first")
    bin_dir = postgres_bin_dir()
    if bin_dir is None:
        raise TrackingServerError("PostgreSQL's initdb was not found (install Debian's postgresql package or set PG_BIN)")
    directory.mkdir(parents=True, exist_ok=True)
    paths["artifacts"].mkdir(exist_ok=True)
    # MLflow's job runner (GenAI evaluation jobs, trace roll-ups: eight more processes) serves no run here.
    env = {**os.environ, "MLFLOW_SERVER_ENABLE_JOB_EXECUTION": "false"}
    _init_cluster(bin_dir, paths)
    _pg_ctl(bin_dir, paths, "start")
    try:
        _ensure_databases(directory, [DB_NAME, AUTH_DB_NAME] if auth else [DB_NAME])
        if auth:
            env.update(_auth_env(paths, directory, default_permission))
        url = f"http://{host}:{port}"
        command = [
            sys.executable,
            "-m",
            "mlflow",
            "server",
            "--backend-store-uri",
            database_uri(directory),
            "--serve-artifacts",
            "--artifacts-destination",
            str(paths["artifacts"]),
            "--host",
            host,
            "--port",
            str(port),
            "--workers",
            str(workers),
            *(["--allowed-hosts", allowed_hosts] if allowed_hosts else []),
            *(["--app-name", "basic-auth"] if auth else []),
        ]
        with open(paths["mlflow_log"], "ab") as log:
            process = subprocess.Popen(
                command, cwd=directory, env=env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True
            )
        info = ServerInfo(url, process.pid, database_uri(directory), str(paths["artifacts"]), auth)
        paths["state"].write_text(json.dumps(asdict(info), indent=2))
        deadline = time.monotonic() + timeout_s
        while not _healthy(url):
            if process.poll() is not None or time.monotonic() > deadline:
                why = f"exited with {process.returncode}" if process.poll() is not None else f"not healthy after {timeout_s:.0f} s"
                raise TrackingServerError(f"mlflow server {why}; {paths['mlflow_log']} ends:\n{_log_tail(paths['mlflow_log'])}")
            time.sleep(0.5)
    except BaseException:
        stop(directory)
        raise
    return info


def stop(directory: str | os.PathLike[str]) -> bool:
    """Stop the MLflow server (its whole process group) and PostgreSQL under ``directory``;
    False when neither was running there."""
    directory = Path(directory).resolve()
    paths = _paths(directory)
    info = _read_state(directory)
    if info is not None:
        _stop_process_group(info.pid)
        paths["state"].unlink()
    bin_dir = postgres_bin_dir()
    database = bin_dir is not None and (paths["data"] / "postmaster.pid").is_file()
    if database:
        _pg_ctl(bin_dir, paths, "-m", "fast", "stop")
    return info is not None or database


def _port(text: str) -> int:
    """A TCP port from the command line, 1-65535."""
    if not text.isdigit() or not 1 <= int(text) <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a TCP port (1-65535)")
    return int(text)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m mvvbench.tracking_server start|stop --dir DIR ...``."""
    parser = argparse.ArgumentParser(prog="python -m mvvbench.tracking_server", description=__doc__.split("\n")[0])
    parser.add_argument("action", choices=("start", "stop"))
    parser.add_argument("--dir", required=True, type=Path, help="the server's folder: PostgreSQL cluster, artifacts, logs")
    parser.add_argument("--host", default="127.0.0.1", help="interface mlflow server binds (default loopback)")
    parser.add_argument("--port", type=_port, default=5000, help="mlflow server's port, 1-65535 (default 5000)")
    parser.add_argument("--workers", type=int, default=4, help="mlflow server's worker processes (default 4)")
    parser.add_argument("--allowed-hosts", help="Host headers accepted besides localhost and private IPs, e.g. mlflow.lab.org:5000")
    parser.add_argument("--auth", action="store_true", help="MLflow's basic-auth app (needs MLFLOW_AUTH_ADMIN_PASSWORD)")
    parser.add_argument(
        "--default-permission",
        default="READ",
        choices=("READ", "EDIT", "MANAGE", "NO_PERMISSIONS"),
        help="with --auth: users' permission on experiments they did not create (default READ)",
    )
    args = parser.parse_args(argv)
    try:
        if args.action == "start":
            info = start(
                args.dir,
                host=args.host,
                port=args.port,
                workers=args.workers,
                allowed_hosts=args.allowed_hosts,
                auth=args.auth,
                default_permission=args.default_permission,
            )
            print(f"mlflow server at {info.url} (pid {info.pid}); backend {info.backend_store_uri}; artifacts {info.artifacts}")
            print(f"use it: mvvbench run ... tracking_uri={info.url}  (or export MLFLOW_TRACKING_URI={info.url})")
        else:
            if not stop(args.dir):
                raise TrackingServerError(f"no server runs in {args.dir} (no mlflow server state, no PostgreSQL pid file)")
            print(f"stopped the server in {args.dir}")
    except (TrackingServerError, OSError) as error:  # OSError: a folder it cannot create or write
        print(f"tracking_server {args.action}: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
