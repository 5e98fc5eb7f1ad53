"""The WebSocket protocol (RFC 6455) as the live view needs it: the opening handshake's accept key,
server frames (unmasked text, close, pong) and a parser of client frames (masked; text, ping, pong,
close; fragmented text reassembled). No I/O here: bytes in, bytes or frames out."""
from __future__ import annotations

import base64
import binascii
import hashlib
import struct
from dataclasses import dataclass

#: the GUID of RFC 6455 section 1.3
GUID = "258EAFA5-E914-47DA-95CA-C5AB0DC85B11"

OP_CONT, OP_TEXT, OP_BINARY, OP_CLOSE, OP_PING, OP_PONG = 0x0, 0x1, 0x2, 0x8, 0x9, 0xA
#: close codes used here (RFC 6455 section 7.4.1)
CLOSE_NORMAL, CLOSE_PROTOCOL, CLOSE_UNSUPPORTED, CLOSE_BAD_DATA, CLOSE_TOO_BIG = 1000, 1002, 1003, 1007, 1009
#: largest message a client may send [bytes] (acknowledgements are a few dozen)
MAX_MESSAGE = 64 * 1024


class ProtocolError(Exception):
    """A client broke the protocol: close the connection with ``code``."""

    def __init__(self, code: int, reason: str):
        super().__init__(reason)
        self.code = code
        self.reason = reason


def accept_key(key: str) -> str:
    """Sec-WebSocket-Accept of a Sec-WebSocket-Key: base64(SHA-1(key + GUID))."""
    return base64.b64encode(hashlib.sha1((key.strip() + GUID).encode("ascii")).digest()).decode("ascii")


def valid_key(key: str) -> bool:
    """A Sec-WebSocket-Key is the base64 form of 16 bytes."""
    try:
        return len(base64.b64decode(key.strip(), validate=True)) == 16
    except (binascii.Error, ValueError):
        return False


def encode_frame(payload: bytes, opcode: int = OP_TEXT) -> bytes:
    """One unmasked final frame (server to client) carrying ``payload``."""
    n = len(payload)
    head = bytes([0x80 | opcode])
    if n < 126:
        head += bytes([n])
    elif n < 1 << 16:
        head += bytes([126]) + struct.pack(">H", n)
    else:
        head += bytes([127]) + struct.pack(">Q", n)
    return head + payload


def text_frame(text: str) -> bytes:
    """A text frame of ``text`` (UTF-8)."""
    return encode_frame(text.encode("utf-8"), OP_TEXT)


def close_frame(code: int = CLOSE_NORMAL, reason: str = "") -> bytes:
    """A close frame with its status code and reason (cut to the 125-byte control-frame limit)."""
    return encode_frame(struct.pack(">H", code) + reason.encode("utf-8")[:123], OP_CLOSE)


def mask_frame(payload: bytes, opcode: int = OP_TEXT, mask: bytes = b"\x01\x02\x03\x04", fin: bool = True) -> bytes:
    """A masked frame as a client sends it (for tests and for a tiny client)."""
    n = len(payload)
    head = bytes([(0x80 if fin else 0) | opcode])
    if n < 126:
        head += bytes([0x80 | n])
    elif n < 1 << 16:
        head += bytes([0x80 | 126]) + struct.pack(">H", n)
    else:
        head += bytes([0x80 | 127]) + struct.pack(">Q", n)
    return head + mask + _unmask(payload, mask)


def _unmask(data: bytes, mask: bytes) -> bytes:
    if not data:
        return b""
    reps = (len(data) + 3) // 4
    key = int.from_bytes((mask * reps)[:len(data)], "big")
    return (int.from_bytes(data, "big") ^ key).to_bytes(len(data), "big")


@dataclass
class Frame:
    fin: bool
    opcode: int
    payload: bytes


def parse_frame(buf: bytes | bytearray, require_mask: bool = True, max_payload: int = MAX_MESSAGE):
    """The first frame in ``buf`` and the number of bytes it took, or None if ``buf`` holds only part
    of it. ProtocolError for reserved bits, unknown opcodes, an unmasked client frame, a control frame
    that is fragmented or longer than 125 bytes, or a payload above ``max_payload``."""
    if len(buf) < 2:
        return None
    b0, b1 = buf[0], buf[1]
    if b0 & 0x70:
        raise ProtocolError(CLOSE_PROTOCOL, "reserved bits set (no extension was negotiated)")
    fin, opcode, masked, n = bool(b0 & 0x80), b0 & 0x0F, bool(b1 & 0x80), b1 & 0x7F
    if opcode not in (OP_CONT, OP_TEXT, OP_BINARY, OP_CLOSE, OP_PING, OP_PONG):
        raise ProtocolError(CLOSE_PROTOCOL, f"unknown opcode {opcode:#x}")
    if require_mask and not masked:
        raise ProtocolError(CLOSE_PROTOCOL, "client frames must be masked")
    pos = 2
    if n == 126:
        if len(buf) < 4:
            return None
        n = struct.unpack_from(">H", buf, 2)[0]
        pos = 4
    elif n == 127:
        if len(buf) < 10:
            return None
        n = struct.unpack_from(">Q", buf, 2)[0]
        pos = 10
        if n >> 63:
            raise ProtocolError(CLOSE_PROTOCOL, "payload length with the most significant bit set")
    if opcode >= OP_CLOSE and (n > 125 or not fin):
        raise ProtocolError(CLOSE_PROTOCOL, "control frames must be final and at most 125 bytes")
    if n > max_payload:
        raise ProtocolError(CLOSE_TOO_BIG, f"frame of {n} bytes (at most {max_payload})")
    mask = b""
    if masked:
        if len(buf) < pos + 4:
            return None
        mask = bytes(buf[pos:pos + 4])
        pos += 4
    if len(buf) < pos + n:
        return None
    payload = bytes(buf[pos:pos + n])
    return Frame(fin, opcode, _unmask(payload, mask) if masked else payload), pos + n


