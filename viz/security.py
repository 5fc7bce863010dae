"""Access control for the viser server: an access token in the URL path and a same-origin check.

viser 1.1 has neither: any web page open in a local browser could open a websocket to the viewer,
read the whole scene and send GUI events. armtol closes that hole at the HTTP handshake, which
viser lets the websockets library run through a ``process_request`` hook:

- **Origin check.** A request that carries an ``Origin`` header (every browser websocket does) must
  come from the page's own origin (``Origin`` host:port equal to the ``Host`` header). A page
  on another site is refused with 403.
- **Token.** The page and its websocket live under ``/<token>/``, a random 128-bit secret printed
  in the startup URL (as notebook servers do). Without it, a request gets 403. This also defeats
  DNS rebinding, which the Origin check alone cannot.

What remains: the traffic is plain HTTP/websocket (no TLS), so on a network anyone who can see it
can read the token; bind to loopback (the default) or use an SSH tunnel when that matters.
"""

from __future__ import annotations

import contextlib
import dataclasses
import http
import secrets
from collections.abc import Callable, Iterator
from urllib.parse import urlsplit


def new_token() -> str:
    """A fresh URL-safe access token (128 bits)."""
    return secrets.token_urlsafe(16)


DENIED_TOKEN = (
    "This armtol viewer needs its access token: open the full URL that `armtol serve` printed.\n"
)
DENIED_ORIGIN = "Refused: this request comes from another web site (cross-origin).\n"


def guard(token: str | None, inner: Callable | None) -> Callable:
    """A ``process_request`` hook that checks Origin and token, then strips the token prefix."""
    prefix = f"/{token}" if token else ""

    def process_request(connection, request):
        origin = request.headers.get("Origin")
        if origin is not None and origin != "null":
            host = (request.headers.get("Host") or "").lower()
            if urlsplit(origin).netloc.lower() != host:
                return connection.respond(http.HTTPStatus.FORBIDDEN, DENIED_ORIGIN)
        elif origin == "null":
            return connection.respond(http.HTTPStatus.FORBIDDEN, DENIED_ORIGIN)
        if token:
            path, sep, query = request.path.partition("?")
            if not (path == prefix or path.startswith(prefix + "/")):
                return connection.respond(http.HTTPStatus.FORBIDDEN, DENIED_TOKEN)
            request = dataclasses.replace(request, path=(path[len(prefix):] or "/") + sep + query)
        return inner(connection, request) if inner is not None else None

    return process_request


@contextlib.contextmanager
def guarded_websockets(token: str | None) -> Iterator[None]:
    """While active, websocket servers started through ``websockets.asyncio.server.serve`` get the guard.

    viser starts its server (and binds its port) inside ``ViserServer.__init__``: construct the
    server inside this context.
    """
    import websockets.asyncio.server as wss

    original = wss.serve

    def serve(*args, process_request=None, **kwargs):
        return original(*args, process_request=guard(token, process_request), **kwargs)

    wss.serve = serve
    try:
        yield
    finally:
        wss.serve = original
