"""Drawing a :class:`viz.model.View` into a viser scene: arm bodies, overlays, labels, path, legend colours.

Nothing here computes kinematics: every position comes from the view (that is, from :mod:`kin`).
One :class:`SceneDrawer` per session draws on that session's scene API. Layers (keys of
:data:`viz.model.LAYERS`) are switched on and off together with their labels.

Arm bodies: the PUMA 560 is drawn from its real meshes (:mod:`viz.meshes`) when the robot is one;
any other robot gets bodies generated from its DH geometry (:mod:`viz.geometry`). The perturbed
(ghost) and calibrated arms are the same bodies on their own frames, exaggerated about the nominal
arm by the view's factor.

Overlays pass inside the arm's housings, where a surface would be hidden: the ellipsoid is drawn
translucent *and* with its three principal sections as screen-width lines, the box as its 12 edges,
and the labels without depth test, so each stays readable from any side.
"""

from __future__ import annotations

import contextlib

import numpy as np

import kin

from . import geometry
from .meshes import exaggerate_frames
from .model import View

# Colours: distinct from each other and from the grey arm, also on a washed-out projector.
NOMINAL_RGB = (176, 182, 194)
NOMINAL_JOINT_RGB = (96, 104, 120)
GHOST_RGB = (255, 115, 0)
ELLIPSOID_RGB = (214, 24, 56)
BOX_RGB = (25, 60, 210)
CLOUD_RGB = (25, 25, 25)
PATH_RGB = (135, 50, 205)
CALIBRATED_RGB = (16, 160, 70)
FRAME_RGB = ((220, 40, 40), (30, 160, 40), (40, 80, 230))
WORKSPACE_RGB = (33, 145, 140)  # viridis' middle: the map's own colours run from purple to yellow
CUBE_RGB = (0, 150, 160)

LAYER_COLOURS = {
    "nominal": NOMINAL_RGB, "ghost": GHOST_RGB, "ellipsoid": ELLIPSOID_RGB, "box": BOX_RGB,
    "cloud": CLOUD_RGB, "path": PATH_RGB, "calibrated": CALIBRATED_RGB, "frames": FRAME_RGB[0],
    "workspace": WORKSPACE_RGB, "cube": CUBE_RGB,
}


def _put(node, **props) -> None:
    """Set scene/GUI properties that changed since the last call (each set is a websocket message)."""
    cache = node.__dict__.setdefault("_armtol_shown", {})
    for key, value in props.items():
        old = cache.get(key, _MISSING)
        if old is not _MISSING and _same(old, value):
            continue
        setattr(node, key, value)
        cache[key] = np.array(value, copy=True) if isinstance(value, np.ndarray | tuple | list) else value


_MISSING = object()


def _same(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray | tuple | list):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and np.array_equal(a, b)
    return a == b


def _hex(rgb) -> str:
    return "#" + "".join(f"{int(c):02x}" for c in rgb)


class _CylinderArm:
    """DH-generated bodies: links and joint housings as two batched meshes."""

    def __init__(self, scene, name: str, robot: kin.DHRobot, sk: geometry.Skeleton, link_rgb, joint_rgb,
                 opacity: float | None, grow: float = 1.0) -> None:
        size = geometry.robot_scale(robot)
        self.r_link, self.r_joint, self.l_joint = 0.018 * size * grow, 0.03 * size * grow, 0.075 * size
        cv, cf = geometry.unit_cylinder()
        jv, jf = geometry.unit_joint()

        def batched(path, verts, faces, inst, rgb):
            pos, wxyz, scl = inst
            return scene.add_batched_meshes_simple(path, verts, faces, batched_wxyzs=wxyz, batched_positions=pos,
                                                   batched_scales=scl, batched_colors=rgb, opacity=opacity,
                                                   lod="off", cast_shadow=False, receive_shadow=False)

        self.links = batched(f"{name}/links", cv, cf, geometry.segment_instances(sk, self.r_link), link_rgb)
        self.joints = batched(f"{name}/joints", jv, jf, geometry.joint_instances(sk, self.r_joint, self.l_joint),
                              joint_rgb)
        self.nodes = [self.links, self.joints]

    def update(self, sk: geometry.Skeleton, frames: np.ndarray) -> None:
        for node, (pos, wxyz, scl) in ((self.links, geometry.segment_instances(sk, self.r_link)),
                                       (self.joints, geometry.joint_instances(sk, self.r_joint, self.l_joint))):
            _put(node, batched_positions=pos, batched_wxyzs=wxyz, batched_scales=scl)


