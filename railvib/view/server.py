"""The live view's HTTP + WebSocket server (asyncio, standard library only), run in its own thread:
``GET /`` the page, ``/app.js`` and ``/style.css`` its code, ``/state.json`` the state as the page
gets it on connecting, ``/ws`` the WebSocket that pushes an update every ``push_period_s`` and takes
acknowledgements (``{"ack": KEY}``). Listening beyond the loopback interface needs a token, and then
every request must carry it (``?token=`` or the header ``X-Railvib-Token`` / ``Authorization:
Bearer``), else 403."""
from __future__ import annotations

import asyncio
import hmac
import html
import ipaddress
import json
import os
import pathlib
import socket
import threading
import urllib.parse

from railvib.view import websocket as ws
from railvib.view.state import ViewState

STATIC = pathlib.Path(__file__).with_name("static")
_FILES = {"/": ("index.html", "text/html; charset=utf-8"), "/index.html": ("index.html", "text/html; charset=utf-8"),
          "/app.js": ("app.js", "text/javascript; charset=utf-8"), "/style.css": ("style.css", "text/css; charset=utf-8")}
#: characters a token may have (it travels in a URL) and its shortest length
TOKEN_CHARS = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-._~")
TOKEN_MIN = 8
#: a client whose unsent data passes this is too slow for the live view and is dropped [bytes]
MAX_BACKLOG = 8 * 1024 * 1024
#: the headers every answer carries: nothing is loaded from anywhere else, nothing is cached
_HEADERS = ("Cache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\n"
            "Content-Security-Policy: default-src 'self'; connect-src 'self' ws: wss:; img-src 'self' data:\r\n")


def is_loopback(host: str) -> bool:
    """True for the loopback interface (127.0.0.0/8, ::1, "localhost")."""
    if host.strip("[]").lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def check_listen(host: str, token: str) -> None:
    """ValueError (one line) for a host beyond the loopback without a token, or a malformed token."""
    if token:
        bad = sorted(set(token) - TOKEN_CHARS)
        if len(token) < TOKEN_MIN or bad:
            raise ValueError(f"--token: expected at least {TOKEN_MIN} characters of A-Z a-z 0-9 - . _ ~, got "
                             f"{len(token)} characters{' including ' + repr(''.join(bad)) if bad else ''}")
    elif not is_loopback(host):
        raise ValueError(f"--host {host} is reachable from other machines: give --token T "
                         f"(at least {TOKEN_MIN} characters of A-Z a-z 0-9 - . _ ~), or listen on 127.0.0.1")


def token_ok(expected: str, target: str, headers: dict) -> bool:
    """Does the request (its target and lower-cased headers) carry the token? (True without one.)"""
    if not expected:
        return True
    given = urllib.parse.parse_qs(urllib.parse.urlsplit(target).query).get("token", [])
    given += [headers.get("x-railvib-token", "")]
    auth = headers.get("authorization", "")
    if auth.lower().startswith("bearer "):
        given.append(auth[7:].strip())
    return any(hmac.compare_digest(g.encode("utf-8"), expected.encode("utf-8")) for g in given if g)


def host_ok(headers: dict, port: int) -> bool:
    """Without a token only a loopback Host header is served (a web site that points its own name at
    127.0.0.1 — DNS rebinding — gets 403)."""
    host = headers.get("host", "")
    name, sep, p = host.rpartition(":")
    if not sep or name.count(":") and not name.startswith("["):  # no port, or a bare IPv6 address
        name, p = host, ""
    if host.endswith("]"):
        name, p = host, ""
    return is_loopback(name) and (not p or p == str(port))


def origin_ok(headers: dict) -> bool:
    """A browser's WebSocket must come from the page itself: Origin (when sent) names the Host."""
    origin = headers.get("origin")
    if origin is None:
        return True
    return urllib.parse.urlsplit(origin).netloc.lower() == headers.get("host", "").lower()