class MessageReader:
    """Client bytes in, complete messages out: ``feed(data)`` returns a list of ``(opcode, payload)``
    with text messages reassembled from their fragments and decoded (``str``); ping, pong and close
    pass through as bytes. ProtocolError on any violation (binary data included: the view speaks
    text only)."""

    def __init__(self, max_message: int = MAX_MESSAGE):
        self.buf = bytearray()
        self.parts: list[bytes] | None = None
        self.max_message = max_message

    def feed(self, data: bytes) -> list:
        self.buf += data
        out = []
        while True:
            got = parse_frame(self.buf, max_payload=self.max_message)
            if got is None:
                if len(self.buf) > self.max_message + 14:
                    raise ProtocolError(CLOSE_TOO_BIG, "message too big")
                return out
            frame, used = got
            del self.buf[:used]
            op = frame.opcode
            if op == OP_BINARY:
                raise ProtocolError(CLOSE_UNSUPPORTED, "binary messages are not accepted (text only)")
            if op >= OP_CLOSE:
                out.append((op, frame.payload))
                if op == OP_CLOSE:
                    return out
                continue
            if op == OP_TEXT:
                if self.parts is not None:
                    raise ProtocolError(CLOSE_PROTOCOL, "a new message inside a fragmented one")
                self.parts = []
            elif self.parts is None:
                raise ProtocolError(CLOSE_PROTOCOL, "continuation frame without a message")
            self.parts.append(frame.payload)
            if sum(len(p) for p in self.parts) > self.max_message:
                raise ProtocolError(CLOSE_TOO_BIG, f"message above {self.max_message} bytes")
            if frame.fin:
                data_ = b"".join(self.parts)
                self.parts = None
                try:
                    out.append((OP_TEXT, data_.decode("utf-8")))
                except UnicodeDecodeError:
                    raise ProtocolError(CLOSE_BAD_DATA, "text message is not valid UTF-8") from None


def close_code(payload: bytes) -> int | None:
    """Status code of a received close frame's payload (None if it has none)."""
    return struct.unpack(">H", payload[:2])[0] if len(payload) >= 2 else None


class Client:
    """A tiny blocking WebSocket client (tests, benches, Chromium's DevTools): the handshake, masked
    text out, server frames in. ``status`` is the HTTP status of the handshake (101: open)."""

    def __init__(self, host: str, port: int, target: str = "/ws", headers: dict | None = None, timeout: float = 5.0):
        import os
        import socket
        self.sock = socket.create_connection((host, port), timeout=timeout)
        key = base64.b64encode(os.urandom(16)).decode()
        h = {"Host": f"{host}:{port}", "Upgrade": "websocket", "Connection": "Upgrade",
             "Sec-WebSocket-Key": key, "Sec-WebSocket-Version": "13"} | (headers or {})
        self.sock.sendall((f"GET {target} HTTP/1.1\r\n" + "".join(f"{k}: {v}\r\n" for k, v in h.items())
                           + "\r\n").encode("latin-1"))
        self.buf = b""
        while b"\r\n\r\n" not in self.buf:
            chunk = self.sock.recv(4096)
            if not chunk:
                break
            self.buf += chunk
        head, _, self.buf = self.buf.partition(b"\r\n\r\n")
        self.head = head.decode("latin-1")
        self.status = int(self.head.split()[1]) if self.head.startswith("HTTP/") else 0
        self.expected_accept = accept_key(key)

    def send_text(self, text: str):
        import os
        self.sock.sendall(mask_frame(text.encode("utf-8"), mask=os.urandom(4)))

    def recv(self) -> Frame:
        """The next frame from the server (ConnectionError when it closed the connection)."""
        while True:
            got = parse_frame(self.buf, require_mask=False, max_payload=1 << 31)
            if got:
                frame, used = got
                self.buf = self.buf[used:]
                return frame
            chunk = self.sock.recv(1 << 16)
            if not chunk:
                raise ConnectionError("closed")
            self.buf += chunk

    def close(self):
        self.sock.close()