class _MeshArm:
    """The robot's own link meshes, one scene node each, placed on the given link frames.

    ``inset`` [m] moves every vertex that far inwards along its normal: an arm drawn inset lies inside
    the nominal one where they coincide and shows only where it deviates (no z-fighting, no tint).
    """

    def __init__(self, scene, name: str, meshes, frames: np.ndarray, rgb, opacity: float | None,
                 inset: float = 0.0) -> None:
        from . import meshes as M

        self._M = M
        self.meshes = meshes
        poses = M.mesh_poses(meshes, frames)
        self.nodes = []
        for i, (v, f) in enumerate(zip(meshes.vertices, meshes.faces, strict=True)):
            if inset:
                v = _inset(v, f, inset)
            self.nodes.append(scene.add_mesh_simple(
                f"{name}/link{i}", v, f, color=rgb, opacity=opacity, cast_shadow=False, receive_shadow=False,
                position=poses[i, :3, 3], wxyz=geometry.quat_from_matrix(poses[i, :3, :3])))

    def update(self, sk: geometry.Skeleton, frames: np.ndarray) -> None:
        poses = self._M.mesh_poses(self.meshes, frames)
        wxyz = geometry.quat_from_matrix(poses[:, :3, :3])
        for node, T, q in zip(self.nodes, poses, wxyz, strict=True):
            _put(node, position=T[:3, 3], wxyz=q)


def _inset(vertices: np.ndarray, faces: np.ndarray, depth: float) -> np.ndarray:
    import trimesh

    normals = trimesh.Trimesh(vertices, faces, process=False).vertex_normals
    return (vertices - depth * normals).astype(np.float32)


def _arm_meshes(robot: kin.DHRobot):
    try:
        from . import meshes
    except ImportError:  # meshes are optional for other robots; the PUMA ones come with rtb-data
        return None
    return meshes.arm_meshes(robot)


