"""16-bit PNG and float EXR writing: pypng / OpenEXR against the hand-written encoders.

The hand-written encoders (zlib + struct after the PNG and OpenEXR specs) are
what ``skinwrinkles.io.output`` used before; they are kept here, unchanged, for
the comparison. Medians of ``--runs`` encodings of a smooth random image
(height-map-like), seconds; and the file sizes.

Run: ``.venv/bin/python benchmarks/bench_images.py [--runs 5] [--sizes 1024 4096]``
"""

from __future__ import annotations

import argparse
import statistics
import struct
import time
import zlib

import numpy as np

from skinwrinkles.io.output import exr_bytes, png_bytes, to_uint16


def old_png_bytes(a: np.ndarray) -> bytes:
    a = np.ascontiguousarray(a)
    if a.ndim == 2:
        a = a[:, :, None]
    h, w, c = a.shape
    color = {1: 0, 2: 4, 3: 2, 4: 6}[c]
    depth = 16 if a.dtype == np.uint16 else 8
    rows = a.astype(">u2" if depth == 16 else np.uint8).reshape(h, -1).view(np.uint8)
    raw = np.concatenate([np.zeros((h, 1), np.uint8), rows.reshape(h, -1)], axis=1).tobytes()

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(
            ">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", w, h, depth, color, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr)
            + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def old_exr_bytes(img: np.ndarray) -> bytes:
    a = np.asarray(img, dtype=np.float32)
    chans = {"Y": a} if a.ndim == 2 else {"R": a[..., 0], "G": a[..., 1], "B": a[..., 2]}
    names = sorted(chans)
    h, w = a.shape[:2]

    def attr(name: str, typ: str, data: bytes) -> bytes:
        return name.encode() + b"\0" + typ.encode() + b"\0" + struct.pack("<i", len(data)) + data

    chl = b"".join(n.encode() + b"\0" + struct.pack("<iB3xii", 2, 0, 1, 1) for n in names) + b"\0"
    box = struct.pack("<iiii", 0, 0, w - 1, h - 1)
    header = (b"\x76\x2f\x31\x01" + struct.pack("<i", 2)
              + attr("channels", "chlist", chl) + attr("compression", "compression", b"\0")
              + attr("dataWindow", "box2i", box) + attr("displayWindow", "box2i", box)
              + attr("lineOrder", "lineOrder", b"\0")
              + attr("pixelAspectRatio", "float", struct.pack("<f", 1.0))
              + attr("screenWindowCenter", "v2f", struct.pack("<ff", 0.0, 0.0))
              + attr("screenWindowWidth", "float", struct.pack("<f", 1.0)) + b"\0")
    line = 4 * w * len(names)
    first = len(header) + 8 * h
    offsets = np.arange(h, dtype="<u8") * (8 + line) + first
    rows = np.stack([chans[n].astype("<f4") for n in names], axis=1)
    blocks = np.empty((h, 8 + line), np.uint8)
    blocks[:, :4] = np.arange(h, dtype="<i4").view(np.uint8).reshape(h, 4)
    blocks[:, 4:8] = np.full(h, line, "<i4").view(np.uint8).reshape(h, 4)
    blocks[:, 8:] = rows.reshape(h, -1).view(np.uint8)
    return header + offsets.tobytes() + blocks.tobytes()


def image(size: int, channels: int) -> np.ndarray:
    rng = np.random.default_rng(size)
    x = np.linspace(0, 8 * np.pi, size)
    base = 0.5 + 0.4 * np.sin(x)[:, None] * np.cos(1.3 * x)[None, :]
    img = base[:, :, None] + 0.01 * rng.standard_normal((size, size, channels))
    return np.clip(img[:, :, 0] if channels == 1 else img, 0, 1)


def median_s(fn, runs: int) -> tuple[float, int]:
    n = len(fn())
    ts = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1024, 4096])
    a = ap.parse_args()
    print(f"median of {a.runs} runs: seconds (MB)")
    print(f"{'image':22s} {'hand-written':>18s} {'library':>18s}  ratio")
    for size in a.sizes:
        for c, name in ((1, "grey"), (3, "RGB")):
            img = image(size, c)
            u16 = to_uint16(img)
            for what, old, new in [(f"PNG16 {name} {size}", lambda: old_png_bytes(u16),
                                    lambda: png_bytes(u16)),
                                   (f"EXR {name} {size}", lambda: old_exr_bytes(img),
                                    lambda: exr_bytes(img))]:
                to, no = median_s(old, a.runs)
                tn, nn = median_s(new, a.runs)
                print(f"{what:22s} {to:8.3f} ({no / 1e6:6.1f}) {tn:8.3f} ({nn / 1e6:6.1f})"
                      f"  {tn / to:5.2f}")


if __name__ == "__main__":
    main()
