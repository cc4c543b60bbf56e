"""A minimal PNG writer (8-bit RGB), so snapshots need no imaging library."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path


def write_png(path: str | Path, width: int, height: int, rgb: bytes) -> None:
    """Write `rgb` (rows top to bottom, 3 bytes a pixel) as a PNG file."""
    if len(rgb) != width * height * 3:
        raise ValueError("pixel buffer does not match the size")
    stride = width * 3
    raw = b"".join(b"\x00" + rgb[y * stride : (y + 1) * stride] for y in range(height))

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return (
            struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)
        )

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    Path(path).write_bytes(
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(raw, 6))
        + chunk(b"IEND", b"")
    )
