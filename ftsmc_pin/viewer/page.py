"""The self-contained HTML animation: the scene's commands recorded, packed and written into
one page with meshcat's three.js viewer and the player ``animation.js`` (package data)."""

from __future__ import annotations

import base64
import gzip
import json
from collections.abc import Sequence
from html import escape as html_escape
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

import meshcat
import umsgpack

from ..errors import ViewerError

if TYPE_CHECKING:
    pass


#: Style of the animation page: a full-window viewer, the error line and the time readout.
_PAGE_CSS = (
    "body{margin:0}#meshcat-pane{width:100vw;height:100vh;overflow:hidden}"
    "#ftsmc-error{position:fixed;top:1em;left:1em;color:#b00;font:16px sans-serif}"
    "#ftsmc-time{position:fixed;top:0.5em;left:0.5em;padding:0.15em 0.5em;"
    "background:rgba(20,20,30,0.65);color:#fff;font:bold 20px monospace;border-radius:4px}"
)


def player_js() -> str:
    """The page's player, ``animation.js`` (package data): inflates the scene, applies it,
    seeks to ``#t=`` and keeps the time readout."""
    return resources.files(__package__).joinpath("animation.js").read_text(encoding="utf-8")


#: zlib level of the page's blobs: 1 compresses about 2.5 times faster than 6, for a page
#: about 5 % larger (measured on tiago's page).
_GZIP_LEVEL = 1

#: Strings and byte strings at least this long inside a recorded command (mesh files, texture
#: images, vertex buffers) are stored once per page however many actors and ghosts use them.
_SHARED_MIN_BYTES = 4096


def _large_payloads(value: object, out: list[bytes]) -> list[bytes]:
    """The long str / bytes / array payloads of a lowered command, in msgpack packing order."""
    if isinstance(value, dict):
        for item in value.values():  # umsgpack packs a dict in items() order
            _large_payloads(item, out)
    elif isinstance(value, (list, tuple)):
        for item in value:
            _large_payloads(item, out)
    elif isinstance(value, str):
        if len(value) >= _SHARED_MIN_BYTES:
            out.append(value.encode("utf-8"))
    elif isinstance(value, (bytes, bytearray)):
        if len(value) >= _SHARED_MIN_BYTES:
            out.append(bytes(value))
    elif isinstance(value, umsgpack.Ext):
        if len(value.data) >= _SHARED_MIN_BYTES:
            out.append(bytes(value.data))
    return out


def _split_packed(packed: bytes, payloads: Sequence[bytes]) -> list[bytes]:
    """``packed`` cut around the raw bytes of each payload: [head, payload, between, ...].

    msgpack stores str, bin and ext payloads verbatim after a length header, so each payload
    is a contiguous slice of the packed command; pieces at odd indices are the payloads.
    """
    pieces: list[bytes] = []
    pos = 0
    for payload in payloads:
        at = packed.find(payload, pos)
        if at < 0:  # not verbatim (cannot happen with umsgpack): keep it inline
            continue
        pieces += [packed[pos:at], payload]
        pos = at + len(payload)
    pieces.append(packed[pos:])
    return pieces


