"""Look-test of the PUMA 560 meshes: render the mesh arm at named poses with its DH skeleton.

    python -m scripts.render_meshes [--out artifacts]

Writes ``meshes-standard.png`` (``kin.puma560("standard")`` at qz, qr, qn), ``meshes-modified.png``
(``kin.puma560()`` at the same physical poses through ``viz.meshes.standard_to_modified_q``) and
``meshes-modified-named.png`` (``kin.puma560()`` at its own named poses), and ``meshes-ghost.png``
(a perturbed draw at x1 and x1000 over the nominal arm, through ``exaggerate_frames``); the first three with
the link frames' origins joined by a black line (the kinematic skeleton the meshes must follow) and
the joint axes as short coloured segments. Matplotlib only (no browser).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import kin
from viz import meshes as vm

POSES = {"qz": [0, 0, 0, 0, 0, 0], "qr": [0, 90, -90, 0, 0, 0], "qn": [0, 45, -180, 0, 45, 0]}


def _draw_arm(ax, arm, poses, rgb=None, alpha=0.55):
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    light = np.array([0.4, -0.6, 0.7]) / np.linalg.norm([0.4, -0.6, 0.7])
    for k, (V, F) in enumerate(zip(arm.vertices, arm.faces, strict=True)):
        W = V.astype(float) @ poses[k, :3, :3].T + poses[k, :3, 3]
        tri = W[F]
        nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True) + 1e-12
        shade = 0.35 + 0.65 * np.clip(nrm @ light, 0, 1)
        base = np.array(rgb if rgb is not None else vm.LINK_RGB[k]) / 255.0
        colors = np.clip(base[None, :] * shade[:, None], 0, 1)
        ax.add_collection3d(Poly3DCollection(tri, facecolors=colors, edgecolors="none", alpha=alpha))


def render_ghost(robot: kin.DHRobot, q, factor: float, path: Path, seed: int = 1) -> Path:
    """Nominal mesh arm (grey) and one draw within the tolerances (orange), deviation × ``factor``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    arm = vm.arm_meshes(robot)
    rng = np.random.default_rng(seed)
    bound = np.array([np.radians(0.01), 0.05e-3, np.radians(0.01), 0.05e-3])
    delta = rng.uniform(-1, 1, (robot.n, 4)) * bound
    F0 = kin.link_frames(robot, q)
    F1 = kin.link_frames(robot, q, delta)
    fig = plt.figure(figsize=(12, 6), dpi=110)
    for col, k in enumerate((1.0, factor)):
        ax = fig.add_subplot(1, 2, col + 1, projection="3d")
        _draw_arm(ax, arm, vm.mesh_poses(arm, F0), alpha=0.35)
        _draw_arm(ax, arm, vm.mesh_poses(arm, vm.exaggerate_frames(F1, F0, k)), rgb=(230, 120, 20), alpha=0.45)
        lo = np.array([-0.6, -0.6, -0.75 if robot.modified else 0.0])
        ax.set_xlim(lo[0], lo[0] + 1.3)
        ax.set_ylim(lo[1], lo[1] + 1.3)
        ax.set_zlim(lo[2], lo[2] + 1.6)
        ax.set_box_aspect((1.3, 1.3, 1.6))
        ax.view_init(elev=18, azim=-60)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.set_title(f"deviation ×{k:g}", fontsize=13)
    fig.suptitle("grey: nominal arm; orange: one draw within ±0.05 mm / ±0.01°, each mesh on its perturbed frame",
                 fontsize=12)
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    fig.savefig(path)
    plt.close(fig)
    return path


def render(robot: kin.DHRobot, q_by_name: dict[str, np.ndarray], title: str, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    arm = vm.arm_meshes(robot)
    if arm is None:
        raise SystemExit(f"no meshes for {robot!r} (is rtb-data installed?)")
    fig = plt.figure(figsize=(15, 5.6), dpi=110)
    for col, (name, q) in enumerate(q_by_name.items()):
        ax = fig.add_subplot(1, len(q_by_name), col + 1, projection="3d")
        frames = kin.link_frames(robot, q)
        _draw_arm(ax, arm, vm.mesh_poses(arm, frames))
        o = frames[:, :3, 3]
        ax.plot(o[:, 0], o[:, 1], o[:, 2], "k-o", lw=2.5, ms=4, zorder=10)
        L = 0.12
        for i in range(robot.n):  # joint axis i+1
            if robot.modified:
                T = frames[i + 1]
            else:
                T = frames[i]
            p, z = T[:3, 3], T[:3, 2]
            ax.plot(*np.stack([p - L * z, p + L * z]).T, color="tab:red", lw=2.5, zorder=11)
        ax.set_title(f"{name} = {np.round(np.degrees(q)).astype(int).tolist()} deg", fontsize=12)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        lo = np.array([-0.6, -0.6, -0.75 if robot.modified else 0.0])
        ax.set_xlim(lo[0], lo[0] + 1.3)
        ax.set_ylim(lo[1], lo[1] + 1.3)
        ax.set_zlim(lo[2], lo[2] + 1.6)
        ax.set_box_aspect((1.3, 1.3, 1.6))
        ax.view_init(elev=18, azim=-60)
    fig.suptitle(f"{title}: {arm.triangles} triangles; black = DH frame origins, red = joint axes", fontsize=13)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> list[Path]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="artifacts", help="output folder")
    args = ap.parse_args(argv)
    out = Path(args.out)
    q_std = {k: np.radians(v) for k, v in POSES.items()}
    q_mdh = {k: vm.standard_to_modified_q(v) for k, v in q_std.items()}
    mdh = kin.puma560()
    paths = [
        render(kin.puma560("standard"), q_std, "PUMA 560, standard DH (Corke)", out / "meshes-standard.png"),
        render(kin.puma560(), q_mdh, "PUMA 560, modified DH (Craig), frame 0 at the shoulder", out / "meshes-modified.png"),
        render(mdh, dict(mdh.named_poses), "modified DH preset at its own named poses", out / "meshes-modified-named.png"),
        render_ghost(mdh, np.radians([30, -45, 150, 0, -30, 0]), 1000.0, out / "meshes-ghost.png"),
    ]
    for p in paths:
        print(p)
    return paths


if __name__ == "__main__":
    main()
