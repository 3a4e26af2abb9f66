"""Serve an editing session on a local address with uvicorn."""

from __future__ import annotations

import errno
import socket
import sys
import threading

#: Default address: this machine only.
DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765


def allowed_hosts(host: str, port: int) -> set[str]:
    """The ``Host`` header values the server answers: its own address and, when bound to a
    loopback address, the local names of it."""
    names = {host if ":" not in host else f"[{host}]"}
    if host in ("127.0.0.1", "localhost", "::1"):
        names |= {"127.0.0.1", "localhost", "[::1]"}
    return {f"{n}:{port}" for n in names} | ({*names} if port == 80 else set())


def bind(host: str, port: int) -> socket.socket:
    """A listening socket on ``host:port`` (port 0: a free one)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host, port))
    sock.listen(64)
    return sock


class EditorServer:
    """uvicorn serving ``create_app(session)`` on a bound socket, in this thread
    (:meth:`serve`) or a background one (:meth:`start` / :meth:`stop`, for tests)."""

    def __init__(self, session, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
                 sock: socket.socket | None = None) -> None:
        import uvicorn

        from .app import create_app

        self.sock = sock if sock is not None else bind(host, port)
        self.host, self.port = host, self.sock.getsockname()[1]
        app = create_app(session, allowed_hosts(host, self.port))
        config = uvicorn.Config(app, log_level="warning", access_log=False, lifespan="off")
        self.server = uvicorn.Server(config)
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        host = self.host if ":" not in self.host else f"[{self.host}]"
        return f"http://{host}:{self.port}/"

    def serve(self) -> None:
        """Serve until Ctrl-C."""
        self.server.run(sockets=[self.sock])

    def start(self) -> None:
        self._thread = threading.Thread(target=self.server.run, kwargs={"sockets": [self.sock]},
                                        daemon=True, name="hairgraph-editor")
        self._thread.start()
        while not self.server.started and self._thread.is_alive():
            self._thread.join(0.01)

    def stop(self) -> None:
        self.server.should_exit = True
        if self._thread is not None:
            self._thread.join(10)
        self.sock.close()


def run_editor(graph, params: dict[str, str], host: str, port: int, cache) -> int:
    """``hairgraph edit``: load the session, print the URL, serve until Ctrl-C."""
    from .session import EditSession

    try:  # first: a busy port is said before minutes of start-up
        sock = bind(host, port)
    except OSError as exc:
        from ..errors import DataError

        raise DataError(f"cannot listen on {host}:{port}: {exc.strerror or exc}",
                        field="--port" if exc.errno == errno.EADDRINUSE else "--host") from None
    try:
        session = EditSession(graph, params, cache, log=lambda t: print(t, file=sys.stderr))
    except BaseException:
        sock.close()
        raise
    server = EditorServer(session, host, port, sock=sock)
    if host not in ("127.0.0.1", "localhost", "::1"):
        print(f"hairgraph edit: warning: listening on {host}, reachable from other machines",
              file=sys.stderr)
    print(f"hairgraph edit: {graph}: open {server.url} in a browser (Ctrl-C to stop)",
          flush=True)
    server.serve()
    return 0
