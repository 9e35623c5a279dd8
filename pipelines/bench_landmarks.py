"""Benchmark: landmarks from a large ortho in bounded memory (tiled selection).

1. Synthesises an N x N px ortho (0.5 m, uint8, deflate, 512 px tiled
   GeoTIFF) block by block, so the generator itself stays in bounded memory:
   seamless value noise over four octaves (fields, texture) plus buildings
   (bright or dark rectangles, one chance per 64 px cell), every value a hash
   of the global pixel position, so blocks join without seams. A 10 m DEM
   (smooth hills) covers it.
2. Reads the ortho once, whole, in a fresh process (the yardstick).
3. Runs ``aerial-ldp landmarks`` in a fresh process (1 worker; then a Dask
   LocalCluster of 2 workers), sampling the resident memory of the process
   and all its children every 50 ms: the peak RSS of the process tree.

Targets (docs/frontend.md): peak RSS <= 2 GB and time <= 30 x the read.

Run: ``.venv/bin/python -m pipelines.bench_landmarks [--size 16000] [--count 100]
[--workers 1 2] [--out /tmp/bench_landmarks]``. The rasters stay in ``--out``
(never in the repository).

References
----------
Fischler & Bolles (1981), Sec. IV.E (landmarks located by cross correlation).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

GSD = 0.5
BLOCK = 512
CRS = "EPSG:32610"
X0, Y1 = 500000.0, 4200000.0


def _hash01(ix: np.ndarray, iy: np.ndarray, salt: int) -> np.ndarray:
    """Uniform [0, 1) from integer lattice coordinates (a 32-bit integer hash)."""
    h = (ix.astype(np.uint64) * np.uint64(73856093)) ^ (iy.astype(np.uint64) * np.uint64(19349663))
    h ^= np.uint64(salt * 83492791)
    h = (h ^ (h >> np.uint64(13))) * np.uint64(0x5BD1E995)
    h ^= h >> np.uint64(15)
    return (h & np.uint64(0xFFFFFFFF)).astype(np.float64) / 2.0**32


def _lattice(x: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """1-D lattice index and smoothstep weight of pixel centres ``x`` for a cell size."""
    g = (x + 0.5) / cell
    i = np.floor(g).astype(np.int64)
    f = g - i
    return i, f * f * (3 - 2 * f)


def _value_noise(rows: np.ndarray, cols: np.ndarray, cell: float, salt: int) -> np.ndarray:
    """Seamless value noise on the pixel grid ``rows x cols`` (hashes on the lattice only)."""
    iy, sy = _lattice(rows, cell)
    ix, sx = _lattice(cols, cell)
    ly = np.arange(iy.min(), iy.max() + 2)
    lx = np.arange(ix.min(), ix.max() + 2)
    table = _hash01(lx[None, :], ly[:, None], salt)
    jy, jx = iy - ly[0], ix - lx[0]
    top = table[jy][:, jx] * (1 - sx) + table[jy][:, jx + 1] * sx
    bottom = table[jy + 1][:, jx] * (1 - sx) + table[jy + 1][:, jx + 1] * sx
    return top * (1 - sy[:, None]) + bottom * sy[:, None]


def ortho_block(r0: int, c0: int, h: int, w: int) -> np.ndarray:
    """(h, w) uint8 pixels of the synthetic ortho at rows r0.., columns c0.."""
    rows, cols = np.arange(r0, r0 + h), np.arange(c0, c0 + w)
    v = (0.45 * _value_noise(rows, cols, 256, 1) + 0.25 * _value_noise(rows, cols, 48, 2)
         + 0.18 * _value_noise(rows, cols, 9, 3) + 0.12 * _value_noise(rows, cols, 2.5, 4))
    # buildings: per 64 px cell, a rectangle with probability 0.35 (parameters per cell)
    cy, cx = rows // 64, cols // 64
    ucy, ucx = np.unique(cy), np.unique(cx)
    params = [_hash01(ucx[None, :], ucy[:, None], s) for s in range(5, 11)]
    has, bx0, by0, bw, bh, roof = (p[cy - ucy[0]][:, cx - ucx[0]] for p in params)
    bx0, by0 = 4 + 20 * bx0, 4 + 20 * by0
    bw, bh = 10 + 28 * bw, 10 + 28 * bh
    u = (cols - cx * 64)[None, :]
    t = (rows - cy * 64)[:, None]
    inside = (has < 0.35) & (u >= bx0) & (u < bx0 + bw) & (t >= by0) & (t < by0 + bh)
    v = np.where(inside, 0.15 + 0.8 * roof, v)
    return np.clip(v * 255.0, 0, 255).astype(np.uint8)


def write_world(root: Path, size: int) -> tuple[Path, Path]:
    """The ortho (written block by block) and the DEM; reused when present."""
    import rasterio
    from affine import Affine
    from rasterio.windows import Window

    root.mkdir(parents=True, exist_ok=True)
    ortho, dem = root / f"ortho_{size}.tif", root / f"dem_{size}.tif"
    if not ortho.exists():
        tmp = ortho.with_suffix(".part.tif")
        with rasterio.open(tmp, "w", driver="GTiff", width=size, height=size, count=1,
                           dtype="uint8", crs=CRS, transform=Affine(GSD, 0, X0, 0, -GSD, Y1),
                           tiled=True, blockxsize=BLOCK, blockysize=BLOCK, compress="deflate",
                           BIGTIFF="IF_SAFER") as ds:
            for r in range(0, size, BLOCK):
                for c in range(0, size, BLOCK):
                    h, w = min(BLOCK, size - r), min(BLOCK, size - c)
                    ds.write(ortho_block(r, c, h, w), 1, window=Window(c, r, w, h))
        tmp.rename(ortho)
    if not dem.exists():
        cell = 10.0
        n = int(np.ceil(size * GSD / cell)) + 2
        yy, xx = np.mgrid[0:n, 0:n] * cell
        z = 100 + 40 * np.sin(xx / 900.0) * np.cos(yy / 1300.0) + 0.004 * xx
        with rasterio.open(dem, "w", driver="GTiff", width=n, height=n, count=1, dtype="float32",
                           crs=CRS, transform=Affine(cell, 0, X0 - cell, 0, -cell, Y1 + cell)) as ds:
            ds.write(z.astype(np.float32), 1)
    return ortho, dem


def measure(cmd: list[str]) -> dict:
    """Wall time and peak RSS (sum over the process and its children, 50 ms samples)."""
    import psutil

    t = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    ps = psutil.Process(proc.pid)
    peak = 0
    while proc.poll() is None:
        try:
            procs = [ps, *ps.children(recursive=True)]
            rss = 0
            for p in procs:
                try:
                    rss += p.memory_info().rss
                except psutil.NoSuchProcess:
                    pass
            peak = max(peak, rss)
        except psutil.NoSuchProcess:
            pass
        time.sleep(0.05)
    out = proc.stdout.read()
    wall = time.perf_counter() - t
    if proc.returncode != 0:
        raise SystemExit(f"failed ({proc.returncode}): {' '.join(cmd)}")
    return {"wall_s": wall, "peak_rss_gb": peak / 1e9, "stdout": out.strip()}


_READ = """
import sys, time, rasterio
t = time.perf_counter()
with rasterio.open(sys.argv[1]) as ds:
    a = ds.read(1)
