"""Who may use the GUI: its own page, opened with the token printed at start.

Listening on 127.0.0.1 keeps other machines out, not other web pages: any page the user visits can
open a websocket to ``localhost`` (cross-site websocket hijacking), read the GUI's state and press
its buttons, the real arm's included. So every request is checked before viser sees it:

- a websocket's ``Origin``, when it has one (browsers always send it), must be the address the
  page was served from (the request's ``Host``), and on a loopback server a loopback name;
- every request must carry the token: ``?token=`` in the URL printed at start, or the cookie that
  page sets (``HttpOnly``, ``SameSite=Strict``, one per port), which the page's own websocket
  sends. Without the token the page gets a 403 that says where to find it.

``--no-token`` keeps only the ``Origin`` check; the GUI then refuses its real-arm controls.
"""

from __future__ import annotations

import hmac
import http
import secrets
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any
from urllib.parse import parse_qs, urlsplit

__all__ = ["Access", "guarded_handshake", "new_token"]

LOOPBACK_NAMES = frozenset({"localhost", "127.0.0.1", "::1"})
WILDCARDS = frozenset({"0.0.0.0", "::", ""})


def new_token() -> str:
    """A secret for the URL: 32 bytes from the OS's random source."""
    return secrets.token_urlsafe(32)


def _all(headers: Any, name: str) -> list[str]:
    """Every value of a header (``websockets``' ``Headers``, or a plain dict in tests)."""
    if hasattr(headers, "get_all"):
        return list(headers.get_all(name))
    return [headers[name]] if name in headers else []


def _hostname(netloc: str) -> str:
    return (urlsplit(f"//{netloc}").hostname or "").lower()


@dataclass(frozen=True)
class Access:
    """The rule every request to the GUI's port must pass."""

    token: str | None
    """The URL's secret; ``None`` (``--no-token``) checks the ``Origin`` only."""
    listen_host: str = "127.0.0.1"

    def cookie_name(self, port: int) -> str:
        return f"aag_gui_token_{port}"  # cookies ignore ports: one name per GUI on this machine

    def url(self, host: str, port: int) -> str:
        """The address to open (with its token)."""
        return f"http://{host}:{port}/" + (f"?token={self.token}" if self.token else "")

    def refusal(self, port: int, headers: Any, target: str) -> str | None:
        """Why a request (its headers and request target) is refused, or ``None`` to let it through."""
        if any(len(_all(headers, name)) > 1 for name in ("Host", "Origin", "Upgrade")):
            return "a request with two Host, Origin or Upgrade headers"
        host = headers.get("Host", "")
        if self.listen_host not in WILDCARDS and _hostname(host) not in LOOPBACK_NAMES | {self.listen_host.lower()}:
            return f"the GUI is served as localhost:{port}, not as {host[:80]!r}"
        origin = headers.get("Origin")
        websocket = headers.get("Upgrade", "").lower() == "websocket"
        if websocket and origin is not None and origin.lower() not in (f"http://{host}".lower(), f"https://{host}".lower()):
            return f"a page from {origin[:80]!r} may not connect to the GUI"
        if self.token is None:
            return None
        if self._token_of(port, headers, target) is None:
            return "open the GUI with the URL it printed at start: it carries the token (?token=...)"
        return None

    def _token_of(self, port: int, headers: Any, target: str) -> str | None:
        """The request's token if it is the right one: from ``?token=`` or from this GUI's cookie."""
        assert self.token is not None
        offered = parse_qs(urlsplit(target).query).get("token", [])
        for cookie in _all(headers, "Cookie"):
            for part in cookie.split(";"):
                name, _, value = part.strip().partition("=")
                if name == self.cookie_name(port):
                    offered.append(value)
        return next((t for t in offered if hmac.compare_digest(t.encode(), self.token.encode())), None)

    def process_request(self, inner: Callable | None) -> Callable:
        """A ``process_request`` for ``websockets.serve`` that checks, then hands over to ``inner`` (viser's)."""

        def guarded(connection, request):
            port = int(connection.local_address[1])
            why = self.refusal(port, request.headers, request.path)
            if why is not None:
                return connection.respond(http.HTTPStatus.FORBIDDEN, f"assistive_arm_gym GUI: refused: {why}\n")
            response = inner(connection, request) if inner is not None else None
            if response is not None and self.token is not None and "token=" in urlsplit(request.path).query:
                response.headers["Set-Cookie"] = (
                    f"{self.cookie_name(port)}={self.token}; Path=/; HttpOnly; SameSite=Strict; Max-Age=86400"
                )
            return response

        return guarded


@contextmanager
def guarded_handshake(access: Access) -> Iterator[list[int]]:
    """While open, every ``websockets`` server started (viser's, in its own thread) checks ``access``
    first. Yields a list that holds one entry per server so guarded: a caller that finds it empty
    after starting viser knows the check is not in place (another viser) and must not serve."""
    import websockets.asyncio.server as ws_server

    original = ws_server.serve
    guarded: list[int] = []

    def serve(*args, process_request=None, **kwargs):
        guarded.append(1)
        return original(*args, process_request=access.process_request(process_request), **kwargs)

    ws_server.serve = serve  # type: ignore[assignment,misc]
    try:
        yield guarded
    finally:
        ws_server.serve = original  # type: ignore[misc]
