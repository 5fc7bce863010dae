"""PUMA 560 mesh benchmark: what the mesh arm costs the viewer's first frame.

Run:  python -m bench.bench_meshes

Prints, measured in the same run (each cold figure in a fresh child process, median of 3):
- cold ``viz.meshes.arm_meshes`` (read the 7 STL files, decimate, attach; the import of trimesh,
  which the viewer does at start anyway, is timed apart, and kin's kernels are warm as in the
  viewer), against the reference: reading the same files with trimesh, no decimation;
- a cached call (the meshes are loaded once per face budget and process);
- ``mesh_poses`` for one arm, and the payload the scene sends per arm (float32 vertices + uint32
  faces) at the default budget and at full resolution.
Target: cold load <= 0.5 s (a sixth of the 3 s first-frame budget), cached call <= 1 ms.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time

CHILD_COLD = """
import json, time
import kin
from viz import meshes
import numpy as np
robot = kin.puma560()
kin.link_frames(robot, np.zeros(6))  # the viewer has computed link frames before it draws an arm
kin.puma560("standard")
t0 = time.perf_counter()
import trimesh, rtbdata  # the viewer imports trimesh at start (viz.geometry)
t1 = time.perf_counter()
arm = meshes.arm_meshes(robot)
t2 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "cold_s": t2 - t1, "triangles": arm.triangles}))
"""

CHILD_REF = """
import json, time
from pathlib import Path
import trimesh, rtbdata
t1 = time.perf_counter()
folder = Path(rtbdata.__file__).parent / "meshes/UNIMATE/puma560"
n = sum(len(trimesh.load_mesh(folder / f"link{j}.stl").faces) for j in range(7))
print(json.dumps({"cold_s": time.perf_counter() - t1, "triangles": n}))
"""


def child(code: str) -> dict:
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, timeout=300)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    import numpy as np

    import kin
    from viz import meshes

    cold = [child(CHILD_COLD) for _ in range(3)]
    ref = [child(CHILD_REF) for _ in range(3)]
    t_cold = statistics.median(c["cold_s"] for c in cold)
    t_ref = statistics.median(r["cold_s"] for r in ref)
    t_import = statistics.median(c["import_s"] for c in cold)
    robot = kin.puma560()
    meshes.arm_meshes(robot)
    t = time.perf_counter()
    for _ in range(100):
        arm = meshes.arm_meshes(robot)
    t_cached = (time.perf_counter() - t) / 100
    frames = kin.link_frames(robot, np.zeros(6))
    t = time.perf_counter()
    for _ in range(1000):
        meshes.mesh_poses(arm, frames)
    t_poses = (time.perf_counter() - t) / 1000
    full = meshes.load_link_meshes(10**6)
    payload = sum(v.nbytes + f.nbytes for v, f in zip(arm.vertices, arm.faces, strict=True))
    payload_full = sum(v.nbytes + f.nbytes for v, f in full)
    print("machine shared with other jobs: figures are indicative")
    print(f"cold arm_meshes (read + decimate + attach): {t_cold * 1e3:7.1f} ms  ({cold[0]['triangles']} triangles)"
          f"   target <= 500 ms: {'ok' if t_cold <= 0.5 else 'MISSED'}")
    print(f"  (+ import trimesh and rtbdata, once per process: {t_import * 1e3:.0f} ms)")
    print(f"reference, read the STL files only:         {t_ref * 1e3:7.1f} ms  ({ref[0]['triangles']} triangles)"
          f"   ratio {t_cold / t_ref:.2f}x")
    print(f"cached arm_meshes:                          {t_cached * 1e3:7.3f} ms"
          f"   target <= 1 ms: {'ok' if t_cached <= 1e-3 else 'MISSED'}")
    print(f"mesh_poses, one arm:                        {t_poses * 1e6:7.1f} us")
    print(f"payload per arm: {payload / 1024:.0f} KiB at {arm.triangles} triangles, "
          f"{payload_full / 1024:.0f} KiB at full resolution ({payload / payload_full:.0%})")


if __name__ == "__main__":
    main()