class _SceneRecorder:
    """Stands in for meshcat's ViewerWindow: keeps the commands and writes them as HTML.

    It keeps the scene with the semantics of meshcat's server (a later ``set_object`` replaces
    an object and drops its properties, the last ``set_transform`` wins), so the page it writes
    is what a browser connected to a server would show, without starting one. Floats are
    packed in single precision, each long payload (a mesh file: every actor and ghost loads
    the same ones) is stored once, and everything is gzip-compressed, to keep the file small.
    """

    def __init__(self) -> None:
        self._nodes: dict[str, dict] = {}
        self._animation: list[bytes] | None = None

    def send(self, command: object) -> None:
        data = command.lower()
        packed = umsgpack.packb(data, force_float_precision="single")
        pieces = _split_packed(packed, _large_payloads(data, []))
        kind = data["type"]
        if kind == "set_animation":
            self._animation = pieces
            return
        path = data["path"]
        if kind == "delete":
            for key in [k for k in self._nodes if k == path or k.startswith(path + "/")]:
                del self._nodes[key]
            return
        node = self._nodes.setdefault(path, {"object": None, "properties": [], "transform": None})
        if kind == "set_object":
            node["object"] = pieces
            node["properties"] = []
        elif kind == "set_property":
            node["properties"].append(pieces)
        elif kind == "set_transform":
            node["transform"] = pieces
        else:
            raise ViewerError(f"cannot record the meshcat command {kind!r} in an HTML file")

    def paths(self) -> list[str]:
        """Paths of the recorded scene nodes."""
        return list(self._nodes)

    def _pieces(self) -> list[list[bytes]]:
        out: list[list[bytes]] = []
        for node in self._nodes.values():
            if node["object"] is not None:
                out.append(node["object"])
            out.extend(node["properties"])
            if node["transform"] is not None:
                out.append(node["transform"])
        if self._animation is not None:
            out.append(self._animation)
        return out

    def commands(self) -> list[bytes]:
        """The packed commands, in the order a server would replay them."""
        return [b"".join(pieces) for pieces in self._pieces()]

    def packed_page_data(self) -> tuple[list[bytes], list[list[tuple[int, int, int]]]]:
        """(blobs, commands): blob 0 holds the small pieces end to end, blobs 1… the distinct
        long payloads; command i is the concatenation of its (blob, offset, length) slices."""
        inline = bytearray()
        shared: dict[bytes, int] = {}
        blobs: list[bytes] = [b""]
        commands: list[list[tuple[int, int, int]]] = []
        for pieces in self._pieces():
            refs = []
            for i, piece in enumerate(pieces):
                if i % 2:  # a long payload
                    if piece not in shared:
                        shared[piece] = len(blobs)
                        blobs.append(piece)
                    refs.append((shared[piece], 0, len(piece)))
                elif piece:
                    refs.append((0, len(inline), len(piece)))
                    inline += piece
            commands.append(refs)
        blobs[0] = bytes(inline)
        return blobs, commands

    def html(self, title: str = "ftsmc_pin", time_offset: float | None = None) -> str:
        """A self-contained page: three.js/meshcat inline, the scene, a seek hook.

        The scene travels as gzip-compressed blobs (base64) that the page inflates with the
        browser's ``DecompressionStream`` (Chrome/Edge 80+, Firefox 113+, Safari 16.4+), then
        applies the commands in order. Opening ``animation.html#t=2.5`` pauses the animation at
        t = 2.5 s (for screenshots). Once loaded, ``window.ftsmcReady`` is true and
        ``<body data-ftsmc>`` is "ready", or "error" with the error shown on the page (a command
        that throws does not stop the others).

        With ``time_offset`` [s] (the run's time at the animation's first frame) the page shows
        a time readout ``t = 2.50 s`` at its top left (``<div id="ftsmc-time">``), redrawn at
        every animation frame, while playing, after a seek and on opening with ``#t=``.
        """
        main_js = (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text()
        blobs, commands = self.packed_page_data()
        blob_text = ",\n".join(
            '"' + base64.b64encode(gzip.compress(b, _GZIP_LEVEL, mtime=0)).decode("ascii") + '"'
            for b in blobs
        )
        t0 = "null" if time_offset is None else repr(float(time_offset))
        readout = "" if time_offset is None else '<div id="ftsmc-time">t = ? s</div>\n'
        return (
            "<!DOCTYPE html>\n<html>\n<head><meta charset=utf-8><title>"
            + html_escape(title)
            + "</title>\n<style>"
            + _PAGE_CSS
            + "</style></head>\n<body>\n"
            '<div id="meshcat-pane"></div>\n'
            + readout
            + "<script>\n"
            + main_js
            + "\n</script>\n<script>\n"
            'var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));\n'
            "var ftsmcBlobs = [\n" + blob_text + "\n];\n"
            "var ftsmcCommands = " + json.dumps(commands, separators=(",", ":")) + ";\n"
            "var ftsmcT0 = " + t0 + ";\n" + player_js() + "</script>\n</body>\n</html>\n"
        )
