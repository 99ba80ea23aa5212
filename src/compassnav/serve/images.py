"""The wire format of a robot's frames: RGB as JPEG or PNG, depth as a 16-bit PNG in
millimetres (0 = no return), the convention of ROS depth cameras (``16UC1``).

Decoding is defensive: the format is sniffed from the bytes (never from a client's
file name or content type) and PIL reads the header's size and mode, checked against the
limit and the session's camera *before* any pixel is decompressed, so a decompression bomb
costs a few bytes of parsing. JPEG pixels are decoded by OpenCV (about twice as fast as
PIL at 1920x1080). PNG pixels are decoded by PIL, which stops inflating once the header's
rows are filled: libpng (OpenCV) goes on inflating whatever follows in the IDAT stream to
check its checksum, so a PNG of the camera's size whose IDAT carried a few megabytes of
compressed zeros cost tens of seconds of CPU per request (benchmarks/README.md, bench_serve).
Every refusal is an :class:`ImageError` with a message for the client.
"""

from __future__ import annotations

import io
import warnings

import cv2
import numpy as np
from PIL import Image

MM_PER_M = 1000.0
MAX_DEPTH_MM = 65535
"""The largest depth a 16-bit PNG carries (65.535 m); farther returns are sent as 0."""
MIN_PLAUSIBLE_FARTHEST_MM = 100
"""A depth frame whose farthest return is nearer than this (10 cm) was sent in metres, not
millimetres (a room 4 m deep arrives as values up to 4): refused, or every floor point would
sit under the camera and no candidate would be offered."""

RGB_FORMATS = ("JPEG", "PNG")
PNG_COMPRESSION = 1
"""zlib level of the PNGs we write: level 1 is ~3x faster than the default and ~10% larger."""

_PNG_FILTER = getattr(cv2, "IMWRITE_PNG_FILTER", None)  # OpenCV >= 4.11
RGB_PNG_FILTER = getattr(cv2, "IMWRITE_PNG_FILTER_SUB", None)
DEPTH_PNG_FILTER = getattr(cv2, "IMWRITE_PNG_FILTER_UP", None)
"""One fixed PNG row filter instead of libpng's per-row choice among all five
(1920x1080, one core, the same frames): an RGB PNG encodes ~40% faster at the same size; a
depth PNG encodes 2-4x faster, within +-15% of the size, and decodes ~1.5-2x faster
(benchmarks/README.md, bench_serve.py)."""


def _png_params(row_filter: int | None) -> list[int]:
    params = [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESSION]
    if _PNG_FILTER is not None and row_filter is not None:
        params += [_PNG_FILTER, row_filter]
    return params


class ImageError(ValueError):
    """A frame the server cannot use (the message says why)."""


def _open(data: bytes, what: str, formats: tuple[str, ...], size: tuple[int, int] | None,
          max_pixels: int) -> Image.Image:
    if not data:
        raise ImageError(f"{what} is empty")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            img = Image.open(io.BytesIO(data), formats=list(formats))
    except (OSError, SyntaxError, Image.DecompressionBombWarning, Image.DecompressionBombError) as exc:
        raise ImageError(f"{what} is not a readable {' or '.join(formats)} image ({type(exc).__name__})") from None
    w, h = img.size
    if w * h > max_pixels:
        raise ImageError(f"{what} is {w}x{h}: more than the server's {max_pixels} pixels")
    if size is not None and (w, h) != size:
        raise ImageError(f"{what} is {w}x{h}, the session's camera is {size[0]}x{size[1]}")
    return img


CORRUPT = "could not be decoded (truncated or corrupt pixel data)"


def _jpeg_pixels(data: bytes, what: str, size: tuple[int, int]) -> np.ndarray:
    """(H, W, 3) uint8 RGB of a JPEG, decoded by OpenCV."""
    bgr = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
    if bgr is None or bgr.shape[1::-1] != tuple(size):
        raise ImageError(f"{what} {CORRUPT}")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def _png_pixels(img: Image.Image, what: str) -> np.ndarray:
    """The pixels of an opened PNG, decoded by PIL: it inflates only the header's rows."""
    try:
        img.load()
    except (OSError, SyntaxError, ValueError, EOFError) as exc:  # truncated or corrupt IDAT
        raise ImageError(f"{what} {CORRUPT} ({type(exc).__name__})") from None
    return np.asarray(img)


def decode_rgb(data: bytes, size: tuple[int, int] | None, max_pixels: int, what: str = "rgb") -> np.ndarray:
    """(H, W, 3) uint8 from JPEG or PNG bytes (of exactly ``size`` = (width, height) if given)."""
    img = _open(data, what, RGB_FORMATS, size, max_pixels)
    if img.mode not in ("RGB", "L", "RGBA", "P"):
        raise ImageError(f"{what} has mode {img.mode}; send 8-bit RGB")
    if img.format == "JPEG":
        return _jpeg_pixels(data, what, img.size)
    pixels = _png_pixels(img, what)
    if img.mode != "RGB":
        pixels = np.asarray(img.convert("RGB"))
    return np.ascontiguousarray(pixels, dtype=np.uint8)


def decode_depth(data: bytes, size: tuple[int, int], max_pixels: int) -> np.ndarray:
    """(H, W) float32 metres (0 = no return) from a 16-bit PNG of millimetres."""
    img = _open(data, "depth", ("PNG",), size, max_pixels)
    if img.mode not in ("I;16", "I;16B", "I;16L"):
        raise ImageError(f"depth has mode {img.mode}; send a 16-bit grayscale PNG of millimetres")
    mm = _png_pixels(img, "depth")
    if mm.dtype.kind != "u" or mm.dtype.itemsize != 2 or mm.ndim != 2:
        raise ImageError("depth must be one channel of 16-bit millimetres")
    farthest = int(mm.max())
    if 0 < farthest < MIN_PLAUSIBLE_FARTHEST_MM:
        raise ImageError(f"depth's farthest return is {farthest} mm: is it in metres? send millimetres "
                         "(metres x 1000, 0 = no return)")
    return mm.astype(np.float32) / np.float32(MM_PER_M)


def encode_rgb(rgb: np.ndarray, fmt: str = "PNG", quality: int = 90) -> bytes:
    """JPEG or PNG bytes of an (H, W, 3) uint8 image."""
    if fmt.upper() not in RGB_FORMATS:
        raise ValueError(f"unknown image format {fmt!r}; expected one of {RGB_FORMATS}")
    bgr = cv2.cvtColor(np.ascontiguousarray(rgb, dtype=np.uint8), cv2.COLOR_RGB2BGR)
    if fmt.upper() == "JPEG":
        return _encoded(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    return _encoded(".png", bgr, _png_params(RGB_PNG_FILTER))


def encode_depth(depth_m: np.ndarray) -> bytes:
    """A 16-bit PNG of millimetres from z-depth in metres (0, NaN, inf and beyond 65.535 m
    become 0 = no return)."""
    d = np.asarray(depth_m, dtype=np.float64)
    mm = np.where(np.isfinite(d) & (d > 0), np.rint(d * MM_PER_M), 0.0)
    mm = np.where(mm > MAX_DEPTH_MM, 0.0, mm).astype(np.uint16)
    return _encoded(".png", mm, _png_params(DEPTH_PNG_FILTER))


def _encoded(ext: str, img: np.ndarray, params: list[int]) -> bytes:
    ok, buf = cv2.imencode(ext, img, params)
    if not ok:
        raise ValueError(f"OpenCV could not encode a {img.shape} {img.dtype} image as {ext}")
    return buf.tobytes()
