"""One viewer session: its GUI controls, its scene, and the state that links them.

A session draws on a ``gui`` and a ``scene`` API: a browser tab's own (``client.gui``,
``client.scene``) for per-tab sessions, or the server's (shared by every tab) in teacher mode.
Every callback runs under the session's lock and inside :meth:`Session.guarded`: a bad value or a
failing handler shows a notification in the browser that caused it and the session goes on.
All numbers come from :func:`viz.model.compute` (that is, from :mod:`kin` and :mod:`doe`).
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import logging
import math
import threading
import time
import tomllib
import traceback
from collections.abc import Callable

import numpy as np

import kin
from kin.trajectory import joint_path, path_errors

from . import geometry
from .model import (
    ViewState,
    compute,
    joint_display,
    joint_from_display,
    joint_limits_display,
    readout_markdown,
)

log = logging.getLogger("armtol.viz")

NOMINAL_RGB = (150, 170, 195)
JOINT_RGB = (95, 105, 120)
GHOST_RGB = (255, 140, 0)
ELLIPSOID_RGB = (220, 30, 60)
CLOUD_RGB = (20, 20, 20)
BOX_RGB = (0, 150, 70)
PATH_RGB = (120, 60, 200)

TOL_FIELDS = (  # label, column, display unit -> SI factor
    ("Δa [mm]", 1, 1e-3),
    ("Δd [mm]", 3, 1e-3),
    ("Δα [deg]", 0, math.pi / 180),
    ("Δθ [deg]", 2, math.pi / 180),
)
DOE_STUDIES = (
    "whole-arm tolerances, e_g at the tool",
    "seed deviations on every link, e_g² at the tool",
    "seed 2³: link 1 deviations, e_g² at frame 1",
)


def preset_choices() -> dict[str, tuple[str, str]]:
    """Dropdown label -> (preset name, convention)."""
    out = {}
    for (name, conv) in sorted(kin.robotfile._PRESETS):
        out[f"{name} ({conv} DH)"] = (name, conv)
    return out


class Session:
    """A viewer session on a (gui, scene) pair; see the module docstring."""

    def __init__(self, gui, scene, robot: kin.DHRobot, notify: Callable, seed: int = 0,
                 label: str = "session") -> None:
        self.gui = gui
        self.scene = scene
        self._notify = notify
        self.label = label
        self.lock = threading.RLock()
        self.state = ViewState.default(robot, seed=seed)
        self.view = None
        self.last_update_s = math.nan
        self.waypoints: list[np.ndarray] = []
        self.path = None
        self.path_view = None
        self._play_stop = threading.Event()
        self._play_thread: threading.Thread | None = None
        self._doe_thread: threading.Thread | None = None
        self.closed = False
        self._arm_nodes: list = []
        self._joint_handles: list = []
        self._quiet = 0  # > 0 while the session itself sets GUI values (their callbacks are skipped)
        self.errors = 0  # handler exceptions caught (shown to the user as notifications)
        self._build_gui()
        self._build_static_scene()
        self._build_arm()
        self.update()

    # -- plumbing ----------------------------------------------------------------------------------
    def notify(self, client, title: str, body: str, color: str | None = None, **kw) -> None:
        try:
            self._notify(client, title, body, color=color, **kw)
        except Exception:  # noqa: BLE001 - a notification must never take a session down
            log.exception("notification failed")

    def guarded(self, fn: Callable) -> Callable:
        """Wrap a GUI callback: lock, run, and turn any exception into a notification."""

        def wrapper(event=None):
            client = getattr(event, "client", None)
            try:
                with self.lock:
                    if self.closed or self._quiet:
                        return
                    fn(event)
            except ValueError as exc:
                self.errors += 1
                self.notify(client, "Not applied", str(exc), color="red", auto_close_seconds=8)
            except Exception as exc:  # noqa: BLE001
                self.errors += 1
                log.error("handler failed in %s:\n%s", self.label, traceback.format_exc())
                self.notify(client, "Something went wrong", f"{type(exc).__name__}: {exc}. The viewer "
                            "keeps running; the last valid state is shown.", color="red")

        return wrapper

    @contextlib.contextmanager
    def quiet(self):
        """Context in which GUI values set by the session do not fire its callbacks."""
        self._quiet += 1
        try:
            yield
        finally:
            self._quiet -= 1

    def close(self) -> None:
        with self.lock:
            self.closed = True
            self._play_stop.set()

    # -- GUI ---------------------------------------------------------------------------------------
    def _build_gui(self) -> None:
        g = self.gui
        self.readout = g.add_markdown("computing…")
        tabs = g.add_tab_group()
        with tabs.add_tab("Arm"):
            self._build_arm_tab()
        with tabs.add_tab("Tolerances"):
            self._build_tolerance_tab()
        self.tab_path = tabs.add_tab("Path")
        with self.tab_path:
            self._build_path_tab()
        self.tab_doe = tabs.add_tab("DOE")
        with self.tab_doe:
            self._build_doe_tab()
        with tabs.add_tab("Calibration"):
            self._build_calibration_tab()
        with tabs.add_tab("Export"):
            self._build_export_tab()

    def _build_arm_tab(self) -> None:
        g = self.gui
        choices = preset_choices()
        current = next((k for k, v in choices.items() if v == (self.state.robot.name, self.state.robot.convention)),
                       None)
        options = list(choices) if current else [f"{self.state.robot.name} (file)"] + list(choices)
        self.robot_dropdown = g.add_dropdown("robot", options, initial_value=current or options[0])
        self.robot_dropdown.on_update(self.guarded(self._on_robot))
        self.upload = g.add_upload_button("load robot file (.toml)", mime_type="*/*",
                                          hint="an armtol robot file: see assets/robots/puma560.toml")
        self.upload.on_upload(self.guarded(self._on_upload))
        self.joint_folder = g.add_folder("joints")
        self.pose_buttons = None
        self._build_joint_controls()
        self.frames_box = g.add_checkbox("show link frames", initial_value=False)
        self.frames_box.on_update(self.guarded(lambda e: self.update()))
        reset = g.add_button("reset pose and tolerances")
        reset.on_click(self.guarded(self._on_reset))

    def _build_joint_controls(self) -> None:
        for h in self._joint_handles:
            h.remove()
        self._joint_handles = []
        robot = self.state.robot
        lim = joint_limits_display(robot)
        values = joint_display(robot, self.state.q)
        with self.joint_folder:
            if robot.named_poses:
                self.pose_buttons = self.gui.add_button_group("named pose", list(robot.named_poses))
                self.pose_buttons.on_click(self.guarded(self._on_pose))
                self._joint_handles.append(self.pose_buttons)
            self.joint_sliders = []
            for j in range(robot.n):
                unit = "deg" if robot.joint_types[j] == "R" else "mm"
                step = 0.1 if unit == "deg" else 1.0
                lo, hi = float(lim[j, 0]), float(lim[j, 1])
                s = self.gui.add_slider(f"q{j + 1} [{unit}]", min=lo, max=hi, step=step,
                                        initial_value=float(np.clip(round(values[j], 1), lo, hi)))
                s.on_update(self.guarded(self._on_joint))
                self.joint_sliders.append(s)
                self._joint_handles.append(s)

    def _build_tolerance_tab(self) -> None:
        g = self.gui
        n = self.state.robot.n
        self.link_dropdown = g.add_dropdown("apply to", ["all links"] + [f"link {i + 1}" for i in range(n)],
                                            initial_value="all links")
        self.link_dropdown.on_update(self.guarded(self._on_link_select))
        self.tol_inputs = []
        for label, col, unit in TOL_FIELDS:
            h = g.add_number(label, float(self.state.bounds[0, col] / unit), min=0.0, max=1000.0, step=0.001,
                             hint="± bound on this parameter")
            h.on_update(self.guarded(self._on_tolerance))
            self.tol_inputs.append(h)
        self.mode_dropdown = g.add_dropdown("mode", ["accuracy", "repeatability"], initial_value="accuracy",
                                            hint="accuracy: all parameters; repeatability: joint variables only")
        self.mode_dropdown.on_update(self.guarded(self._on_settings))
        self.dist_dropdown = g.add_dropdown("distribution", ["uniform", "normal"], initial_value="uniform",
                                            hint="uniform on ±Δ, or normal with ±Δ = ±kσ")
        self.dist_dropdown.on_update(self.guarded(self._on_settings))
        self.k_input = g.add_number("k (normal: Δ = kσ)", 3.0, min=0.5, max=10.0, step=0.5)
        self.k_input.on_update(self.guarded(self._on_settings))
        self.conf_slider = g.add_slider("confidence [%]", min=50.0, max=99.9, step=0.1, initial_value=95.0)
        self.conf_slider.on_update(self.guarded(self._on_settings))
        self.exag_slider = g.add_slider("exaggeration [log10 ×]", min=0.0, max=3.0, step=0.05, initial_value=math.log10(300.0),
                                        marks=((0, "×1"), (1, "×10"), (2, "×100"), (3, "×1000")))
        self.exag_slider.on_update(self.guarded(self._on_settings))
        self.mc_input = g.add_number("Monte Carlo samples (0 = off)", 0, min=0, max=20000, step=100)
        self.mc_input.on_update(self.guarded(self._on_settings))
        self.show_ellipsoid = g.add_checkbox("error ellipsoid", initial_value=True)
        self.show_box = g.add_checkbox("worst-case box (eq. 10)", initial_value=True)
        self.show_ghost = g.add_checkbox("perturbed arm", initial_value=True)
        for h in (self.show_ellipsoid, self.show_box, self.show_ghost):
            h.on_update(self.guarded(lambda e: self.update()))
        redraw = g.add_button("draw another perturbed arm")
        redraw.on_click(self.guarded(self._on_redraw))

    def _build_path_tab(self) -> None:
        g = self.gui
        self.path_md = g.add_markdown("No waypoints yet: set a pose, then add it.")
        add = g.add_button("add current pose as waypoint")
        add.on_click(self.guarded(self._on_add_waypoint))
        clear = g.add_button("clear waypoints")
        clear.on_click(self.guarded(self._on_clear_waypoints))
        self.samples_input = g.add_number("samples per segment", 30, min=2, max=500, step=1)
        self.samples_input.on_update(self.guarded(lambda e: self._rebuild_path()))
        self.play_button = g.add_button("play / pause")
        self.play_button.on_click(self.guarded(self._on_play))
        self.scrub = g.add_slider("position on path", min=0.0, max=1.0, step=0.001, initial_value=0.0)
        self.scrub.on_update(self.guarded(self._on_scrub))
        self.speed_input = g.add_number("speed [segments/s]", 0.5, min=0.05, max=10.0, step=0.05)
        self.path_ellipsoids = g.add_checkbox("ellipsoids along the path", initial_value=True)
        self.path_ellipsoids.on_update(self.guarded(lambda e: self._draw_path()))
        # plots are created on first use: the first plotly element makes viser send plotly.js (~1.7 MB
        # compressed) to the browser, which would slow every page load
        self.path_plot = self.path_plot2 = None

    def _build_doe_tab(self) -> None:
        g = self.gui
        self.doe_dropdown = g.add_dropdown("study", list(DOE_STUDIES), initial_value=DOE_STUDIES[0])
        run = g.add_button("run at the current pose")
        run.on_click(self.guarded(self._on_doe))
        self.doe_md = g.add_markdown("Runs a 2^k design on the tolerances with `kin` and analyses it with `doe`.")
        self.doe_plot = self.doe_plot2 = None

    def _build_calibration_tab(self) -> None:
        g = self.gui
        g.add_markdown("Treats the orange perturbed arm as the real robot: measures its tool at random poses "
                       "(a simulated laser tracker with noise), identifies its DH deviations, and drives it with "
                       "compensated joint commands — the **green** arm and ellipsoid. Red: before calibration.")
        self.cal_poses = g.add_number("measured poses", 50, min=10, max=500, step=1)
        self.cal_noise = g.add_number("tracker noise [mm]", 0.01, min=0.0001, max=1.0, step=0.001)
        self.cal_full = g.add_checkbox("full poses (position + orientation)", initial_value=False)
        run = g.add_button("measure and calibrate")
        run.on_click(self.guarded(self._on_calibrate))
        clear = g.add_button("clear calibration")
        clear.on_click(self.guarded(self._on_clear_calibration))
        self.cal_md = g.add_markdown("Not calibrated.")
        self.calib = None
        self.comp_links = self.comp_joints = self.comp_ellipsoid = None

    def _build_export_tab(self) -> None:
        g = self.gui
        b1 = g.add_button("download analysis (JSON)")
        b1.on_click(self.guarded(self._on_export_json))
        b2 = g.add_button("download path errors (CSV)")
        b2.on_click(self.guarded(self._on_export_csv))
        b3 = g.add_button("screenshot (PNG)")
        b3.on_click(self.guarded(self._on_screenshot))
        b4 = g.add_button("download robot file (TOML)")
        b4.on_click(self.guarded(self._on_export_robot))

    # -- scene -------------------------------------------------------------------------------------
    def _build_static_scene(self) -> None:
        s = self.scene
        s.set_up_direction("+z")
        # without the (slow) environment map the default lights alone leave metal-like materials dark
        s.add_light_hemisphere("/armtol/light/sky", sky_color=(255, 255, 255), ground_color=(90, 90, 100),
                               intensity=1.2)
        s.add_light_directional("/armtol/light/sun", intensity=1.6, position=(2.0, -3.0, 4.0))
        self.overlay_ellipsoid = s.add_icosphere("/armtol/overlay/ellipsoid", radius=1.0, color=ELLIPSOID_RGB,
                                                 subdivisions=3, opacity=0.55, cast_shadow=False)
        self.overlay_box = s.add_box("/armtol/overlay/box", color=BOX_RGB, dimensions=(1.0, 1.0, 1.0),
                                     wireframe=True, cast_shadow=False)
        self.overlay_cloud = None
        self.overlay_label = s.add_label("/armtol/overlay/label", "", font_screen_scale=0.9, anchor="bottom-left")
        self.path_line = None
        self.path_balls = None
        self.frames_node = None

    def _build_arm(self) -> None:
        for node in self._arm_nodes:
            node.remove()
        self._arm_nodes = []
        self.comp_links = self.comp_joints = None
        s = self.scene
        robot = self.state.robot
        size = geometry.robot_scale(robot)
        self.r_link = 0.018 * size
        self.r_joint = 0.03 * size
        self.l_joint = 0.075 * size
        floor = geometry.floor_height(robot)
        self._arm_nodes.append(s.add_grid("/armtol/floor", width=3 * size, height=3 * size,
                                          cell_size=0.1, section_size=0.5, position=(0.0, 0.0, floor)))
        base = robot.base[:3, 3]
        ped_h = max(base[2] - floor, 1e-3)
        cv, cf = geometry.unit_cylinder()
        self._arm_nodes.append(s.add_mesh_simple("/armtol/pedestal", cv, cf, color=(150, 150, 155),
                                                 scale=(1.6 * self.r_joint, 1.6 * self.r_joint, ped_h),
                                                 position=(base[0], base[1], floor)))
        nom = geometry.skeleton(robot, self.state.q)
        jv, jf = geometry.unit_joint()

        def batched(name, verts, faces, inst, rgb, opacity=None):
            pos, wxyz, scl = inst
            return s.add_batched_meshes_simple(name, verts, faces, batched_wxyzs=wxyz, batched_positions=pos,
                                               batched_scales=scl, batched_colors=rgb, opacity=opacity,
                                               lod="off", cast_shadow=False, receive_shadow=False)

        self.nom_links = batched("/armtol/nominal/links", cv, cf, geometry.segment_instances(nom, self.r_link),
                                 NOMINAL_RGB)
        self.nom_joints = batched("/armtol/nominal/joints", jv, jf,
                                  geometry.joint_instances(nom, self.r_joint, self.l_joint), JOINT_RGB)
        self.ghost_links = batched("/armtol/ghost/links", cv, cf, geometry.segment_instances(nom, self.r_link * 1.05),
                                   GHOST_RGB, opacity=0.4)
        self.ghost_joints = batched("/armtol/ghost/joints", jv, jf,
                                    geometry.joint_instances(nom, self.r_joint * 1.05, self.l_joint), GHOST_RGB,
                                    opacity=0.4)
        self.tool_ball = s.add_icosphere("/armtol/nominal/tool", radius=0.3 * self.r_joint, color=(30, 30, 30))
        self._arm_nodes += [self.nom_links, self.nom_joints, self.ghost_links, self.ghost_joints, self.tool_ball]

    def set_camera(self, client) -> None:
        """Look at the arm from the front-right, at a distance that shows all of it."""
        size = geometry.robot_scale(self.state.robot)
        sk = geometry.skeleton(self.state.robot, self.state.q)
        pts = np.concatenate([sk.starts, sk.ends])
        target = 0.5 * (pts.min(0) + pts.max(0))
        client.camera.position = tuple(target + np.array([0.8, -1.05, 0.45]) * size)
        client.camera.look_at = tuple(target)

    # -- the update: state -> view -> scene and readouts -------------------------------------------
    def update(self) -> None:
        t0 = time.perf_counter()
        st = self.state
        view = compute(st)
        self.view = view
        k = st.exaggeration
        with self._atomic():
            for handle, inst in (
                (self.nom_links, geometry.segment_instances(view.nominal, self.r_link)),
                (self.nom_joints, geometry.joint_instances(view.nominal, self.r_joint, self.l_joint)),
                (self.ghost_links, geometry.segment_instances(view.ghost, self.r_link * 1.05)),
                (self.ghost_joints, geometry.joint_instances(view.ghost, self.r_joint * 1.05, self.l_joint)),
            ):
                handle.batched_positions, handle.batched_wxyzs, handle.batched_scales = inst
            self.ghost_links.visible = self.ghost_joints.visible = bool(self.show_ghost.value)
            self.tool_ball.position = view.tool
            cur = view.current
            ell_ok = bool(self.show_ellipsoid.value) and cur.radii.max() > 0
            self.overlay_ellipsoid.visible = ell_ok
            if ell_ok:
                R = cur.axes.copy()
                if np.linalg.det(R) < 0:
                    R[:, 2] *= -1
                self.overlay_ellipsoid.position = view.tool
                self.overlay_ellipsoid.wxyz = geometry.quat_from_matrix(R)
                self.overlay_ellipsoid.scale = tuple(np.maximum(cur.radii * k, 1e-9))
            box_ok = bool(self.show_box.value) and cur.axis.max() > 0
            self.overlay_box.visible = box_ok
            if box_ok:
                self.overlay_box.position = view.tool
                self.overlay_box.scale = tuple(np.maximum(2 * cur.axis * k, 1e-9))
            self._draw_cloud(view)
            self.overlay_label.position = view.tool + np.array([0.02, 0.0, 0.02]) * geometry.robot_scale(st.robot)
            self.overlay_label.text = (f"×{k:.0f}  e_g {cur.global_error * 1e3:.3f} mm ({st.mode})"
                                       if k >= 1.5 else f"×1  e_g {cur.global_error * 1e3:.3f} mm ({st.mode})")
            self._draw_frames(view)
            extra = self._draw_compensated(view)
            self.readout.content = readout_markdown(view) + extra
        self.last_update_s = time.perf_counter() - t0

    def _atomic(self):
        """Batch this update's scene messages where the API allows it."""
        atomic = getattr(self.scene, "atomic", None)
        return atomic() if callable(atomic) else contextlib.nullcontext()

    def _draw_cloud(self, view) -> None:
        if view.cloud is None:
            if self.overlay_cloud is not None:
                self.overlay_cloud.visible = False
            return
        size = geometry.robot_scale(self.state.robot)
        # offsets about the tool point, float32: a float16 cloud at 0.6 m collapses sub-mm spreads
        if self.overlay_cloud is None or self.overlay_cloud.points.shape != view.cloud.shape:
            if self.overlay_cloud is not None:
                self.overlay_cloud.remove()
            self.overlay_cloud = self.scene.add_point_cloud(
                "/armtol/overlay/cloud", view.cloud, colors=CLOUD_RGB, point_size=0.004 * size,
                precision="float32", position=view.tool, point_shape="circle")
        else:
            self.overlay_cloud.points = view.cloud
            self.overlay_cloud.position = view.tool
            self.overlay_cloud.visible = True

    def _draw_frames(self, view) -> None:
        show = bool(self.frames_box.value)
        if not show:
            if self.frames_node is not None:
                self.frames_node.visible = False
            return
        F = view.nominal.frames
        wxyz = geometry.quat_from_matrix(F[:, :3, :3]).astype(np.float32)
        pos = F[:, :3, 3].astype(np.float32)
        size = geometry.robot_scale(self.state.robot)
        if self.frames_node is None or len(self.frames_node.batched_positions) != len(pos):
            if self.frames_node is not None:
                self.frames_node.remove()
            self.frames_node = self.scene.add_batched_axes("/armtol/frames", batched_wxyzs=wxyz,
                                                           batched_positions=pos, axes_length=0.08 * size,
                                                           axes_radius=0.004 * size)
        else:
            self.frames_node.batched_wxyzs, self.frames_node.batched_positions = wxyz, pos
            self.frames_node.visible = True

    # -- callbacks ---------------------------------------------------------------------------------
    def _on_joint(self, event) -> None:
        values = [s.value for s in self.joint_sliders]
        self.state.q = joint_from_display(self.state.robot, values)
        self.update()

    def set_joints_display(self, values) -> None:
        """Move the sliders (and so the arm) to display-unit joint values: one update, not n."""
        with self.quiet():
            for s, v in zip(self.joint_sliders, values, strict=True):
                s.value = float(np.clip(v, s.min, s.max))
        self.state.q = joint_from_display(self.state.robot, [s.value for s in self.joint_sliders])
        self.update()

    def _on_pose(self, event) -> None:
        name = event.target.value
        self.set_joints_display(joint_display(self.state.robot, self.state.robot.named_poses[name]))

    def _on_reset(self, event) -> None:
        robot = self.state.robot
        seed = self.state.seed
        self.state = ViewState.default(robot, seed=seed)
        with self.quiet():
            self.link_dropdown.value = "all links"
            self._sync_tolerance_inputs()
            self.mode_dropdown.value = "accuracy"
            self.dist_dropdown.value = "uniform"
            self.k_input.value = 3.0
            self.conf_slider.value = 95.0
            self.exag_slider.value = math.log10(300.0)
            self.mc_input.value = 0
        self.set_joints_display(joint_display(robot, self.state.q))

    def set_robot(self, robot: kin.DHRobot) -> None:
        self._on_play_stop()
        self._clear_calibration()
        self.state.set_robot(robot)
        self.waypoints = []
        self.path = None
        self._build_joint_controls()
        with self.quiet():
            self.link_dropdown.options = ["all links"] + [f"link {i + 1}" for i in range(robot.n)]
            self.link_dropdown.value = "all links"
            self._sync_tolerance_inputs()
        self._build_arm()
        self._draw_path()
        self.update()

    def _on_robot(self, event) -> None:
        choice = preset_choices().get(self.robot_dropdown.value)
        if choice is None:
            return
        name, conv = choice
        if (name, conv) != (self.state.robot.name, self.state.robot.convention):
            self.set_robot(kin.load_robot(name, convention=conv))

    def _on_upload(self, event) -> None:
        f = event.target.value
        try:
            data = tomllib.loads(f.content.decode("utf-8"))
        except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise ValueError(f"{f.name}: not a TOML robot file ({exc})") from exc
        robot = kin.robot_from_dict(data, origin=f.name)
        self.set_robot(robot)
        self.notify(getattr(event, "client", None), "Robot loaded",
                    f"{robot.name}: {robot.n} joints ({robot.convention} DH)", color="green", auto_close_seconds=4)

    def _selected_links(self) -> np.ndarray:
        v = self.link_dropdown.value
        if v == "all links":
            return np.arange(self.state.robot.n)
        return np.array([int(v.split()[1]) - 1])

    def _sync_tolerance_inputs(self) -> None:
        i = self._selected_links()[0]
        with self.quiet():
            for h, (_, col, unit) in zip(self.tol_inputs, TOL_FIELDS, strict=True):
                h.value = float(round(self.state.bounds[i, col] / unit, 9))

    def _on_link_select(self, event) -> None:
        self._sync_tolerance_inputs()

    def _on_tolerance(self, event) -> None:
        rows = self._selected_links()
        new = self.state.bounds.copy()
        for h, (label, col, unit) in zip(self.tol_inputs, TOL_FIELDS, strict=True):
            v = h.value
            if v is None or not math.isfinite(v) or v < 0:
                raise ValueError(f"{label}: a ± bound must be a number >= 0, got {v!r}")
            new[rows, col] = v * unit
        self.state.bounds = new
        self.update()
        self._refresh_path_plot()

    def _on_settings(self, event) -> None:
        st = self.state
        st.mode = self.mode_dropdown.value
        st.distribution = self.dist_dropdown.value
        k = self.k_input.value
        if k is None or not (k > 0):
            raise ValueError(f"k: expected a positive number, got {k!r}")
        st.k_sigma = float(k)
        conf = self.conf_slider.value / 100.0
        if not (0 < conf < 1):
            raise ValueError(f"confidence: expected 50-99.9 %, got {self.conf_slider.value!r}")
        st.confidence = conf
        st.exaggeration = float(10 ** self.exag_slider.value)
        n = self.mc_input.value
        if n is None or n < 0 or n > 20000:
            raise ValueError(f"Monte Carlo samples: expected 0 to 20000, got {n!r}")
        st.mc_samples = int(n)
        self.update()
        self._refresh_path_plot()

    def _on_redraw(self, event) -> None:
        self.state.redraw()
        self.update()

    # -- path --------------------------------------------------------------------------------------
    def _on_add_waypoint(self, event) -> None:
        self.waypoints.append(self.state.q.copy())
        self._rebuild_path()

    def _on_clear_waypoints(self, event) -> None:
        self._on_play_stop()
        self.waypoints = []
        self._rebuild_path()

    def _rebuild_path(self) -> None:
        m = len(self.waypoints)
        if m < 2:
            self.path = None
            self.path_md.content = (f"{m} waypoint{'s' if m != 1 else ''}: add at least two." if m else
                                    "No waypoints yet: set a pose, then add it.")
            self._draw_path()
            return
        k = int(self.samples_input.value)
        if k < 2:
            raise ValueError(f"samples per segment: expected at least 2, got {k}")
        self.path = joint_path(np.array(self.waypoints), samples_per_segment=k, profile="quintic")
        self.path_md.content = f"{m} waypoints, {len(self.path)} samples (quintic rest-to-rest segments)."
        self._refresh_path_plot()  # draws the path too

    def _draw_path(self) -> None:
        if self.path_line is not None:
            self.path_line.remove()
            self.path_line = None
        if self.path_balls is not None:
            self.path_balls.remove()
            self.path_balls = None
        if self.path is None:
            return
        st = self.state
        pe = path_errors(st.robot, self.path, st.tolerances, st.confidence, st.distribution)
        self.path_view = pe
        P = pe.position.astype(np.float32)
        segs = np.stack([P[:-1], P[1:]], axis=1)
        size = geometry.robot_scale(st.robot)
        self.path_line = self.scene.add_line_segments("/armtol/path/line", segs, colors=PATH_RGB,
                                                      thickness=0.004 * size)
        if self.path_ellipsoids.value:
            every = max(1, len(self.path) // 40)
            idx = np.arange(0, len(self.path), every)
            R = pe.ellipsoid.axes[idx].copy()
            flip = np.linalg.det(R) < 0
            R[flip, :, 2] *= -1
            verts, faces = _icosphere()
            scales = np.maximum(pe.ellipsoid.radii[idx] * st.exaggeration, 1e-9).astype(np.float32)
            self.path_balls = self.scene.add_batched_meshes_simple(
                "/armtol/path/ellipsoids", verts, faces, batched_wxyzs=geometry.quat_from_matrix(R).astype(np.float32),
                batched_positions=P[idx], batched_scales=scales, batched_colors=ELLIPSOID_RGB, opacity=0.35,
                lod="off", cast_shadow=False)

    def _refresh_path_plot(self) -> None:
        if self.path is None:
            return
        self._draw_path()
        pe = self.path_view
        import plotly.graph_objects as go

        t = self.path.t
        fig = go.Figure()
        for i, name in enumerate(("e_x", "e_y", "e_z")):
            fig.add_trace(go.Scatter(x=t, y=pe.accuracy.axis[:, i] * 1e3, name=f"{name} accuracy", mode="lines"))
        fig.add_trace(go.Scatter(x=t, y=pe.accuracy.global_error * 1e3, name="e_g accuracy", line=dict(width=3)))
        fig.add_trace(go.Scatter(x=t, y=pe.repeatability.global_error * 1e3, name="e_g repeatability",
                                 line=dict(dash="dash", width=3)))
        fig.update_layout(title="First-order errors along the path [mm]", xaxis_title="t [s]", height=300,
                          margin=dict(l=10, r=10, t=40, b=10), legend=dict(font=dict(size=9)))
        k = self.state.exaggeration
        fig2 = go.Figure()
        P = pe.position * 1e3
        for (a, b, ell, name) in ((0, 1, pe.ellipse_xy, "XY"), (0, 2, pe.ellipse_xz, "XZ")):
            fig2.add_trace(go.Scatter(x=P[:, a], y=P[:, b], name=f"path {name}", mode="lines"))
            every = max(1, len(t) // 12)
            th = np.linspace(0, 2 * np.pi, 40)
            xs, ys = [], []
            for i in range(0, len(t), every):
                pts = ell.axes[i] @ (ell.radii[i, :, None] * np.stack([np.cos(th), np.sin(th)])) * 1e3 * k
                xs += list(P[i, a] + pts[0]) + [None]
                ys += list(P[i, b] + pts[1]) + [None]
            fig2.add_trace(go.Scatter(x=xs, y=ys, name=f"{name} ellipses ×{k:.0f}", mode="lines",
                                      line=dict(width=1)))
        fig2.update_layout(title="Path projections [mm] with error ellipses (seed Figs. 4–5)", height=320,
                           margin=dict(l=10, r=10, t=40, b=10), legend=dict(font=dict(size=9)))
        if self.path_plot is None:
            with self.tab_path:
                self.path_plot = self.gui.add_plotly(fig, aspect=1.2)
                self.path_plot2 = self.gui.add_plotly(fig2, aspect=1.1)
        else:
            self.path_plot.figure, self.path_plot2.figure = fig, fig2

    def _on_scrub(self, event) -> None:
        if self.path is None:
            return
        i = int(round(self.scrub.value * (len(self.path) - 1)))
        self.set_joints_display(joint_display(self.state.robot, self.path.q[i]))

    def _on_play(self, event) -> None:
        if self._play_thread is not None and self._play_thread.is_alive():
            self._on_play_stop()
            return
        if self.path is None:
            raise ValueError("add at least two waypoints before playing the path")
        self._play_stop = threading.Event()
        self._play_thread = threading.Thread(target=self._play_loop, args=(self._play_stop,), daemon=True,
                                             name=f"armtol-play-{self.label}")
        self._play_thread.start()

    def _on_play_stop(self) -> None:
        self._play_stop.set()

    def _play_loop(self, stop: threading.Event) -> None:
        dt = 1 / 20
        pos = float(self.scrub.value)
        while not stop.is_set():
            with self.lock:
                if self.closed or self.path is None:
                    return
                segments = len(self.path.waypoints) - 1
                pos = (pos + dt * float(self.speed_input.value) / segments) % 1.0
                try:
                    with self.quiet():
                        self.scrub.value = pos
                    self._on_scrub(None)
                except Exception:  # noqa: BLE001
                    log.exception("play loop")
                    return
            stop.wait(dt)

    # -- DOE ---------------------------------------------------------------------------------------
    def _on_doe(self, event) -> None:
        if self._doe_thread is not None and self._doe_thread.is_alive():
            raise ValueError("a study is already running in this session")
        client = getattr(event, "client", None)
        study = self.doe_dropdown.value
        robot, q = self.state.robot, self.state.q.copy()
        note = None
        if client is not None:
            note = client.add_notification("DOE", f"running: {study}", loading=True, with_close_button=False)
        self._doe_thread = threading.Thread(target=self._doe_worker, args=(study, robot, q, client, note),
                                            daemon=True, name=f"armtol-doe-{self.label}")
        self._doe_thread.start()

    def _doe_worker(self, study, robot, q, client, note) -> None:
        from doe import experiments as E
        from doe import plots
        from doe.report import conclusion

        try:
            if study == DOE_STUDIES[0]:
                ex = E.whole_arm_tolerance_study(robot, q[None])
            elif study == DOE_STUDIES[1]:
                ex = E.seed_arm_study(robot, q)
            else:
                if robot.n < 1:
                    raise ValueError("the robot has no link 1")
                ex = E.tolerance_experiment(robot, q, E.seed_factors((1,)), response="e_g2", frame=1,
                                            levels="deviation")
            fit = ex.fit("full")
            an = fit.anova()
            order = np.argsort(an.share)[::-1]
            rows = ["| term | effect | share |", "|---|---:|---:|"]
            rows += [f"| {an.terms[i]} | {fit.effects[1 + i]:+.4g} | {an.share[i]:.1%} |" for i in order[:8]]
            text = f"**{ex.response_label}**\n\n{conclusion(fit, ex)}\n\n" + "\n".join(rows)
            fig1, fig2 = plots.plotly_pareto(fit), plots.plotly_interactions(fit)
            with self.lock:
                if self.closed:
                    return
                self.doe_md.content = text
                if self.doe_plot is None:
                    with self.tab_doe:
                        self.doe_plot = self.gui.add_plotly(fig1, aspect=1.3)
                        self.doe_plot2 = self.gui.add_plotly(fig2, aspect=1.3)
                else:
                    self.doe_plot.figure, self.doe_plot2.figure = fig1, fig2
            if note is not None:
                note.title, note.body, note.loading, note.with_close_button = "DOE done", study, False, True
                note.color = "green"
        except Exception as exc:  # noqa: BLE001
            log.error("DOE failed:\n%s", traceback.format_exc())
            if note is not None:
                note.title, note.body, note.loading, note.with_close_button = "DOE failed", str(exc), False, True
                note.color = "red"

    # -- calibration -------------------------------------------------------------------------------
    def _on_calibrate(self, event) -> None:
        from kin import calibration as C

        st = self.state
        robot = st.robot
        m = int(self.cal_poses.value)
        noise = float(self.cal_noise.value) * 1e-3
        if not (10 <= m <= 500) or not (noise > 0):
            raise ValueError("calibration: 10 to 500 poses and a positive tracker noise, please")
        rng = np.random.default_rng(st.seed)
        q = C.random_poses(robot, m + 30, rng)
        true_delta = st.delta.copy()
        data = C.simulate_measurements(robot, q[:m], kin.Tolerances(), noise, noise, bool(self.cal_full.value), rng,
                                       true_delta=true_delta)
        res = kin.calibrate(robot, data.q, data.measured, position_noise=noise, orientation_noise=noise)
        hold = q[m:]
        P = kin.fkine(robot, hold, true_delta)[:, :3, 3]
        before = np.linalg.norm(P - kin.fkine(robot, hold)[:, :3, 3], axis=1) * 1e3
        after = np.linalg.norm(P - kin.fkine(robot, hold, res.delta)[:, :3, 3], axis=1) * 1e3
        self.calib = {"result": res, "true_delta": true_delta, "robot": robot}
        self.cal_md.content = (
            f"**{int(res.identifiable.sum())} of {res.identifiable.size} parameters identified** from {m} "
            f"{'poses' if self.cal_full.value else 'positions'}; model error on 30 held-out poses: rms "
            f"{np.sqrt(np.mean(before**2)):.4f} mm before, {np.sqrt(np.mean(after**2)):.4f} mm after "
            f"(noise {noise * 1e3 * np.sqrt(3):.4f} mm rms).\n\n```\n{res.identifiability.report()}\n```")
        self.update()

    def _clear_calibration(self) -> None:
        self.calib = None
        for h in (self.comp_links, self.comp_joints, self.comp_ellipsoid):
            if h is not None:
                h.visible = False
        if hasattr(self, "cal_md"):
            self.cal_md.content = "Not calibrated."

    def _on_clear_calibration(self, event) -> None:
        self._clear_calibration()
        self.update()

    def _draw_compensated(self, view) -> str:
        """The real (perturbed) robot driven with compensated commands, and its calibrated ellipsoid."""
        if self.calib is None:
            return ""
        st, res, true = self.state, self.calib["result"], self.calib["true_delta"]
        try:
            q_cmd = kin.compensate(st.robot, res.delta, st.q, position_only=not self.cal_full.value)
        except ValueError:
            for h in (self.comp_links, self.comp_joints, self.comp_ellipsoid):
                if h is not None:
                    h.visible = False
            return "\n\ncompensation: this pose cannot be reached by the identified robot"
        raw = geometry.skeleton(st.robot, q_cmd, true)
        comp = geometry.exaggerate(raw, view.nominal, st.exaggeration)
        cv, cf = geometry.unit_cylinder()
        jv, jf = geometry.unit_joint()
        links = geometry.segment_instances(comp, self.r_link * 1.08)
        joints = geometry.joint_instances(comp, self.r_joint * 1.08, self.l_joint)
        if self.comp_links is None:
            kw = dict(batched_colors=(30, 170, 80), opacity=0.45, lod="off", cast_shadow=False, receive_shadow=False)
            self.comp_links = self.scene.add_batched_meshes_simple(
                "/armtol/compensated/links", cv, cf, batched_wxyzs=links[1], batched_positions=links[0],
                batched_scales=links[2], **kw)
            self.comp_joints = self.scene.add_batched_meshes_simple(
                "/armtol/compensated/joints", jv, jf, batched_wxyzs=joints[1], batched_positions=joints[0],
                batched_scales=joints[2], **kw)
            self._arm_nodes += [self.comp_links, self.comp_joints]
        else:
            self.comp_links.batched_positions, self.comp_links.batched_wxyzs, self.comp_links.batched_scales = links
            self.comp_joints.batched_positions, self.comp_joints.batched_wxyzs, self.comp_joints.batched_scales = joints
        self.comp_links.visible = self.comp_joints.visible = True
        ell = kin.ellipsoid(res.pose_covariance(st.robot, q_cmd)[:3, :3], st.confidence)
        R = ell.axes.copy()
        if np.linalg.det(R) < 0:
            R[:, 2] *= -1
        if self.comp_ellipsoid is None:
            self.comp_ellipsoid = self.scene.add_icosphere("/armtol/overlay/calibrated", radius=1.0,
                                                           color=(30, 170, 80), opacity=0.6, cast_shadow=False)
        self.comp_ellipsoid.position = view.tool
        self.comp_ellipsoid.wxyz = geometry.quat_from_matrix(R)
        self.comp_ellipsoid.scale = tuple(np.maximum(ell.radii * st.exaggeration, 1e-9))
        self.comp_ellipsoid.visible = True
        err = np.linalg.norm(raw.tool - view.tool) * 1e3
        stale = "" if np.array_equal(true, st.delta) else " (the perturbed arm changed since: re-run)"
        return (f"\n\n**calibrated**: compensated arm {err:.4f} mm off (uncalibrated "
                f"{np.linalg.norm(view.ghost_error) * 1e3:.4f} mm); calibrated ellipsoid "
                + " / ".join(f"{v * 1e3:.4f}" for v in ell.radii) + f" mm{stale}")

    # -- export ------------------------------------------------------------------------------------
    def analysis_dict(self) -> dict:
        st = self.state
        out = {
            "robot": st.robot.name, "convention": st.robot.convention,
            "q_display": [float(v) for v in joint_display(st.robot, st.q)],
            "q_units": ["deg" if c == "R" else "mm" for c in st.robot.joint_types],
            "tolerances_per_link": [
                {"alpha_deg": float(np.degrees(b[0])), "a_mm": float(b[1] * 1e3),
                 "theta_deg": float(np.degrees(b[2])), "d_mm": float(b[3] * 1e3)} for b in st.bounds
            ],
            "mode": st.mode, "distribution": st.distribution, "k_sigma": st.k_sigma,
            "exaggeration": st.exaggeration,
        }
        out.update(self.view.readouts())
        return out

    def _on_export_json(self, event) -> None:
        data = json.dumps(self.analysis_dict(), indent=2).encode()
        self._download(event, "armtol-analysis.json", data)

    def _on_export_csv(self, event) -> None:
        if self.path is None:
            raise ValueError("no path yet: add at least two waypoints")
        buf = io.StringIO()
        rows = self.path_view.table()
        w = csv.DictWriter(buf, fieldnames=["t_s", *rows[0].keys()])
        w.writeheader()
        for t, r in zip(self.path.t, rows, strict=True):
            w.writerow({"t_s": float(t), **r})
        self._download(event, "armtol-path-errors.csv", buf.getvalue().encode())

    def _on_export_robot(self, event) -> None:
        self._download(event, f"{self.state.robot.name}.toml", kin.robot_to_toml(self.state.robot).encode())

    def _on_screenshot(self, event) -> None:
        client = getattr(event, "client", None)
        if client is None:
            raise ValueError("a screenshot needs a browser client")
        img = client.get_render(height=720, width=1280, transport_format="png", timeout=20.0)
        import matplotlib.image

        buf = io.BytesIO()
        matplotlib.image.imsave(buf, img, format="png")
        client.send_file_download("armtol-screenshot.png", buf.getvalue(), save_immediately=True)

    def _download(self, event, name: str, data: bytes) -> None:
        client = getattr(event, "client", None)
        if client is None:
            raise ValueError("a download needs a browser client")
        client.send_file_download(name, data, save_immediately=True)


def _icosphere():
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    return np.asarray(m.vertices, dtype=np.float32), np.asarray(m.faces, dtype=np.uint32)
