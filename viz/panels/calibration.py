"""The Calibration tab: measure the perturbed arm with a simulated tracker, identify its DH
deviations, and show it driven with compensated commands (the green arm and ellipsoid).

The green ellipsoid is what is left after calibration: the identification uncertainty of the
calibrated model plus the repeatability (joint-variable) errors that no calibration removes.
"""

from __future__ import annotations

import numpy as np

import kin

from .. import limits
from . import Panel


class CalibrationPanel(Panel):
    title = "Calibration"

    def __init__(self, session) -> None:
        super().__init__(session)
        g, s = self.gui, session
        g.add_markdown("Treats the orange perturbed arm as the real robot: measures its tool at random poses "
                       "(a simulated laser tracker with noise), identifies its DH deviations, and drives it with "
                       "compensated joint commands: the **green** arm. The green ellipsoid is what remains: "
                       "identification uncertainty plus the repeatability errors no calibration removes.")
        self.poses = g.add_number(limits.CAL_POSES.label, 50, min=limits.CAL_POSES.lo, max=limits.CAL_POSES.hi, step=1)
        s.bind(self.poses, limits.CAL_POSES.check, lambda v: None)
        self.noise = g.add_number(limits.CAL_NOISE.label, 0.01, min=limits.CAL_NOISE.lo, max=limits.CAL_NOISE.hi,
                                  step=0.001)
        s.bind(self.noise, limits.CAL_NOISE.check, lambda v: None)
        self.full = g.add_checkbox("full poses (position + orientation)", initial_value=False)
        run = g.add_button("measure and calibrate")
        s.on_click(run, self._on_run)
        clear = g.add_button("clear calibration")
        s.on_click(clear, self._on_clear)
        self.md = g.add_markdown("Not calibrated.")

    def _on_run(self, event) -> None:
        from kin import calibration as C

        st = self.state
        robot = st.robot
        m = limits.CAL_POSES.check(self.poses.value)
        noise = limits.CAL_NOISE.check(self.noise.value) * 1e-3
        full = bool(self.full.value)
        true_delta = st.delta.copy()
        seed = st.draw_seed

        def run():
            rng = np.random.default_rng(seed)
            q = C.random_poses(robot, m + 30, rng)
            data = C.simulate_measurements(robot, q[:m], kin.Tolerances(), noise, noise, full, rng,
                                           true_delta=true_delta)
            res = kin.calibrate(robot, data.q, data.measured, position_noise=noise, orientation_noise=noise)
            hold = q[m:]
            P = kin.fkine(robot, hold, true_delta)[:, :3, 3]
            before = np.linalg.norm(P - kin.fkine(robot, hold)[:, :3, 3], axis=1) * 1e3
            after = np.linalg.norm(P - kin.fkine(robot, hold, res.delta)[:, :3, 3], axis=1) * 1e3
            return res, before, after

        def done(result):
            res, before, after = result
            self.session.calib = {"result": res, "true_delta": true_delta, "full_pose": full, "robot": robot}
            self.state.layers["calibrated"] = True
            self.state.layers["box"] = False  # compare the two ellipsoids; the box can be switched back on
            self.session.panels["layers"].sync()
            report = res.identifiability.report()
            self.md.content = (
                f"**{int(res.identifiable.sum())} of {res.identifiable.size} parameters identified** from {m} "
                f"{'poses' if full else 'positions'}; model error on 30 held-out poses: rms "
                f"{np.sqrt(np.mean(before**2)):.4f} mm before, {np.sqrt(np.mean(after**2)):.4f} mm after "
                f"(noise {noise * 1e3 * np.sqrt(3):.4f} mm rms).\n\n"
                "<div style='white-space: pre-wrap; font-family: monospace; font-size: 0.8em; "
                "overflow-wrap: anywhere'>" + _escape(report) + "</div>")

        self.md.content = "measuring and identifying…"
        self.session.run_job("Calibration", run, done, client=getattr(event, "client", None))

    def _on_clear(self, event) -> None:
        self.clear()
        self.session.request("view")

    def clear(self) -> None:
        self.session.calib = None
        self.md.content = "Not calibrated."

    def on_robot(self, robot) -> None:
        self.clear()

    def readout_extra(self, view) -> str:
        c = view.calibrated
        if c is None:
            return ""
        if c.error is None:
            return "\n\n**Calibrated**: this pose cannot be reached by the identified robot."
        stale = " (the perturbed arm changed since: re-run)" if c.stale else ""
        return (f"\n\n**Calibrated**: compensated arm {np.linalg.norm(c.error) * 1e3:.4f} mm off (uncalibrated "
                f"{np.linalg.norm(view.ghost_error) * 1e3:.4f} mm); calibrated ellipsoid "
                + " / ".join(f"{v * 1e3:.4f}" for v in c.radii) + f" mm{stale}")


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
