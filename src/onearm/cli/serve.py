"""``onearm serve [RUNS_DIR]``: the live page of the runs in a folder; and the server of
``onearm train --serve [HOST:]PORT`` (the same page, from the training process)."""

from __future__ import annotations

import errno
import os
import secrets
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Any

from onearm.errors import BadInput, require

DEFAULT_PORT = 8765


def add_commands(sub) -> dict[str, Any]:
    """Register ``onearm serve``; returns {name: handler}."""
    p = sub.add_parser(
        "serve", help="watch runs learn, live, in a web browser (Stop, Resume)",
        description="Serve a web page listing the runs in RUNS_DIR with their state, and for "
        "each its config, generation table, evolution and error figures and last stroke, "
        "updated live as generations reach the disk, plus Stop and Resume controls that "
        "need the token printed at start. Binds to 127.0.0.1 unless --host is given "
        "(--host 0.0.0.0 to watch from a phone on the robot's network).")
    p.add_argument("runs_dir", metavar="RUNS_DIR", nargs="?", default="runs",
                   help="folder of run folders, or one run folder (default runs/)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=str, default=str(DEFAULT_PORT),
                   help=f"TCP port (default {DEFAULT_PORT}; 0 picks a free one)")
    return {"serve": _cmd_serve}


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise BadInput(f"port {text!r} is not a port number: give a port from 1 to 65535 "
                       "(0 picks a free one)") from None
    if not 0 <= port <= 65535:
        raise BadInput(f"port {text!r} is out of range: give a port from 1 to 65535 "
                       "(0 picks a free one)")
    return port


def parse_address(text: str) -> tuple[str, int]:
    """``[HOST:]PORT`` (``[::1]:8080`` for an IPv6 host) -> (host, port); the host is
    127.0.0.1 when not given."""
    host, sep, port = text.rpartition(":")
    if not sep:
        return "127.0.0.1", _port(text)
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    return host or "127.0.0.1", _port(port)


def bind(host: str, port: int) -> socket.socket:
    """A listening TCP socket on host:port, or BadInput naming the address and the fix."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM,
                                   flags=socket.AI_PASSIVE)
    except (socket.gaierror, UnicodeError):
        raise BadInput(f"address {host!r} cannot be bound: no such host; give an address of "
                       "this machine such as 127.0.0.1 or 0.0.0.0") from None
    family, kind, proto, _, addr = infos[0]
    sock = socket.socket(family, kind, proto)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(addr)
        sock.listen(128)
    except OSError as exc:
        sock.close()
        where = f"{host}:{port}"
        if exc.errno == errno.EADDRINUSE:
            raise BadInput(f"port {port} on {host} is in use: give another port "
                           "(or stop the program using it)") from None
        if exc.errno == errno.EACCES:
            raise BadInput(f"port {port} on {host} needs more privileges: give a port "
                           "above 1023") from None
        raise BadInput(f"address {where} cannot be bound ({exc.strerror}): give an address "
                       "of this machine such as 127.0.0.1 or 0.0.0.0") from None
    sock.set_inheritable(False)
    return sock


def _url(sock: socket.socket, host: str, token: str) -> str:
    port = sock.getsockname()[1]
    shown = host if host not in ("0.0.0.0", "::", "") else socket.gethostname()
    shown = f"[{shown}]" if ":" in shown else shown
    return f"http://{shown}:{port}/?token={token}"


class Server:
    """A uvicorn server of the page on an already bound socket."""

    def __init__(self, root: Path, only: str | None, sock: socket.socket, host: str):
        uvicorn = require("uvicorn", "serve")
        require("starlette", "serve")
        from onearm.serve.app import create_app

        self.token = secrets.token_urlsafe(24)
        self.sock, self.url = sock, _url(sock, host, self.token)
        self.app = create_app(root, self.token, only)
        self.server = uvicorn.Server(uvicorn.Config(
            self.app, log_level="warning", access_log=False, lifespan="on",
            timeout_graceful_shutdown=1))
        self.thread: threading.Thread | None = None

    def run(self) -> None:
        """Serve in this thread until Ctrl-C / SIGTERM."""
        self.server.run(sockets=[self.sock])

    def start(self) -> "Server":
        """Serve from a daemon thread (returns once the server accepts connections)."""
        self.thread = threading.Thread(target=self.run, name="onearm-serve", daemon=True)
        self.thread.start()
        t_end = time.monotonic() + 10
        while not self.server.started and self.thread.is_alive() and time.monotonic() < t_end:
            time.sleep(0.01)
        return self

    def stop(self) -> None:
        """End the server; pages still watching get the run's last state first."""
        from onearm.serve.app import POLL_S

        if self.thread is not None and self.app.state.hub.channels:
            time.sleep(3 * POLL_S)
        self.server.should_exit = True
        if self.thread is not None:
            self.thread.join(5)
        self.sock.close()


def runs_root(runs_dir: str | Path) -> tuple[Path, str | None]:
    """(runs folder, the one run to serve or None) for ``onearm serve RUNS_DIR``."""
    from onearm.serve.state import is_run, looks_like_run

    folder = Path(runs_dir)
    if not folder.exists():
        raise BadInput(f"runs folder {str(folder)!r} does not exist: give the folder your runs "
                       "are in (default runs/)")
    if not folder.is_dir():
        raise BadInput(f"runs folder {str(folder)!r} is not a folder: give the folder your "
                       "runs are in")
    if not os.access(folder, os.R_OK | os.X_OK):
        raise BadInput(f"runs folder {str(folder)!r} is not readable: give one you can read "
                       "(or fix its permissions)")
    if is_run(folder):
        folder = folder.resolve()
        return folder.parent, folder.name
    if looks_like_run(folder):
        raise BadInput(f"{str(folder)!r} is not a run (it has no config.json): give a run "
                       "folder made by onearm train, or the folder of runs")
    return folder.resolve(), None


def serve_in_thread(address: str, run_dir: str | Path) -> Server:
    """``onearm train --serve [HOST:]PORT``: the page of the run ``run_dir`` served from a
    daemon thread of this process; the URL with the token goes to stderr."""
    host, port = parse_address(address)
    run_dir = Path(run_dir).absolute()
    server = Server(run_dir.parent, run_dir.name, bind(host, port), host)
    server.start()
    print(f"onearm: serving this run at {server.url}", file=sys.stderr, flush=True)
    return server


def _cmd_serve(args) -> int:
    root, only = runs_root(args.runs_dir)
    host = args.host
    server = Server(root, only, bind(host, _port(args.port)), host)
    what = f"run {only}" if only else f"runs in {root}"
    print(f"onearm serve: {what} at {server.url}", flush=True)
    print("  (the token in the address is needed for Stop and Resume; Ctrl-C ends)",
          flush=True)
    try:
        server.run()
    except KeyboardInterrupt:
        pass
    finally:
        server.sock.close()
    return 0