print(time.perf_counter() - t, a.nbytes)
"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pipelines.bench_landmarks")
    parser.add_argument("--size", type=int, default=16000, help="ortho side, px")
    parser.add_argument("--count", type=int, default=100, help="landmarks wanted")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--out", default="/tmp/bench_landmarks")
    args = parser.parse_args(argv)
    root = Path(args.out)
    t = time.perf_counter()
    ortho, dem = write_world(root, args.size)
    gb = ortho.stat().st_size / 1e9
    print(f"ortho {args.size} x {args.size} px ({gb:.2f} GB deflate) ready in "
          f"{time.perf_counter() - t:.0f} s: {ortho}", flush=True)
    read = measure([sys.executable, "-c", _READ, str(ortho)])
    read_s = float(read["stdout"].split()[0])
    print(f"read once (whole, fresh process): {read_s:.1f} s, peak RSS {read['peak_rss_gb']:.2f} GB",
          flush=True)
    exe = str(Path(sys.executable).parent / "aerial-ldp")
    rows = []
    for w in args.workers:
        out = root / f"db_{args.size}_{args.count}_w{w}.gpkg"
        for p in (out, out.with_name(out.stem + ".chips.npy")):
            p.unlink(missing_ok=True)
        r = measure([exe, "landmarks", str(ortho), "--dem", str(dem), "--out", str(out),
                     "--count", str(args.count), "--workers", str(w), "--no-progress", "--json"])
        n = json.loads(r["stdout"].splitlines()[-1])["landmarks"]
        rows.append({"workers": w, "landmarks": n, **r, "over_read": r["wall_s"] / read_s})
        print(f"workers {w}: {r['wall_s']:.1f} s ({r['wall_s'] / read_s:.1f} x the read), peak RSS "
              f"{r['peak_rss_gb']:.2f} GB, {n} landmarks", flush=True)
    result = {"size_px": args.size, "ortho_gb": gb, "read_s": read_s,
              "read_peak_rss_gb": read["peak_rss_gb"], "runs": rows}
    (root / f"bench_landmarks_{args.size}_{args.count}.json").write_text(json.dumps(result, indent=2))
    print(f"\n| {args.size} x {args.size} px ortho ({gb:.2f} GB), count {args.count} | wall s | "
          "/ read once | peak RSS (process tree) GB | landmarks |")
    print("|---|---|---|---|---|")
    print(f"| read once, whole (rasterio) | {read_s:.1f} | 1.0 | {read['peak_rss_gb']:.2f} | |")
    for r in rows:
        print(f"| `aerial-ldp landmarks --workers {r['workers']}` | {r['wall_s']:.1f} | "
              f"{r['over_read']:.1f} | {r['peak_rss_gb']:.2f} | {r['landmarks']} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
