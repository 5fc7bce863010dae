"""A minimal headless viser protocol client for load tests: connect, read the GUI, set values.

It speaks viser 1.1's wire format (server frames: 16-byte header, zstd-compressed msgpack, raw
buffers; client frames: plain msgpack via viser's own message classes), so twenty of them cost far
less than twenty browsers.
"""

from __future__ import annotations

import asyncio

import msgspec
import viser
import websockets
import zstandard
from viser import _messages


def encode(message) -> bytes:
    """A client-to-server frame: the message's serializable dict as msgpack (what the JS client sends)."""
    return msgspec.msgpack.encode(message.as_serializable_dict([]))


class ViserTestClient:
    def __init__(self, url: str) -> None:
        self.ws_url = url.replace("http://", "ws://").rstrip("/")
        self.ws = None
        self.labels: dict[str, str] = {}  # GUI label -> uuid
        self.contents: dict[str, str] = {}  # markdown uuid -> latest content
        self.updates = 0
        self.notices: list[str] = []  # notification titles and bodies received
        self._dz = zstandard.ZstdDecompressor()

    async def __aenter__(self):
        self.ws = await websockets.connect(self.ws_url, subprotocols=[f"viser-v{viser.__version__}"], max_size=None,
                                           open_timeout=20)
        cam = _messages.ViewerCameraMessage(wxyz=(1.0, 0.0, 0.0, 0.0), position=(2.0, -2.0, 1.5), fov=1.0,
                                            near=0.01, far=100.0, image_height=720, image_width=1280,
                                            look_at=(0.0, 0.0, 0.5), up_direction=(0.0, 0.0, 1.0))
        await self.ws.send(encode(cam))
        return self

    async def __aexit__(self, *exc):
        await self.ws.close()

    def _ingest(self, raw: bytes) -> None:
        n = int.from_bytes(raw[:8], "little")
        c = int.from_bytes(raw[8:16], "little")
        inner = msgspec.msgpack.decode(self._dz.decompress(raw[16 : 16 + c], max_output_size=n))
        for m in inner["messages"]:
            t = m.get("type", "")
            props = m.get("props") or {}
            if t.startswith("Gui") and "label" in props and "uuid" in m:
                self.labels.setdefault(props["label"], m["uuid"])
            if t == "GuiMarkdownMessage":
                self.contents[m["uuid"]] = props.get("_markdown") or props.get("content") or ""
            if t.startswith("Notification"):
                self.notices.append(f"{m.get('props', {}).get('title', m.get('title', ''))}: "
                                    f"{m.get('props', {}).get('body', m.get('body', ''))}")
            if t == "GuiUpdateMessage":
                self.updates += 1
                up = m.get("updates", {})
                for key in ("_markdown", "content"):
                    if key in up:
                        self.contents[m["uuid"]] = up[key]

    async def pump(self, seconds: float) -> None:
        """Read whatever arrives for ``seconds``."""
        loop = asyncio.get_running_loop()
        end = loop.time() + seconds
        while (left := end - loop.time()) > 0:
            try:
                raw = await asyncio.wait_for(self.ws.recv(), left)
            except TimeoutError:
                return
            self._ingest(raw)

    async def wait_for(self, pred, timeout: float = 20.0):
        """Read messages until ``pred()`` holds (checked after each one) or ``timeout`` s pass."""
        loop = asyncio.get_running_loop()
        end = loop.time() + timeout
        while True:
            v = pred()
            if v:
                return v
            left = end - loop.time()
            if left <= 0:
                raise TimeoutError("condition not met")
            try:
                raw = await asyncio.wait_for(self.ws.recv(), left)
            except TimeoutError:
                continue
            self._ingest(raw)

    async def set_value(self, label: str, value) -> None:
        uuid = self.labels[label]
        await self.ws.send(encode(_messages.GuiUpdateMessage(uuid, {"value": value})))

    def notice_containing(self, needle: str) -> str | None:
        return next((n for n in self.notices if needle in n), None)

    def markdown_containing(self, needle: str) -> str | None:
        for text in self.contents.values():
            if needle in text:
                return text
        return None
