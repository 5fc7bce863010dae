"""The Tour tab: five steps for a first-time user, each setting the scene to show its point."""

from __future__ import annotations

from . import Panel

STEPS = (
    ("1 · nominal and perturbed",
     "The **grey** arm is the PUMA 560 as designed. The **orange** arm is one arm built within the tolerances "
     "(Δa, Δd = 0.05 mm, Δα, Δθ = 0.01°): its deviation is drawn hundreds of times larger than it is, so you can "
     "see it. The tool of a real arm misses the nominal point by a fraction of a millimetre."),
    ("2 · accuracy and repeatability",
     "**Accuracy** counts every uncertain parameter: where the tool goes on the first visit. **Repeatability** "
     "keeps only the joint variables (encoder resolution Δθ): how well it comes back to the same place. "
     "The scene now shows repeatability: the ellipsoid and box shrink (read the factor in the legend)."),
    ("3 · the ellipsoid and the eq. (11) bound",
     "The **blue box** is the first-order worst case per axis (eq. 10); its e_g (eq. 11) is the worst any arm "
     "can do. The **red ellipsoid** holds 95 % of arms. The black dots are 2000 simulated arms (Monte Carlo on "
     "the exact kinematics): they fill the ellipsoid, and almost none reaches the box's corners."),
    ("4 · along a path",
     "The error changes with the pose. The arm now plays a path between two poses; the Path tab plots the "
     "errors along it, and red outlines show the ellipsoid at points of the path."),
    ("5 · which tolerance matters",
     "The DOE tab runs a 2⁴ design on the current tolerances (low = half, high = the value set) and ranks the "
     "effects: at this pose the link lengths (Δa) and offsets (Δd) dominate. Try other poses and tolerances."),
)


class TourPanel(Panel):
    title = "Tour"

    def __init__(self, session) -> None:
        super().__init__(session)
        g, s = self.gui, session
        g.add_markdown("A guided tour in five steps. Each step sets the scene; change anything at any time.")
        self.buttons = g.add_button_group("step", [str(i + 1) for i in range(len(STEPS))])
        self.buttons.on_click(s.guarded(lambda e: self.go(int(e.target.value) - 1)))
        self.md = g.add_markdown("Press **1** to start.")
        self.step = None

    def go(self, i: int) -> None:
        """Show step ``i`` (0-based): set the state for its point and explain it."""
        if not (0 <= i < len(STEPS)):
            raise ValueError(f"tour step: expected 1 to {len(STEPS)}, got {i + 1}")
        s, st = self.session, self.state
        P = s.panels
        title, text = STEPS[i]
        self.step = i
        tol = P["tolerances"]
        if i in (0, 2, 3, 4):
            tol.set_mode("accuracy")
        layers = {"nominal": True, "ghost": True, "ellipsoid": i >= 1, "box": i >= 2, "cloud": i == 2,
                  "path": i == 3, "calibrated": False, "frames": False}
        st.layers.update(layers)
        P["layers"].sync()
        if i == 1:
            tol.set_mode("repeatability")
        st.mc_samples = 2000 if i == 2 else 0
        s.set_widget(tol.mc_input, st.mc_samples)
        robot = st.robot
        if i == 3 and len(robot.named_poses) >= 2:
            names = list(robot.named_poses)
            a, b = robot.named_poses[names[0]], robot.named_poses[names[-1]]
            P["path"].add_waypoints([a, b])
            s.set_joints(a)
        if i == 4:
            P["doe"].study.value = P["doe"].study.options[0]
        self.md.content = f"**{title}**\n\n{text}"
        s.request("view", "path")
        if i == 4:
            P["doe"]._on_run(None)

