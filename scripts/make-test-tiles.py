#!/usr/bin/env python3
"""Writes a small MBTiles file of made-up chart tiles around examples/maps/busan-harbour.geojson,
for `mothership --tiles FILE` in tests and demos (web/test/chart.mjs):

    python3 scripts/make-test-tiles.py OUT.mbtiles

Zoom levels 13-17 over lon 129.025-129.055, lat 35.070-35.092 (about 2.7 km x 2.4 km around the
mothership at 129.0400, 35.0800), 182 PNG tiles of 256 x 256 px, a 0.26 MB file (5 s). Each tile is
obviously a chart and not the sea of the dashboard: water in (40, 120, 170) with a faint 32 px
checker in (48, 130, 180), a dark 2 px border, its z/x/y written in its top-left corner, "land"
in (196, 178, 128) north of 35.0880 and west of 129.0300, and a magenta (230, 40, 200) buoy of
6 m radius at lon 129.0380, lat 35.0825 (zoom 15 and up) whose place on the map the browser test
checks. Rows are numbered as MBTiles wants (TMS: tile_row = 2^z - 1 - y).

Standard library only (sqlite3, zlib, struct): the PNGs are written by hand.
"""

import math
import os
import sqlite3
import struct
import sys
import zlib

WEST, SOUTH, EAST, NORTH = 129.025, 35.070, 129.055, 35.092
ZOOMS = range(13, 18)
TILE = 256
WATER = (40, 120, 170)
WATER_CHECK = (48, 130, 180)
BORDER = (20, 60, 95)
LAND = (196, 178, 128)
LAND_LAT, LAND_LON = 35.0880, 129.0300  # land: north of the one and west of the other
TEXT = (235, 240, 245)
BUOY = (230, 40, 200)
BUOY_LON, BUOY_LAT, BUOY_R_M = 129.0380, 35.0825, 6.0
A = 6378137.0  # WGS 84 semi-major axis; web mercator's sphere

# 3 x 5 glyphs, rows top to bottom, bit 2 the left column
FONT = {
    "0": (7, 5, 5, 5, 7), "1": (2, 6, 2, 2, 7), "2": (7, 1, 7, 4, 7), "3": (7, 1, 7, 1, 7),
    "4": (5, 5, 7, 1, 1), "5": (7, 4, 7, 1, 7), "6": (7, 4, 7, 5, 7), "7": (7, 1, 1, 1, 1),
    "8": (7, 5, 7, 5, 7), "9": (7, 5, 7, 1, 7), "/": (1, 1, 2, 4, 4),
}


def tile_x(lon, z):
    """Web-mercator x of longitude `lon` at zoom z, in tiles (fractional)."""
    return (lon + 180.0) / 360.0 * 2**z


def tile_y(lat, z):
    """Web-mercator y (from the north) of latitude `lat` at zoom z, in tiles (fractional)."""
    phi = math.radians(lat)
    return (1.0 - math.log(math.tan(phi) + 1.0 / math.cos(phi)) / math.pi) / 2.0 * 2**z


def png(width, height, rows):
    """A PNG (8-bit RGB) of `rows`: `height` bytes objects of 3 * width bytes each."""
    raw = b"".join(b"\x00" + r for r in rows)

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")


def make_tile(z, x, y):
    """The PNG of tile (z, x, y), XYZ numbering."""
    px = [bytearray() for _ in range(TILE)]
    # land: the pixel columns west of LAND_LON and rows north of LAND_LAT
    land_cols = max(0, min(TILE, round((tile_x(LAND_LON, z) - x) * TILE)))
    land_rows = max(0, min(TILE, round((tile_y(LAND_LAT, z) - y) * TILE)))
    for j in range(TILE):
        row = px[j]
        for i in range(TILE):
            if i < land_cols and j < land_rows:
                c = LAND
            elif ((i // 32) + (j // 32)) % 2:
                c = WATER_CHECK
            else:
                c = WATER
            row += bytes(c)

    def put(i, j, c):
        if 0 <= i < TILE and 0 <= j < TILE:
            px[j][3 * i:3 * i + 3] = bytes(c)

    # the buoy, from zoom 15 (smaller than 2 px below)
    metres_per_px = 2 * math.pi * A * math.cos(math.radians(BUOY_LAT)) / (TILE * 2**z)
    r = BUOY_R_M / metres_per_px
    if r >= 1.5:
        bx = (tile_x(BUOY_LON, z) - x) * TILE
        by = (tile_y(BUOY_LAT, z) - y) * TILE
        for j in range(int(by - r) - 1, int(by + r) + 2):
            for i in range(int(bx - r) - 1, int(bx + r) + 2):
                if (i + 0.5 - bx) ** 2 + (j + 0.5 - by) ** 2 <= r * r:
                    put(i, j, BUOY)
    for k in range(TILE):
        for w in (0, 1, TILE - 2, TILE - 1):
            put(k, w, BORDER)
            put(w, k, BORDER)
    # z/x/y, 3 px per glyph pixel
    s, cx = 3, 8
    for ch in f"{z}/{x}/{y}":
        for gy, bits in enumerate(FONT[ch]):
            for gx in range(3):
                if bits & (4 >> gx):
                    for dy in range(s):
                        for dx in range(s):
                            put(cx + gx * s + dx, 8 + gy * s + dy, TEXT)
        cx += 4 * s
    return png(TILE, TILE, [bytes(r) for r in px])


def main():
    if len(sys.argv) != 2:
        print("usage: python3 scripts/make-test-tiles.py OUT.mbtiles", file=sys.stderr)
        return 2
    out = sys.argv[1]
    if os.path.exists(out):
        os.remove(out)
    db = sqlite3.connect(out)
    db.executescript(
        """
        CREATE TABLE metadata (name TEXT, value TEXT);
        CREATE TABLE tiles (zoom_level INTEGER, tile_column INTEGER, tile_row INTEGER, tile_data BLOB);
        CREATE UNIQUE INDEX tile_index ON tiles (zoom_level, tile_column, tile_row);
        """
    )
    meta = {
        "name": "skimmer test chart (Busan harbour)",
        "format": "png",
        "type": "baselayer",
        "version": "1",
        "description": "made-up tiles from scripts/make-test-tiles.py; not for navigation",
        "attribution": "test chart, scripts/make-test-tiles.py (not for navigation)",
        "minzoom": str(min(ZOOMS)),
        "maxzoom": str(max(ZOOMS)),
        "bounds": f"{WEST},{SOUTH},{EAST},{NORTH}",
        "center": f"129.04,35.08,{max(ZOOMS) - 1}",
    }
    db.executemany("INSERT INTO metadata VALUES (?, ?)", meta.items())
    count, size = 0, 0
    for z in ZOOMS:
        x0, x1 = int(tile_x(WEST, z)), int(tile_x(EAST, z))
        y0, y1 = int(tile_y(NORTH, z)), int(tile_y(SOUTH, z))
        for x in range(x0, x1 + 1):
            for y in range(y0, y1 + 1):
                data = make_tile(z, x, y)
                db.execute("INSERT INTO tiles VALUES (?, ?, ?, ?)", (z, x, 2**z - 1 - y, data))
                count += 1
                size += len(data)
    db.commit()
    db.close()
    print(f"{out}: {count} tiles, zoom {min(ZOOMS)}-{max(ZOOMS)}, {size / 1e6:.2f} MB of PNG, "
          f"{os.path.getsize(out) / 1e6:.2f} MB file")
    return 0


if __name__ == "__main__":
    sys.exit(main())
