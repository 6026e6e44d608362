#!/usr/bin/env python3
"""Coverage against the planner's lane margins, measured in the world.

Starts a headless mothership (time scale 0) with 3 robots, flies the same mission for each
(lane_overlap_m, lane_extension_m) pair, and prints the achieved coverage (by mass), the trash
cells left and the robots' total distance. The README's "Planning for the follower" table comes
from this script:

    cargo build --release --workspace --bins
    scripts/lane-margins.py [--bin target/release/mothership]

Standard library only; the mothership listens on 127.0.0.1 with a port the OS picks.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import urllib.request

MAP = {
    "frame": "local",
    "mothership": [0.0, 0.0],
    "regions": [
        {
            "polygon": [[10, 10], [60, 10], [60, 40], [10, 40]],
            "holes": [[[25, 20], [40, 20], [40, 30], [25, 30]]],
            "density_kg_per_m2": 0.05,
        },
        {"polygon": [[70, 0], [100, 5], [95, 35], [72, 30]], "density_kg_per_m2": 0.08},
    ],
}
FLEET = [{"id": f"r{i}", "capacity_kg": 30.0} for i in (1, 2, 3)]
TOKEN = "lane-margins"


def call(base, method, path, body=None):
    req = urllib.request.Request(base + path, method=method)
    req.add_header("Authorization", f"Bearer {TOKEN}")
    data = None
    if body is not None:
        data = json.dumps(body).encode()
        req.add_header("Content-Type", "application/json")
    with urllib.request.urlopen(req, data, timeout=30) as r:
        return json.loads(r.read())


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--bin", default="target/release/mothership", help="the mothership executable")
    ap.add_argument("--overlaps", default="0,0.15,0.3", help="lane_overlap_m values [m]")
    ap.add_argument("--extensions", default="0,1.5,3,4.5", help="lane_extension_m values [m]")
    ap.add_argument("--map", help="a trash map file (local JSON) instead of the built-in one")
    ap.add_argument("--capacity", type=float, default=30.0, help="hopper capacity of the robots [kg]")
    ap.add_argument("--fleet-size", type=int, default=3, help="robots flying the mission (of 3)")
    args = ap.parse_args()
    global MAP, FLEET
    if args.map:
        with open(args.map) as f:
            MAP = json.load(f)
    FLEET = [{"id": f"r{i}", "capacity_kg": args.capacity} for i in range(1, args.fleet_size + 1)]
    tmp = tempfile.mkdtemp(prefix="lane-margins-")
    cmd = [args.bin, "--port", "0", "--robots", "3", "--time-scale", "0",
           "--db", os.path.join(tmp, "m.db"), "--instance", f"lm{os.getpid()}", "--token", TOKEN]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        base = None
        for line in p.stdout:
            if "http://" in line:
                base = "http://" + line.split("http://")[1].split()[0].rstrip("/")
                break
        if base is None:
            sys.exit("the mothership did not start")
        deadline = time.time() + 30
        while not all(r["state"]["health"] == "up" for r in call(base, "GET", "/api/v1/robots")):
            if time.time() > deadline:
                sys.exit("robots not up")
            time.sleep(0.2)
        print("overlap_m  extension_m  covered  cells_left  distance_m")
        for o in [float(x) for x in args.overlaps.split(",")]:
            for e in [float(x) for x in args.extensions.split(",")]:
                body = {"map": MAP, "fleet": FLEET,
                        "params": {"lane_overlap_m": o, "lane_extension_m": e}}
                mid = call(base, "POST", "/api/v1/missions", body)["id"]
                while call(base, "GET", f"/api/v1/missions/{mid}")["status"] != "done":
                    time.sleep(0.2)
                r = call(base, "GET", f"/api/v1/missions/{mid}/report")
                print(f"{o:9.2f}  {e:11.2f}  {r['covered_fraction']:.4f}  {r['unswept_cells']:10d}"
                      f"  {r['total']['distance_m']:10.0f}", flush=True)
    finally:
        p.terminate()
        p.wait(timeout=10)


if __name__ == "__main__":
    main()
