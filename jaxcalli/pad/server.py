"""The pad's web server: a Starlette application on uvicorn, guarded against other web pages.

Routes: ``GET /`` (the page), ``GET /pad.js``, ``GET /pad.css`` (its script and style, package data
read once), ``GET /api/config`` (options' defaults and ranges), and three ``POST`` routes that take
and answer JSON: ``/api/plan`` (plan the characters), ``/api/ink`` (simulate the flight of a plan)
and ``/api/save`` (write the files). See :mod:`jaxcalli.pad.protocol` for the request bodies.

Guards (a page elsewhere in the same browser must not drive the server, which writes files):

* every request's ``Host`` must be one of the server's own names (``127.0.0.1:PORT``,
  ``localhost:PORT``, ``[::1]:PORT``, and the ``--host`` name): this defeats DNS rebinding, where
  another site's name is pointed at 127.0.0.1;
* every ``POST`` must carry the per-run token in ``X-Jaxcalli-Token`` (the token is in the URL's
  fragment, which the browser never sends to any server; only the page knows it), must be
  ``application/json`` (a cross-site form cannot send it without a CORS preflight, which is never
  granted), and, when it has an ``Origin``, must come from the server's own origin;
* bodies are read up to :data:`~jaxcalli.pad.protocol.MAX_BODY_BYTES` and refused beyond.

Every refusal and every error is a JSON ``{"error": "..."}`` with a 4xx status (5xx only for a bug,
with one line, never a traceback). The JAX work runs in worker threads, so the event loop stays
free to serve other requests while a plan runs.
"""

from __future__ import annotations

import hmac
import importlib.resources
import sys
import threading
from collections.abc import Awaitable, Callable

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import JSONResponse, Response
from starlette.routing import Route

from ..errors import InputError, JaxcalliError
from .protocol import MAX_BODY_BYTES, PadRequestError, parse_json_body, parse_plan_request
from .service import PadService

__all__ = ["TOKEN_HEADER", "allowed_hosts", "create_app"]

TOKEN_HEADER = "x-jaxcalli-token"
_STATIC = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/pad.js": ("pad.js", "text/javascript; charset=utf-8"),
    "/pad.css": ("pad.css", "text/css; charset=utf-8"),
}
_PAGE_HEADERS = {
    "Content-Security-Policy": "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
    "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-store",
}


def allowed_hosts(port: int, host: str | None = None) -> frozenset[str]:
    """``Host`` header values the server answers: its loopback names (and ``host``) with ``port``."""
    names = {"127.0.0.1", "localhost", "[::1]"}
    if host:
        names.add(f"[{host}]" if ":" in host and not host.startswith("[") else host)
    values = {f"{n}:{port}" for n in names}
    if port == 80:
        values |= names
    return frozenset(v.lower() for v in values)


def _error(message: str, status: int) -> JSONResponse:
    return JSONResponse({"error": " ".join(str(message).split())}, status_code=status, headers={"Cache-Control": "no-store"})


def _status_of(e: Exception) -> int:
    if isinstance(e, PadRequestError):
        return e.status
    if isinstance(e, InputError):
        return 400  # the characters or the options
    return 422  # a plan that cannot be made: infeasible bounds, failed checks


class _Guard:
    """ASGI middleware: the Host check for every request; token, type and Origin for every POST."""

    def __init__(self, app, hosts: frozenset[str], token: str):
        self.app, self.hosts, self.token = app, hosts, token

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http":
            refusal = self._refusal(scope)
            if refusal is not None:
                return await _error(*refusal)(scope, receive, send)
        return await self.app(scope, receive, send)

    def _refusal(self, scope) -> tuple[str, int] | None:
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        host = headers.get("host", "").lower()
        if host not in self.hosts:
            return (f"Host {host[:80]!r} is not this server's; open the URL that jaxcalli pad printed", 403)
        if scope["method"] not in ("POST", "PUT", "PATCH", "DELETE"):
            return None
        if not hmac.compare_digest(headers.get(TOKEN_HEADER, "").encode(), self.token.encode()):
            return ("missing or wrong token: reload the page from the URL that jaxcalli pad printed", 403)
        origin = headers.get("origin")
        if origin is not None and origin.lower() not in {f"http://{h}" for h in self.hosts}:
            return (f"requests from {origin[:80]!r} are refused", 403)
        if headers.get("content-type", "").split(";")[0].strip().lower() != "application/json":
            return ("send the request as application/json", 415)
        length = headers.get("content-length")
        if length is not None and (not length.isdigit() or int(length) > MAX_BODY_BYTES):
            return (f"the request is larger than the limit of {MAX_BODY_BYTES} bytes", 413)
        return None


async def _read_body(request: Request) -> bytes:
    """The body, refused (413) as soon as it grows past the limit, whatever Content-Length said."""
    chunks, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > MAX_BODY_BYTES:
            raise PadRequestError(f"the request is larger than the limit of {MAX_BODY_BYTES} bytes", 413)
        chunks.append(chunk)
    return b"".join(chunks)


