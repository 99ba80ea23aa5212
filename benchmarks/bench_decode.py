"""PNG decoding on the server: PIL (what ``serve.images`` uses since issue 21) against
OpenCV/libpng (what it used before), one process, the same frames, plus the cost of a PNG
whose IDAT stream inflates far past its rows.

Why: libpng finishes inflating the IDAT stream after the last row (to check its checksum),
so a camera-sized depth PNG with 4 MB of compressed zeros behind its rows cost tens of
seconds of CPU per request; PIL stops at the last row. This prints what the switch costs
on ordinary frames (ratios in one process, so the machine's load cancels out).

    python benchmarks/bench_decode.py [--repeats 30] [--tail-gb 1]
"""

from __future__ import annotations

import argparse
import statistics
import struct
import time
import zlib

import cv2
import numpy as np

from compassnav.serve.images import decode_depth, decode_rgb, encode_depth, encode_rgb

W, H = 1920, 1080


def frames(seed: int = 0) -> tuple[bytes, bytes, np.ndarray]:
    """An RGB and a depth PNG of the default camera size with realistic structure."""
    rng = np.random.default_rng(seed)
    ramp = np.linspace(0.5, 6.0, W, dtype=np.float32)[None, :] + np.linspace(0, 2, H, dtype=np.float32)[:, None]
    depth = ramp + rng.normal(0, 0.01, (H, W)).astype(np.float32)
    rgb = np.clip(ramp[..., None] * 30 + rng.normal(0, 6, (H, W, 3)), 0, 255).astype(np.uint8)
    mm = np.clip(np.rint(depth * 1000), 0, 65535).astype(np.uint16)
    return encode_rgb(rgb, "PNG"), encode_depth(depth), mm


def inflating_tail(mm: np.ndarray, tail_bytes: int) -> bytes:
    """A valid 16-bit PNG of ``mm`` whose IDAT goes on with ``tail_bytes`` of compressed zeros."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    rows = b"".join(b"\0" + mm[y].astype(">u2").tobytes() for y in range(mm.shape[0]))
    z = zlib.compressobj(9)
    stream = z.compress(rows) + z.flush(zlib.Z_FULL_FLUSH)
    block = 1 << 24
    unit = z.compress(b"\0" * block) + z.flush(zlib.Z_FULL_FLUSH)
    stream += unit * (tail_bytes // block) + z.flush()
    ihdr = struct.pack(">IIBBBBB", mm.shape[1], mm.shape[0], 16, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", stream) + chunk(b"IEND", b"")


def median_ms(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1000 * statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--tail-gb", type=float, default=1.0, help="GB of zeros behind the bomb's rows")
    args = ap.parse_args()
    rgb_png, depth_png, mm = frames()
    px = W * H
    buf = lambda b: np.frombuffer(b, np.uint8)  # noqa: E731
    rows = [
        ("depth PNG", median_ms(lambda: decode_depth(depth_png, (W, H), px), args.repeats),
         median_ms(lambda: cv2.imdecode(buf(depth_png), cv2.IMREAD_UNCHANGED), args.repeats)),
        ("RGB PNG", median_ms(lambda: decode_rgb(rgb_png, (W, H), px), args.repeats),
         median_ms(lambda: cv2.cvtColor(cv2.imdecode(buf(rgb_png), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB),
                   args.repeats)),
    ]
    bomb = inflating_tail(mm, int(args.tail_gb * (1 << 30)))
    rows.append((f"depth PNG + {args.tail_gb:g} GB inflating tail ({len(bomb) / 1e6:.1f} MB)",
                 median_ms(lambda: decode_depth(bomb, (W, H), px), 3),
                 median_ms(lambda: cv2.imdecode(buf(bomb), cv2.IMREAD_UNCHANGED), 1)))
    print(f"| {W}x{H} | PIL (serve.images) ms | OpenCV/libpng ms | PIL / OpenCV |")
    print("|---|---|---|---|")
    for name, pil, ocv in rows:
        print(f"| {name} | {pil:.1f} | {ocv:.1f} | {pil / ocv:.2f} |")


if __name__ == "__main__":
    main()
