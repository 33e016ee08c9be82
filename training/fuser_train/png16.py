"""Pure numpy/zlib decoder for 16-bit grayscale PNG depth images (no PIL needed).

Supports non-interlaced PNGs with colour type 0 (grayscale) at bit depth 16 (also 8) and
all five row filters. Paeth/Average filters depend on the left neighbour in the same row,
so the reconstruction runs as a wavefront over anti-diagonals (pixel (y, x) depends only on
(y, x-1), (y-1, x), (y-1, x-1)), vectorised over all pixels of a diagonal.
"""
import os
import struct
import zlib

import numpy as np

_MAGIC = b"\x89PNG\r\n\x1a\n"


def read_png_gray(path):
    """Return a grayscale PNG as a (H, W) uint16 (16-bit) or uint8 (8-bit) array."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path}: PNG file not found")
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != _MAGIC:
        raise ValueError(f"{path}: not a PNG file")
    pos, ihdr, idat = 8, None, []
    while pos + 8 <= len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        ctype = data[pos + 4:pos + 8]
        chunk = data[pos + 8:pos + 8 + length]
        if len(chunk) != length:
            raise ValueError(f"{path}: PNG chunk {ctype!r} truncated")
        pos += 12 + length
        if ctype == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", chunk)
        elif ctype == b"IDAT":
            idat.append(chunk)
        elif ctype == b"IEND":
            break
    if ihdr is None or not idat:
        raise ValueError(f"{path}: PNG lacks IHDR or IDAT")
    width, height, depth, color, _, _, interlace = ihdr
    if color != 0 or depth not in (8, 16):
        raise ValueError(f"{path}: only grayscale 8/16-bit PNG supported "
                         f"(colour type {color}, bit depth {depth})")
    if interlace != 0:
        raise ValueError(f"{path}: interlaced PNG not supported")
    try:
        raw = zlib.decompress(b"".join(idat))
    except zlib.error as exc:
        raise ValueError(f"{path}: corrupt PNG image data ({exc})") from None
    bpp = depth // 8
    stride = width * bpp + 1
    if len(raw) < stride * height:
        raise ValueError(f"{path}: PNG image data too short")
    rows = np.frombuffer(raw, dtype=np.uint8, count=stride * height).reshape(height, stride)
    filters = rows[:, 0]
    if filters.max(initial=0) > 4:
        raise ValueError(f"{path}: invalid PNG filter type {int(filters.max())}")
    recon = _unfilter(rows[:, 1:].reshape(height, width, bpp), filters)
    if bpp == 2:
        return (recon[:, :, 0].astype(np.uint16) << 8) | recon[:, :, 1].astype(np.uint16)
    return recon[:, :, 0].copy()


def _unfilter(filt, filters):
    height, width, bpp = filt.shape
    filt = filt.astype(np.int32)
    # Padded with one zero row on top and one zero pixel column on the left.
    out = np.zeros((height + 1, width + 1, bpp), dtype=np.int32)
    simple = np.isin(filters, (0, 2))
    # None/Up rows only depend on the row above; do them row by row when all rows are simple.
    if simple.all():
        for y in range(height):
            prior = out[y, 1:] if filters[y] == 2 else 0
            out[y + 1, 1:] = (filt[y] + prior) & 255
        return out[1:, 1:].astype(np.uint8)
    for k in range(width + height - 1):
        y = np.arange(max(0, k - width + 1), min(height, k + 1))
        x = k - y
        ft = filters[y][:, None]
        f = filt[y, x]
        a = out[y + 1, x]      # left
        b = out[y, x + 1]      # up
        c = out[y, x]          # up-left
        p = a + b - c
        pa, pb, pc = np.abs(p - a), np.abs(p - b), np.abs(p - c)
        paeth = np.where((pa <= pb) & (pa <= pc), a, np.where(pb <= pc, b, c))
        pred = np.select([ft == 1, ft == 2, ft == 3, ft == 4],
                         [a, b, (a + b) >> 1, paeth], default=0)
        out[y + 1, x + 1] = (f + pred) & 255
    return out[1:, 1:].astype(np.uint8)