def _json_endpoint(work: Callable[[bytes], object], debug: bool) -> Callable[[Request], Awaitable[Response]]:
    """A POST endpoint: read the body, run ``work(body)`` in a worker thread, answer JSON or a JSON error."""

    async def endpoint(request: Request) -> Response:
        try:
            body = await _read_body(request)
            return JSONResponse(await run_in_threadpool(work, body), headers={"Cache-Control": "no-store"})
        except JaxcalliError as e:
            return _error(str(e), _status_of(e))
        except OSError as e:  # the output folder: permissions, a full disk
            print(f"jaxcalli pad: cannot write the files: {e}", file=sys.stderr, flush=True)
            return _error(f"cannot write the files: {e}", 500)
        except Exception as e:  # a bug: one line to the client and to the console
            print(f"jaxcalli pad: internal error: {type(e).__name__}: {e}", file=sys.stderr, flush=True)
            if debug:
                import traceback

                traceback.print_exc()
            return _error(f"internal error: {type(e).__name__} (see the server's console)", 500)

    return endpoint


def _static_route(path: str, file_name: str, media_type: str) -> Route:
    content = (importlib.resources.files("jaxcalli.pad") / "static" / file_name).read_bytes()

    async def endpoint(request: Request) -> Response:
        return Response(content, media_type=media_type, headers=_PAGE_HEADERS)

    return Route(path, endpoint, methods=["GET"])


def create_app(service: PadService, token: str, hosts: frozenset[str], *, debug: bool = False):
    """The ASGI application: the page, the API over ``service``, behind the guards (module doc)."""

    async def config(request: Request) -> Response:
        return JSONResponse(service.defaults(), headers={"Cache-Control": "no-store"})

    def ink(body: bytes):
        doc = parse_json_body(body)
        if not isinstance(doc, dict) or set(doc) != {"id"}:
            raise PadRequestError('expected {"id": PLAN_ID} with the id of a plan from /api/plan')
        return service.ink(doc["id"])

    routes = [_static_route(p, f, m) for p, (f, m) in _STATIC.items()] + [
        Route("/api/config", config, methods=["GET"]),
        Route("/api/plan", _json_endpoint(lambda body: service.plan(parse_plan_request(body)), debug), methods=["POST"]),
        Route("/api/ink", _json_endpoint(ink, debug), methods=["POST"]),
        Route("/api/save", _json_endpoint(lambda body: service.save(parse_plan_request(body)), debug), methods=["POST"]),
    ]

    async def http_error(request: Request, exc: HTTPException) -> Response:
        return _error(exc.detail or "request refused", exc.status_code)

    # Starlette types a handler as taking any Exception; this one is only registered for HTTPException
    app = Starlette(routes=routes, exception_handlers={HTTPException: http_error})  # type: ignore[dict-item]
    return _Guard(app, hosts, token)


# --------------------------------------------------------------------------- running

LOOPBACK = ("127.0.0.1", "localhost", "::1")
WILDCARD = ("0.0.0.0", "::", "")


def _bind(host: str, port: int):
    import socket

    family, kind, proto, _, address = socket.getaddrinfo(host or None, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)[0]
    sock = socket.socket(family, kind, proto)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(address)
        sock.listen(128)  # connections wait in the backlog until uvicorn accepts them
    except BaseException:
        sock.close()
        raise
    return sock


def _host_names(host: str) -> set[str]:
    """Names a browser may use for ``host`` besides the loopback ones."""
    import socket

    if host in LOOPBACK:
        return set()
    if host not in WILDCARD:
        return {host}
    names = {socket.gethostname(), socket.getfqdn()}
    try:
        names |= {str(info[4][0]) for info in socket.getaddrinfo(socket.gethostname(), None)}
    except OSError:
        pass
    return names


class PadServer:
    """A pad server bound to ``host:port`` (0: any free port), with a fresh token.

    :meth:`serve` blocks until Ctrl+C; :meth:`start` / :meth:`stop` run it in a thread (tests).
    :attr:`url` is the address to open, with the token in its fragment.
    """

    def __init__(
        self, service: PadService, host: str = "127.0.0.1", port: int = 0, *, token: str | None = None, debug: bool = False
    ):
        import secrets

        import uvicorn

        self.service = service
        self.token = token or secrets.token_urlsafe(24)
        self.sock = _bind(host, port)
        self.host, self.port = host, int(self.sock.getsockname()[1])
        hosts = allowed_hosts(self.port)
        for name in _host_names(host):
            hosts |= allowed_hosts(self.port, name)
        self.app = create_app(service, self.token, hosts, debug=debug)
        config = uvicorn.Config(
            self.app, log_level="warning", access_log=False, ws="none", lifespan="off", http="h11", timeout_graceful_shutdown=2
        )
        self.server = uvicorn.Server(config)
        self._thread: threading.Thread | None = None

    @property
    def base_url(self) -> str:
        """``http://HOST:PORT`` (loopback shown as 127.0.0.1)."""
        host = "127.0.0.1" if self.host in LOOPBACK + WILDCARD else self.host
        return f"http://{'[' + host + ']' if ':' in host else host}:{self.port}"

    @property
    def url(self) -> str:
        """The page's address with the token in the fragment (never sent to a server)."""
        return f"{self.base_url}/#token={self.token}"

    def serve(self) -> None:
        """Serve until interrupted (Ctrl+C)."""
        try:
            self.server.run(sockets=[self.sock])
        finally:
            self.sock.close()

    def start(self) -> PadServer:
        """Serve in a background thread; returns once the server accepts requests."""
        import time

        thread = self._thread = threading.Thread(target=self.serve, name="jaxcalli-pad", daemon=True)
        thread.start()
        while not self.server.started and thread.is_alive():
            time.sleep(0.01)
        return self

    def stop(self) -> None:
        """Stop a server started with :meth:`start`."""
        self.server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=10)