def parse_request(head: bytes):
    """(method, target, headers with lower-cased names) of a request head; ValueError if malformed."""
    lines = head.decode("latin-1").split("\r\n")
    parts = lines[0].split(" ")
    if len(parts) != 3 or not parts[2].startswith("HTTP/1."):
        raise ValueError(f"bad request line {lines[0][:80]!r}")
    headers = {}
    for line in lines[1:]:
        if not line:
            continue
        name, sep, value = line.partition(":")
        if not sep or not name.strip():
            raise ValueError(f"bad header line {line[:80]!r}")
        headers[name.strip().lower()] = value.strip()
    return parts[0], parts[1], headers


def _response(status: str, body: bytes = b"", ctype: str = "text/plain; charset=utf-8", extra: str = "") -> bytes:
    return (f"HTTP/1.1 {status}\r\nContent-Type: {ctype}\r\nContent-Length: {len(body)}\r\n{_HEADERS}{extra}"
            f"Connection: close\r\n\r\n").encode("latin-1") + body


def dumps(obj) -> str:
    """Compact JSON for the page (NaN is not JSON: the state holds null instead)."""
    return json.dumps(obj, separators=(",", ":"), allow_nan=False)


class ViewServer:
    """Serves ``state`` on ``host:port`` (port 0: any free one, see ``.port``). The socket is bound
    in the constructor (ValueError naming the address if that fails); ``start()`` runs the server
    thread, ``stop()`` ends it."""

    def __init__(self, state: ViewState, host: str = "127.0.0.1", port: int = 8080, token: str = "",
                 push_period_s: float = 0.25, log=lambda text: None):
        check_listen(host, token)
        self.state, self.host, self.token, self.push_period_s, self.log = state, host, token, push_period_s, log
        try:
            fam = socket.AF_INET6 if ":" in host else socket.AF_INET
            self.sock = socket.create_server((host.strip("[]"), port), family=fam)
        except (OSError, OverflowError) as exc:
            why = os.strerror(exc.errno) if getattr(exc, "errno", 0) and exc.errno > 0 else \
                str(exc).split(" (while attempting")[0]
            raise ValueError(f"cannot listen on {host}:{port}: {why}"
                             f"{' (choose another --port)' if getattr(exc, 'errno', 0) == 98 else ''}") from None
        self.port = self.sock.getsockname()[1]
        self.clients: set = set()
        self.pushes = 0
        self.dropped_clients = 0
        self.loop = None
        self.thread = None
        self._stopped = None

    def url(self) -> str:
        """The page's address (with the token)."""
        host = self.host if ":" not in self.host else f"[{self.host.strip('[]')}]"
        if host in ("0.0.0.0", "[::]"):
            host = socket.gethostname()
        return f"http://{host}:{self.port}/" + (f"?token={self.token}" if self.token else "")

    # ------------------------------------------------------------------------------ thread

    def start(self):
        ready = threading.Event()

        def run():
            self.loop = asyncio.new_event_loop()
            self._stopped = asyncio.Event()
            ready.set()
            self.loop.run_until_complete(self._main())
            self.loop.close()

        self.thread = threading.Thread(target=run, name="railvib-view-server", daemon=True)
        self.thread.start()
        ready.wait()

    def stop(self, timeout: float = 5.0):
        if self.loop is not None and self.thread.is_alive():
            self.loop.call_soon_threadsafe(self._stopped.set)
            self.thread.join(timeout)
        self.sock.close()

    async def _main(self):
        server = await asyncio.start_server(self._handle, sock=self.sock, limit=32 * 1024)
        push = asyncio.create_task(self._push_loop())
        await self._stopped.wait()
        push.cancel()
        server.close()
        for writer in list(self.clients):
            writer.write(ws.close_frame(1001, "view stopped"))
            writer.close()
        await server.wait_closed()

    async def _push_loop(self):
        while True:
            await asyncio.sleep(self.push_period_s)
            try:
                frame = ws.text_frame(dumps(self.state.take_update()))
            except ValueError as exc:  # a value that is not JSON: a bug, not a reason to stop
                self.log(f"update not sent: {exc}")
                continue
            self.pushes += 1
            for writer in list(self.clients):
                if writer.transport.get_write_buffer_size() > MAX_BACKLOG:
                    self.log(f"dropping a WebSocket client too slow to take the updates: {writer.get_extra_info('peername')}")
                    self.clients.discard(writer)
                    self.dropped_clients += 1
                    writer.transport.abort()
                    continue
                writer.write(frame)

    # ------------------------------------------------------------------------------ requests

    async def _handle(self, reader, writer):
        try:
            try:
                head = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), 10.0)
                method, target, headers = parse_request(head)
            except (asyncio.LimitOverrunError, ValueError):
                writer.write(_response("400 Bad Request", b"bad request\n"))
                return
            except (asyncio.IncompleteReadError, asyncio.TimeoutError, ConnectionError):
                return
            if not token_ok(self.token, target, headers):
                writer.write(_response("403 Forbidden", b"forbidden: this view needs its token (?token=...)\n"))
                return
            if not self.token and not host_ok(headers, self.port):
                writer.write(_response("403 Forbidden", b"forbidden: Host is not this machine's loopback\n"))
                return
            if method != "GET":
                writer.write(_response("405 Method Not Allowed", b"only GET\n", extra="Allow: GET\r\n"))
                return
            path = urllib.parse.urlsplit(target).path
            if path == "/ws":
                await self._websocket(reader, writer, headers)
            elif path == "/state.json":
                writer.write(_response("200 OK", dumps(self.state.snapshot()).encode(), "application/json"))
            elif path in _FILES:
                name, ctype = _FILES[path]
                body = (STATIC / name).read_bytes()
                if name == "index.html":
                    q = html.escape("?token=" + urllib.parse.quote(self.token)) if self.token else ""
                    body = body.replace(b"{{q}}", q.encode())
                writer.write(_response("200 OK", body, ctype))
            else:
                writer.write(_response("404 Not Found", b"not found\n"))
        finally:
            try:
                await writer.drain()
                writer.close()
            except (ConnectionError, RuntimeError):
                pass

    async def _websocket(self, reader, writer, headers):
        key = headers.get("sec-websocket-key", "")
        if "websocket" not in headers.get("upgrade", "").lower() or \
                "upgrade" not in headers.get("connection", "").lower() or not ws.valid_key(key):
            writer.write(_response("400 Bad Request", b"expected a WebSocket upgrade (RFC 6455)\n"))
            return
        if headers.get("sec-websocket-version") != "13":
            writer.write(_response("426 Upgrade Required", b"WebSocket version 13 only\n",
                                   extra="Sec-WebSocket-Version: 13\r\n"))
            return
        if not origin_ok(headers):
            writer.write(_response("403 Forbidden", b"forbidden: the WebSocket's Origin is not this page\n"))
            return
        writer.write(("HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                      f"Sec-WebSocket-Accept: {ws.accept_key(key)}\r\n\r\n").encode("latin-1"))
        writer.write(ws.text_frame(dumps(self.state.snapshot())))
        self.clients.add(writer)
        peer = writer.get_extra_info("peername")
        by = peer[0] if peer else ""
        rd = ws.MessageReader()
        try:
            while True:
                data = await reader.read(65536)
                if not data:
                    return
                for op, payload in rd.feed(data):
                    if op == ws.OP_TEXT:
                        writer.write(ws.text_frame(dumps(self._client_message(payload, by))))
                    elif op == ws.OP_PING:
                        writer.write(ws.encode_frame(payload, ws.OP_PONG))
                    elif op == ws.OP_CLOSE:
                        writer.write(ws.close_frame(ws.close_code(payload) or ws.CLOSE_NORMAL))
                        return
        except ws.ProtocolError as exc:
            writer.write(ws.close_frame(exc.code, exc.reason))
        except ConnectionError:
            pass
        finally:
            self.clients.discard(writer)

    def _client_message(self, text: str, by: str) -> dict:
        """A page's message: ``{"ack": KEY}`` acknowledges an alarm row."""
        try:
            msg = json.loads(text)
        except ValueError:
            msg = None
        if not isinstance(msg, dict) or not isinstance(msg.get("ack"), str):
            return {"type": "error", "message": f'expected {{"ack": KEY}}, got {text[:80]!r}'}
        ok = self.state.acknowledge(msg["ack"], by)
        return {"type": "ack", "key": msg["ack"], "ok": ok} | ({} if ok else {"message": f"no alarm {msg['ack']!r}"})
