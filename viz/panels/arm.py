"""The Arm tab: robot preset or uploaded robot file, joint sliders within the limits, named poses."""

from __future__ import annotations

import numpy as np

import kin

from .. import limits
from ..model import joint_limits_display
from . import Panel


def preset_choices() -> dict[str, tuple[str, str]]:
    """Dropdown label -> (preset name, convention)."""
    return {f"{name} ({conv} DH)": (name, conv) for (name, conv) in sorted(kin.robotfile._PRESETS)}


def robot_label(robot: kin.DHRobot) -> str:
    return f"{robot.name} ({robot.convention} DH)"


class ArmPanel(Panel):
    title = "Arm"

    def __init__(self, session) -> None:
        super().__init__(session)
        g = self.gui
        self.uploaded: dict[str, kin.DHRobot] = {}  # dropdown label -> robot loaded from a file
        self.robot_dropdown = g.add_dropdown("robot", self._options(), initial_value=self._current_label())
        session.bind(self.robot_dropdown, lambda v: limits.check_choice("robot", v, self._options()), self._on_robot)
        self.upload = g.add_upload_button("load robot file (.toml, .yaml)", mime_type="*/*",
                                          hint="an armtol robot file, as `armtol robots puma560 --toml` writes")
        self.upload.on_upload(session.guarded(self._on_upload))
        frame = g.add_button("frame the arm", hint="point the camera at the whole arm")
        session.on_click(frame, self._on_frame)
        self.joint_folder = g.add_folder("joints")
        self._joint_handles: list = []
        self.joint_sliders: list = []
        self.pose_buttons = None
        self._build_joint_controls()
        reset = g.add_button("reset pose and tolerances")
        session.on_click(reset, self._on_reset)

    def _options(self) -> list[str]:
        return list(preset_choices()) + list(self.uploaded)

    def _current_label(self) -> str:
        robot = self.state.robot
        for label, (name, conv) in preset_choices().items():
            if (name, conv) == (robot.name, robot.convention) and kin.load_robot(name, conv) == robot:
                return label
        label = f"{robot_label(robot)} from file"
        self.uploaded[label] = robot
        return label

    def _build_joint_controls(self) -> None:
        for h in self._joint_handles:
            h.remove()
        self._joint_handles, self.joint_sliders = [], []
        robot = self.state.robot
        lim = joint_limits_display(robot)
        values = robot.to_display(self.state.q)
        s = self.session
        with self.joint_folder:
            if robot.named_poses:
                self.pose_buttons = self.gui.add_button_group("named pose", list(robot.named_poses))
                self.pose_buttons.on_click(s.guarded(self._on_pose))
                self._joint_handles.append(self.pose_buttons)
            for j in range(robot.n):
                unit = "deg" if robot.joint_types[j] == "R" else "mm"
                lo, hi = float(lim[j, 0]), float(lim[j, 1])
                label = f"q{j + 1} [{unit}]"
                h = self.gui.add_slider(label, min=lo, max=hi, step=0.1 if unit == "deg" else 1.0,
                                        initial_value=float(np.clip(round(values[j], 1), lo, hi)))
                field = limits.joint_field(label, lo, hi)
                s.bind(h, field.check, lambda v, j=j: self._on_joint(j, v))
                self.joint_sliders.append(h)
                self._joint_handles.append(h)

    def _on_joint(self, j: int, value: float) -> None:
        q = self.state.q.copy()  # only joint j changes: the others keep their SI values exactly
        q[j] = np.radians(value) if self.state.robot.is_revolute[j] else value * 1e-3
        self.state.q = q
        self.session.request("view")

    def show_joints(self, q: np.ndarray) -> None:
        """Set the state's joints to ``q`` (SI, clipped to the slider limits) and show them in the sliders."""
        robot = self.state.robot
        lim = joint_limits_display(robot)
        shown = np.clip(robot.to_display(q), lim[:, 0], lim[:, 1])
        for h, v in zip(self.joint_sliders, shown, strict=True):
            self.session.set_widget(h, float(v))
        self.state.q = robot.from_display(shown)

    def _on_pose(self, event) -> None:
        name = limits.check_choice("named pose", event.target.value, list(self.state.robot.named_poses))
        self.session.set_joints(self.state.robot.named_poses[name])

    def _on_frame(self, event) -> None:
        client = getattr(event, "client", None)
        for c in ([client] if client is not None else self.session.clients()):
            self.session.frame_camera(c)

    def _on_reset(self, event) -> None:
        self.session.panels["tolerances"].reset()
        self.session.set_joints(self.state.q)

    def _on_robot(self, label: str) -> None:
        if label in self.uploaded:
            robot = self.uploaded[label]
        else:
            name, conv = preset_choices()[label]
            robot = kin.load_robot(name, convention=conv)
        if robot != self.state.robot:
            self.session.set_robot(robot)

    def _on_upload(self, event) -> None:
        f = event.target.value
        if len(f.content) > limits.UPLOAD_BYTES:
            raise limits.FieldError(f"{f.name}: {len(f.content):,} bytes; a robot file may have at most "
                                    f"{limits.UPLOAD_BYTES:,}")
        robot = kin.robotfile.robot_from_bytes(f.content, f.name)  # TOML or YAML, as the CLI reads them
        label = f"{robot_label(robot)} from {f.name}"[:80]
        self.uploaded[label] = robot
        self.session.set_robot(robot)
        self.robot_dropdown.options = self._options()
        self.session.set_widget(self.robot_dropdown, label)
        self.session.notify(getattr(event, "client", None), "Robot loaded",
                            f"{robot.name}: {robot.n} joints ({robot.convention} DH)", color="green",
                            auto_close_seconds=4)

    def on_robot(self, robot) -> None:
        self._build_joint_controls()
        label = next((k for k, v in preset_choices().items() if v == (robot.name, robot.convention)
                      and kin.load_robot(*v) == robot), None)
        if label is not None:
            self.session.set_widget(self.robot_dropdown, label)

