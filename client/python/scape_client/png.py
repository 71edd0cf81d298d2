"""The PNG the client needs, through Pillow (Debian's python3-pil).

Silhouettes travel as 8-bit single-channel PNGs of the camera's size (fitting_service.proto).
This module encodes a mask array as such a PNG, reads a PNG's header (size, channels, bit depth)
to check it before it is sent, and decodes 8-bit PNGs (FrameResult silhouettes, masks read from a
capture folder) to H×W grey arrays, the grey of a multi-channel PNG being the mean of its channels
as in the daemon's DecodeSilhouette (core/silhouette/silhouette.cc).
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np
from PIL import Image

# Channels of each PNG colour type (0 grey, 2 RGB, 3 palette, 4 grey + alpha, 6 RGBA).
_CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}

# Pillow's raw mode of each PNG (bit depth, colour type) (PngImagePlugin._MODES), reversed.
_RAW_MODES = {
    "1": (1, 0), "L;2": (2, 0), "L;4": (4, 0), "L": (8, 0), "I;16B": (16, 0),
    "RGB": (8, 2), "RGB;16B": (16, 2),
    "P;1": (1, 3), "P;2": (2, 3), "P;4": (4, 3), "P": (8, 3),
    "LA": (8, 4), "LA;16B": (16, 4),
    "RGBA": (8, 6), "RGBA;16B": (16, 6),
}


class PngError(ValueError):
    """Bytes that are not a PNG this module can read; the message says what is wrong."""


@dataclass(frozen=True)
class PngHeader:
    """The IHDR chunk of a PNG."""

    width: int  # pixels, > 0
    height: int  # pixels, > 0
    bit_depth: int  # bits per sample: 1, 2, 4, 8 or 16
    color_type: int  # 0 grey, 2 RGB, 3 palette, 4 grey + alpha, 6 RGBA
    interlace: int  # 0 none, 1 Adam7

    @property
    def channels(self) -> int:
        """Samples per pixel once decoded (a palette image decodes to colours, counted as 1)."""
        return _CHANNELS.get(self.color_type, 0)

    @property
    def is_single_channel_8bit(self) -> bool:
        """An 8-bit grey image: the silhouette format the daemon accepts."""
        return self.color_type == 0 and self.bit_depth == 8


def _open(data) -> "tuple[Image.Image, PngHeader]":
    """The lazily opened image (only its header read) and its header; PngError when the bytes
    are not a PNG."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise PngError(f"PNG bytes expected, got {type(data).__name__}")
    try:
        image = Image.open(io.BytesIO(bytes(data)), formats=["PNG"])
    except (OSError, SyntaxError, ValueError) as e:  # PIL.UnidentifiedImageError is an OSError
        raise PngError(f"not a PNG (Pillow cannot read it: {e})") from None
    raw_mode = image.tile[0][3] if image.tile else None
    if raw_mode not in _RAW_MODES:
        raise PngError(f"PNG of an unsupported kind (Pillow raw mode {raw_mode})")
    width, height = image.size
    if width == 0 or height == 0:
        raise PngError(f"PNG of {width}x{height} pixels")
    depth, color = _RAW_MODES[raw_mode]
    return image, PngHeader(width, height, depth, color, int(image.info.get("interlace", 0)))


def read_header(data: bytes) -> PngHeader:
    """The IHDR of a PNG's bytes; PngError when they are not a PNG."""
    return _open(data)[1]


def encode_mask(mask: np.ndarray) -> bytes:
    """An H×W mask (any dtype; non-zero = foreground) as an 8-bit grey PNG, 255 = foreground."""
    a = np.asarray(mask)
    if a.ndim != 2 or a.shape[0] == 0 or a.shape[1] == 0:
        raise ValueError(f"mask must be a non-empty H×W array, got shape {a.shape}")
    return encode_grey(np.where(a != 0, np.uint8(255), np.uint8(0)))


def encode_grey(image: np.ndarray) -> bytes:
    """An H×W uint8 array as an 8-bit grey PNG."""
    a = np.ascontiguousarray(image, dtype=np.uint8)
    if a.ndim != 2:
        raise ValueError(f"image must be H×W, got shape {a.shape}")
    out = io.BytesIO()
    Image.fromarray(a).save(out, format="PNG")  # a 2-D uint8 array is mode "L"
    return out.getvalue()


def _grey(data: bytes) -> np.ndarray:
    """The pixels of an 8-bit PNG as H×W: uint8 for grey, the float mean of the channels for
    more (palette images expanded to RGB first). PngError for other bit depths."""
    image, header = _open(data)
    if header.bit_depth != 8:
        raise PngError(f"{header.bit_depth}-bit PNG: only 8-bit PNGs are decoded")
    try:
        if image.mode == "P":
            image = image.convert("RGB")
        pixels = np.asarray(image)
    except (OSError, SyntaxError, ValueError) as e:
        raise PngError(f"corrupt PNG image data: {e}") from None
    if pixels.ndim == 3:
        return pixels.mean(axis=2)
    return pixels.astype(np.uint8, copy=False)


def decode(data: bytes) -> np.ndarray:
    """The pixels of an 8-bit PNG as H×W uint8: grey as stored; for more channels the mean of
    the channels, truncated. PngError for other bit depths or bytes that do not decode."""
    return _grey(data).astype(np.uint8, copy=False)


def foreground(data: bytes, threshold: float = 127) -> np.ndarray:
    """H×W bool: grey (the unrounded mean of the channels) > threshold, as the daemon reads a
    silhouette (DecodeSilhouette's threshold 127). PngError as decode."""
    return _grey(data) > threshold
