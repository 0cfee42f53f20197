"""Minimal PNG encoder/decoder (8-bit grey or RGB, no interlace), zlib only — no image library.

:func:`encode_png` writes filter type 0 rows; :func:`decode_png` reads what it writes (and any
8-bit grey/RGB PNG using filter types 0–4), checking every chunk CRC.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

from ..errors import DataError

__all__ = ["encode_png", "decode_png", "to_uint8"]

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_COLOUR_TYPES = {0: 1, 2: 3}      # PNG colour type → channels


def to_uint8(image) -> np.ndarray:
    """Map floats in [0, 1] to 0..255 (clipped, rounded)."""
    return np.round(np.clip(np.asarray(image, dtype=np.float64), 0.0, 1.0) * 255.0).astype(np.uint8)


def _chunk(tag: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))


def encode_png(pixels) -> bytes:
    """PNG bytes of a uint8 image ``(H, W)`` (grey) or ``(H, W, 3)`` (RGB)."""
    a = np.asarray(pixels)
    if a.dtype != np.uint8 or a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] != 3):
        raise DataError(f"PNG pixels must be uint8 (H, W) or (H, W, 3), got {a.dtype} {a.shape}")
    h, w = a.shape[:2]
    colour_type = 0 if a.ndim == 2 else 2
    rows = a.reshape(h, -1)
    raw = np.concatenate([np.zeros((h, 1), np.uint8), rows], axis=1).tobytes()
    header = struct.pack(">IIBBBBB", w, h, 8, colour_type, 0, 0, 0)
    return (_SIGNATURE + _chunk(b"IHDR", header) + _chunk(b"IDAT", zlib.compress(raw, 9))
            + _chunk(b"IEND", b""))


def _paeth(a, b, c):
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    return a if pa <= pb and pa <= pc else (b if pb <= pc else c)


def decode_png(data: bytes) -> np.ndarray:
    """uint8 image from PNG bytes (8-bit grey or RGB); raises DataError on a bad CRC or layout."""
    if not data.startswith(_SIGNATURE):
        raise DataError("not a PNG file (bad signature)")
    pos, idat, header = len(_SIGNATURE), [], None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        tag, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length:pos + 12 + length])
        if zlib.crc32(tag + body) != crc:
            raise DataError(f"PNG chunk {tag!r}: CRC mismatch")
        if tag == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif tag == b"IDAT":
            idat.append(body)
        elif tag == b"IEND":
            break
        pos += 12 + length
    if header is None:
        raise DataError("PNG without IHDR")
    w, h, depth, colour_type, _, _, interlace = header
    if depth != 8 or colour_type not in _COLOUR_TYPES or interlace:
        raise DataError(f"unsupported PNG layout: depth {depth}, colour type {colour_type}, "
                        f"interlace {interlace}")
    bpp = _COLOUR_TYPES[colour_type]
    raw = zlib.decompress(b"".join(idat))
    stride = w * bpp
    out = np.zeros((h, stride), np.uint8)
    prev = np.zeros(stride, np.int64)
    for i in range(h):
        f = raw[i * (stride + 1)]
        line = np.frombuffer(raw, np.uint8, stride, i * (stride + 1) + 1).astype(np.int64)
        if f == 0:
            cur = line
        elif f == 2:
            cur = (line + prev) % 256
        else:
            cur = np.zeros(stride, np.int64)
            for x in range(stride):
                a = cur[x - bpp] if x >= bpp else 0
                c = prev[x - bpp] if x >= bpp else 0
                pred = {1: a, 3: (a + prev[x]) // 2, 4: _paeth(a, prev[x], c)}.get(int(f))
                if pred is None:
                    raise DataError(f"PNG row {i}: unknown filter type {f}")
                cur[x] = (line[x] + pred) % 256
        out[i] = cur
        prev = cur
    return out.reshape(h, w) if bpp == 1 else out.reshape(h, w, bpp)
