"""Benchmark of tracing a big painted floor: a 12000 x 12000 drawing at 0.5 mm a pixel (6 m square).

The drawing: a figure-eight of 19 mm tape (38 pixels) spanning the image, its strokes crossing at 90°,
and a 1.5 m loop beside it, drawn antialiased with OpenCV; read as reflectance (float32, 576 MB, as
:func:`opencsi.floors.painted.read_reflectance` gives it). Figures (medians of ``--repeats``), each
beside its anchor measured in the same run:

- :func:`~opencsi.floors.painted.trace_lines` of the drawing: wall seconds (target <= 10 s), beside one
  pass over the image (``reflectance.min()``, the least any tracer must read), as a ratio;
- the trace's own peak memory above the reflectance it is handed (the process's resident high-water
  mark, reset before the trace through ``/proc/self/clear_refs``; target <= 500 MB), beside the
  reflectance's own size.

Run: ``nice -n 10 python -m tests.benchmarks.bench_trace [--repeats 3] [--quick]`` (``--quick``: a
6000 x 6000 drawing at 1 mm, the same floor).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

import numpy as np

from opencsi.floors.painted import trace_lines

SIZE_PX = 12000
PIXEL_M = 0.0005
TAPE_M = 0.019


def drawing(size_px: int, pixel_m: float) -> np.ndarray:
    """The benchmark's floor as reflectance ``[size, size]`` float32 (see the module)."""
    import cv2

    img = np.full((size_px, size_px), 255, np.uint8)
    t = np.linspace(0.0, 2 * math.pi, 8001)
    c, a = 0.42 * size_px, 0.36 * size_px
    eight = np.column_stack([c + a * np.sin(t), size_px / 2 + a * np.sin(t) * np.cos(t)])
    loop = np.column_stack(
        [0.86 * size_px + 0.1 * size_px * np.cos(t), 0.2 * size_px + 0.1 * size_px * np.sin(t)]
    )
    width = int(round(TAPE_M / pixel_m))
    for pts in (eight, loop):
        cv2.polylines(img, [np.rint(pts * 16).astype(np.int32)], True, 0, width, cv2.LINE_AA, shift=4)
    out = img.astype(np.float32)
    out /= 255.0
    return out


def _rss_kb(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise OSError(f"/proc/self/status has no {field}")


def traced_peak_mb(refl: np.ndarray, pixel_m: float) -> float | None:
    """The trace's peak resident memory above what the process held before it (MB), or None where the
    high-water mark cannot be reset (not Linux)."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
        before = _rss_kb("VmRSS")
        trace_lines(refl, pixel_m)
        return (_rss_kb("VmHWM") - before) / 1024.0
    except OSError:
        return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    size, px = (6000, 0.001) if args.quick else (SIZE_PX, PIXEL_M)
    refl = drawing(size, px)
    lines = trace_lines(refl, px)  # warm: imports, caches
    trace_s, pass_s = [], []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        float(refl.min())
        pass_s.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        trace_lines(refl, px)
        trace_s.append(time.perf_counter() - t0)
    peak = traced_peak_mb(refl, px)
    tr, ps = statistics.median(trace_s), statistics.median(pass_s)
    lengths = ", ".join(f"{float(np.linalg.norm(np.diff(ln, axis=0), axis=1).sum()):.2f}" for ln in lines)
    print(f"drawing {size} x {size} px at {px * 1000:g} mm: {len(lines)} lines traced ({lengths} m)")
    print(
        f"trace_lines: {tr:.2f} s (target <= 10 s); one pass over the image {ps:.3f} s: ratio {tr / ps:.0f}"
    )
    image_mb = refl.nbytes / 2**20
    if peak is None:
        print(f"trace peak memory: not measurable here (no /proc/self/clear_refs); image {image_mb:.0f} MB")
    else:
        print(f"trace peak memory above the image: {peak:.0f} MB (target <= 500 MB); image {image_mb:.0f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