class SceneDrawer:
    """One session's scene: build with a robot, then :meth:`draw` views and :meth:`draw_path` paths."""

    def __init__(self, scene, robot: kin.DHRobot, q: np.ndarray) -> None:
        self.scene = scene
        self._arm_nodes: list = []
        self.path_line = self.path_balls = None
        self.cloud = None
        self.frames_node = None
        self.frame_labels: list = []
        self._build_static()
        self.set_robot(robot, q)

    # -- building ----------------------------------------------------------------------------------
    def _build_static(self) -> None:
        s = self.scene
        s.set_up_direction("+z")
        # without the (slow) environment map the default lights alone leave metal-like materials dark
        s.add_light_hemisphere("/armtol/light/sky", sky_color=(255, 255, 255), ground_color=(90, 90, 100),
                               intensity=1.2)
        s.add_light_directional("/armtol/light/sun", intensity=1.6, position=(2.0, -3.0, 4.0))
        self.ellipsoid = s.add_icosphere("/armtol/overlay/ellipsoid", radius=1.0, color=ELLIPSOID_RGB,
                                         subdivisions=3, opacity=0.45, cast_shadow=False)
        # unit shapes, placed and scaled per view: creating nodes anew on every update costs messages
        rings = geometry.ellipse_rings(np.zeros(3), np.ones(3), np.eye(3)).astype(np.float32)
        self.ellipsoid_rings = s.add_line_segments("/armtol/overlay/ellipsoid_rings", rings, colors=(150, 10, 35),
                                                   thickness=1.5, thickness_units="screen")
        self.box = s.add_line_segments("/armtol/overlay/box", geometry.box_edges(np.zeros(3), np.ones(3)).astype(np.float32),
                                       colors=BOX_RGB, thickness=2.5, thickness_units="screen")
        self.calib_ellipsoid = s.add_icosphere("/armtol/overlay/calibrated", radius=1.0, color=CALIBRATED_RGB,
                                               subdivisions=3, opacity=0.8, cast_shadow=False, visible=False)
        # with the calibrated (green) ellipsoid inside it, the red one is drawn fainter to let it show
        self.faint_ellipsoid = s.add_icosphere("/armtol/overlay/ellipsoid_faint", radius=1.0, color=ELLIPSOID_RGB,
                                               subdivisions=3, opacity=0.18, cast_shadow=False, visible=False)
        self.calib_rings = s.add_line_segments("/armtol/overlay/calibrated_rings", rings, colors=(10, 110, 45),
                                               thickness=1.5, thickness_units="screen", visible=False)
        self._path_key = None
        self.workspace_node = None
        self.cube_nodes: list = []
        # one label for the picture, up and left of the overlays (the panel is on the right), one
        # line per visible overlay saying which number it is
        self.label = s.add_label("/armtol/label", "", anchor="bottom-center", font_screen_scale=1.1, depth_test=False)
        self.right = np.array([1.0, 0.0, 0.0])

    def set_robot(self, robot: kin.DHRobot, q: np.ndarray) -> None:
        """(Re)build everything that depends on the robot: floor, world axes, arm bodies."""
        for node in self._arm_nodes:
            node.remove()
        self._arm_nodes = []
        self.draw_workspace(None, None, None, False)
        self.draw_cube(None, None, None, False)
        for lab in self.frame_labels:
            lab.remove()
        self.frame_labels = []
        if self.frames_node is not None:
            self.frames_node.remove()
            self.frames_node = None
        self.robot = robot
        s = self.scene
        size = self.size = geometry.robot_scale(robot)
        self.meshes = _arm_meshes(robot)
        if self.meshes is not None:  # the pedestal mesh stands on the floor
            from .meshes import mesh_bounds, mesh_poses

            floor = float(mesh_bounds(self.meshes, mesh_poses(self.meshes, kin.link_frames(robot, q)))[0][2])
        else:
            floor = geometry.floor_height(robot)
        self.floor = floor
        cell = 0.1 if size > 0.5 else 0.05
        self._arm_nodes.append(s.add_grid("/armtol/floor", width=3 * size, height=3 * size, cell_size=cell,
                                          section_size=5 * cell, position=(0.0, 0.0, floor)))
        self._arm_nodes.append(s.add_label("/armtol/scale_label", f"grid: {cell * 1e3:.0f} mm squares",
                                           position=(0.3 * size, -0.45 * size - 0.12 * size, floor),
                                           font_screen_scale=0.8, anchor="top-left"))
        axis_len = 0.2 * size
        corner = np.array([0.3 * size, -0.45 * size, floor])  # world axes beside the arm, not inside it
        self._arm_nodes.append(s.add_frame("/armtol/world", axes_length=axis_len, axes_radius=0.006 * size,
                                           position=corner))
        self._arm_nodes.append(s.add_label("/armtol/world_label/title", "world axes (directions)", position=corner,
                                           font_screen_scale=0.7, anchor="top-right"))
        for i, letter in enumerate("XYZ"):
            p = corner.copy()
            p[i] += 1.15 * axis_len
            self._arm_nodes.append(s.add_label(f"/armtol/world_label/{letter}", letter, position=p,
                                               font_screen_scale=0.9, anchor="center-center"))
        base = robot.base[:3, 3]
        nom = geometry.skeleton(robot, q)
        if self.meshes is None:
            ped_h = max(base[2] - floor, 1e-3)
            cv, cf = geometry.unit_cylinder()
            r = 0.048 * size
            self._arm_nodes.append(s.add_mesh_simple("/armtol/pedestal", cv, cf, color=(150, 150, 155),
                                                     scale=(r, r, ped_h), position=(base[0], base[1], floor)))
            self.nominal = _CylinderArm(s, "/armtol/nominal", robot, nom, NOMINAL_RGB, NOMINAL_JOINT_RGB, None)
            # thinner than the nominal arm: inside it where they coincide, showing where it deviates
            self.ghost = _CylinderArm(s, "/armtol/ghost", robot, nom, GHOST_RGB, GHOST_RGB, None, grow=0.8)
        else:
            self.nominal = _MeshArm(s, "/armtol/nominal", self.meshes, nom.frames, NOMINAL_RGB, None)
            self.ghost = _MeshArm(s, "/armtol/ghost", self.meshes, nom.frames, GHOST_RGB, None, inset=0.004)
        self.calibrated = None  # made on first use: its meshes would only slow the page load
        self.tool_ball = s.add_icosphere("/armtol/nominal/tool", radius=0.008 * size, color=(30, 30, 30))
        self._arm_nodes += [*self.nominal.nodes, *self.ghost.nodes, self.tool_ball]

    def _make_calibrated(self, sk: geometry.Skeleton):
        s = self.scene
        if self.meshes is None:
            arm = _CylinderArm(s, "/armtol/calibrated", self.robot, sk, CALIBRATED_RGB, CALIBRATED_RGB, 0.6, grow=1.1)
        else:
            arm = _MeshArm(s, "/armtol/calibrated", self.meshes, sk.frames, CALIBRATED_RGB, 0.7, inset=0.008)
        self._arm_nodes += arm.nodes
        return arm

    # -- drawing -----------------------------------------------------------------------------------
    def atomic(self):
        """Batch one update's scene messages where the API allows it."""
        atomic = getattr(self.scene, "atomic", None)
        return atomic() if callable(atomic) else contextlib.nullcontext()

    def draw(self, view: View, layers: dict) -> None:
        """Draw ``view`` with the given layer visibility (keys of :data:`viz.model.LAYERS`)."""
        k = view.exaggeration
        tool = view.tool
        cur = view.current
        with self.atomic():
            show_nominal = bool(layers.get("nominal", True))
            self.nominal.update(view.nominal, view.nominal.frames)
            show_ghost = bool(layers.get("ghost"))
            if show_ghost:
                self.ghost.update(view.ghost, exaggerate_frames(view.ghost_raw.frames, view.nominal.frames, k))
            for node in self.nominal.nodes:
                _put(node, visible=show_nominal)
            for node in self.ghost.nodes:
                _put(node, visible=show_ghost)
            _put(self.tool_ball, position=tool)
            lines = []

            ell_ok = bool(layers.get("ellipsoid")) and cur.radii.max() > 0
            calib_shown = bool(layers.get("calibrated")) and view.calibrated is not None \
                and view.calibrated.skeleton is not None
            _put(self.ellipsoid, visible=ell_ok and not calib_shown)
            _put(self.faint_ellipsoid, visible=ell_ok and calib_shown)
            _put(self.ellipsoid_rings, visible=ell_ok)
            if ell_ok:
                pose = dict(position=tool, wxyz=geometry.ellipsoid_pose(cur.axes),
                            scale=tuple(np.maximum(cur.radii * k, 1e-9)))
                _put(self.ellipsoid, **pose)
                _put(self.faint_ellipsoid, **pose)
                _put(self.ellipsoid_rings, **pose)

            box_ok = bool(layers.get("box")) and cur.axis.max() > 0
            _put(self.box, visible=box_ok)
            if box_ok:
                _put(self.box, position=tool, scale=tuple(np.maximum(cur.axis * k, 1e-9)))
                lines.append(f"box: worst case (eq. 11) e_g = {cur.global_error * 1e3:.3f} mm")
            if ell_ok:
                lines.append(f"ellipsoid: {view.confidence * 100:g} % of {'arms' if view.mode == 'accuracy' else 'returns'}, semi-axes "
                             + " / ".join(f"{v * 1e3:.3f}" for v in cur.radii) + " mm")
            if show_ghost:
                lines.append(f"orange arm: this draw (#{view.draw_seed}) is "
                             f"{np.linalg.norm(view.ghost_error) * 1e3:.3f} mm off")
            self._draw_cloud(view, bool(layers.get("cloud")))
            self._draw_frames(view, bool(layers.get("frames")))
            calib_line = self._draw_calibrated(view, bool(layers.get("calibrated")))
            if calib_line:
                lines.append(calib_line)
            ext = max(float(np.max(cur.axis)) * k, float(np.max(cur.radii)) * k, 0.02 * self.size)
            text = "\n".join([f"{view.mode}, all overlays drawn ×{k:g}{' (auto)' if view.auto else ''}", *lines])
            # above the overlays, where a pose leaves open sky more often than beside the arm
            _put(self.label, position=tool + np.array([0.0, 0.0, 1.15 * ext + 0.02 * self.size]), text=text,
                 visible=bool(lines))

    def _draw_cloud(self, view: View, show: bool) -> None:
        if view.cloud is None or not show:
            if self.cloud is not None:
                _put(self.cloud, visible=False)
            return
        # offsets about the tool point, float32: a float16 cloud at 0.6 m collapses sub-mm spreads
        if self.cloud is None or self.cloud.points.shape != view.cloud.shape:
            if self.cloud is not None:
                self.cloud.remove()
            self.cloud = self.scene.add_point_cloud(
                "/armtol/overlay/cloud", view.cloud, colors=CLOUD_RGB, point_size=0.003 * self.size,
                precision="float32", position=view.tool, point_shape="circle")
        else:
            self.cloud.points = view.cloud
            _put(self.cloud, position=view.tool, visible=True)

    def _draw_frames(self, view: View, show: bool) -> None:
        F = view.nominal.frames
        if not show:
            if self.frames_node is not None:
                _put(self.frames_node, visible=False)
            for lab in self.frame_labels:
                _put(lab, visible=False)
            return
        wxyz = geometry.quat_from_matrix(F[:, :3, :3]).astype(np.float32)
        pos = F[:, :3, 3].astype(np.float32)
        if self.frames_node is None:
            self.frames_node = self.scene.add_batched_axes("/armtol/frames", batched_wxyzs=wxyz, batched_positions=pos,
                                                           axes_length=0.12 * self.size, axes_radius=0.004 * self.size)
            self.frame_labels = [self.scene.add_label(f"/armtol/frame_label/{i}", f"frame {i}" if i else "frame 0 (base)",
                                                      font_screen_scale=0.7, depth_test=False, anchor="bottom-left")
                                 for i in range(len(pos))]
        _put(self.frames_node, batched_wxyzs=wxyz, batched_positions=pos, visible=True)
        for lab, p in zip(self.frame_labels, pos, strict=True):
            _put(lab, position=p, visible=True)

    def _draw_calibrated(self, view: View, show: bool) -> str:
        c = view.calibrated
        ok = show and c is not None and c.skeleton is not None
        if ok and self.calibrated is None:
            self.calibrated = self._make_calibrated(c.skeleton)
        for node in (self.calibrated.nodes if self.calibrated is not None else ()):
            _put(node, visible=ok)
        _put(self.calib_ellipsoid, visible=ok)
        _put(self.calib_rings, visible=ok)
        if not ok:
            return ""
        k = view.exaggeration
        comp = geometry.exaggerate(c.skeleton, view.nominal, k)
        self.calibrated.update(comp, exaggerate_frames(c.skeleton.frames, view.nominal.frames, k))
        pose = dict(position=view.tool, wxyz=geometry.ellipsoid_pose(c.axes), scale=tuple(np.maximum(c.radii * k, 1e-9)))
        _put(self.calib_ellipsoid, **pose)
        _put(self.calib_rings, **pose)
        return (f"green: after calibration {np.linalg.norm(c.error) * 1e3:.3f} mm off; ellipsoid "
                + " / ".join(f"{v * 1e3:.3f}" for v in c.radii) + " mm")

    def draw_path(self, pe, exaggeration: float, show: bool, ellipsoids: bool) -> None:
        """The tool path and, optionally, its ellipsoids (opaque: overlapping translucent ones sort badly).
        Redrawn only when the path, the factor or a switch changed."""
        key = (id(pe), float(exaggeration), bool(show), bool(ellipsoids))
        if key == self._path_key:
            return
        self._path_key = key
        for attr in ("path_line", "path_balls"):
            node = getattr(self, attr)
            if node is not None:
                node.remove()
                setattr(self, attr, None)
        if pe is None or not show:
            return
        P = pe.position.astype(np.float32)
        line = P[np.unique(np.linspace(0, len(P) - 1, min(len(P), 1500)).round().astype(int))]  # enough for the eye
        segs = np.stack([line[:-1], line[1:]], axis=1)
        self.path_line = self.scene.add_line_segments("/armtol/path/line", segs, colors=PATH_RGB, thickness=3.0,
                                                      thickness_units="screen")
        if ellipsoids:
            # outlines (three principal sections each), not surfaces: at the view's factor neighbouring
            # ellipsoids overlap, and solid ones would hide the path and each other
            idx = np.unique(np.linspace(0, len(P) - 1, min(len(P), 9)).round().astype(int))
            rings = [geometry.ellipse_rings(P[i], np.maximum(pe.ellipsoid.radii[i] * exaggeration, 1e-9),
                                            pe.ellipsoid.axes[i], n=32) for i in idx]
            self.path_balls = self.scene.add_line_segments(
                "/armtol/path/ellipsoids", np.concatenate(rings).astype(np.float32), colors=ELLIPSOID_RGB,
                thickness=1.2, thickness_units="screen")

    def draw_workspace(self, points, rgb, on_click, show: bool) -> None:
        """The workspace map: small spheres at ``points (N, 3)`` coloured ``rgb (N, 3)``; a click calls
        ``on_click(event)`` (its ray picks the point). ``points=None`` removes the map."""
        if self.workspace_node is not None:
            self.workspace_node.remove()
            self.workspace_node = None
        if points is None or len(points) == 0:
            return
        import trimesh

        m = trimesh.creation.icosphere(subdivisions=1, radius=1.0)
        r = 0.006 * self.size
        n = len(points)
        self.workspace_node = self.scene.add_batched_meshes_simple(
            "/armtol/workspace", np.asarray(m.vertices, np.float32), np.asarray(m.faces, np.uint32),
            batched_wxyzs=np.tile(np.array([1.0, 0, 0, 0], np.float32), (n, 1)),
            batched_positions=np.asarray(points, np.float32), batched_scales=np.full((n, 3), r, np.float32),
            batched_colors=np.asarray(rgb, np.uint8), lod="off", cast_shadow=False, receive_shadow=False,
            visible=show)
        if on_click is not None:
            self.workspace_node.on_click(on_click)

    def show_workspace(self, show: bool) -> None:
        if self.workspace_node is not None:
            _put(self.workspace_node, visible=show)

    def draw_cube(self, corners, edges, poses, show: bool) -> None:
        """The ISO 9283 test cube: its 12 edges and P1–P5 with labels (``corners=None`` removes it)."""
        for node in self.cube_nodes:
            node.remove()
        self.cube_nodes = []
        if corners is None:
            return
        C = np.asarray(corners, dtype=float)
        segs = np.array([[C[i], C[j]] for i, j in edges], dtype=np.float32)
        s = self.scene
        self.cube_nodes.append(s.add_line_segments("/armtol/cube/edges", segs, colors=CUBE_RGB, thickness=2.0,
                                                   thickness_units="screen", visible=show))
        for k, p in enumerate(np.asarray(poses, dtype=float)):
            self.cube_nodes.append(s.add_icosphere(f"/armtol/cube/P{k + 1}", radius=0.01 * self.size, color=CUBE_RGB,
                                                   position=p, visible=show))
            self.cube_nodes.append(s.add_label(f"/armtol/cube/label{k + 1}", f"P{k + 1}", position=p,
                                               font_screen_scale=0.8, depth_test=False, anchor="bottom-left",
                                               visible=show))

    def show_cube(self, show: bool) -> None:
        for node in self.cube_nodes:
            _put(node, visible=show)

    def camera_pose(self, q: np.ndarray, extra=None) -> tuple[np.ndarray, np.ndarray]:
        """(position, look_at) that show the whole arm (and the ``extra (m, 3)`` points, a path say),
        placed left of centre (the panel is on the right)."""
        sk = geometry.skeleton(self.robot, q)
        pts = np.concatenate([sk.starts, sk.ends, [[0.0, 0.0, self.floor]]]
                             + ([np.asarray(extra, dtype=float).reshape(-1, 3)] if extra is not None else []))
        lo, hi = pts.min(0), pts.max(0)
        target = 0.5 * (lo + hi)
        extent = max(float(np.linalg.norm(hi - lo)), 0.3 * self.size)
        view_dir = np.array([0.8, -1.05, 0.45])
        view_dir /= np.linalg.norm(view_dir)
        right = np.cross(view_dir, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        self.right = -right  # the default camera's right
        target = target - 0.22 * extent * right  # shift the look-at so the arm sits left of the panel
        return target + view_dir * 1.2 * extent, target

