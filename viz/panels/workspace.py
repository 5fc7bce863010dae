"""The Workspace tab: accuracy over the whole workspace, which tolerance matters here (Sobol
indices), and the ISO 9283 test cube.

- **Map**: ``N`` joint vectors sampled within the limits (scrambled Sobol), the first-order e_g
  (eq. 11) at each, drawn as the cloud of tool points coloured by e_g with a colour bar in mm; a
  section plane shows only the points near a height; clicking a point moves the arm to its pose.
- **Sensitivity**: Sobol first-order and total indices of the tool error's norm at the current pose
  and tolerances (exact kinematics, :func:`kin.sensitivity.sobol`).
- **ISO 9283**: the standard's test cube in front of the robot, P1–P5 reached by IK, and the pose
  accuracy / repeatability at each from simulated visits.
"""

from __future__ import annotations

import numpy as np

import kin

from .. import figures, limits
from . import Panel

SECTION_HALF = 0.025
"""Half-thickness [m] of the section slab shown around the chosen height."""


def colour_bar_html(lo_mm: float, hi_mm: float, median_mm: float) -> str:
    """A horizontal viridis colour bar with its ends and median in mm."""
    import matplotlib

    cmap = matplotlib.colormaps["viridis"]
    at = 100.0 * float(np.clip((median_mm - lo_mm) / max(hi_mm - lo_mm, 1e-300), 0.15, 0.85))  # where the median is
    stops = ", ".join(f"rgb({int(r * 255)},{int(g * 255)},{int(b * 255)}) {int(t * 100)}%"
                      for t in np.linspace(0, 1, 9) for r, g, b, _ in [cmap(t)])
    return (f"<div style='font-size:0.8em'>e_g (eq. 11) of the tool point [mm]"
            f"<div style='height:12px;border-radius:3px;background:linear-gradient(to right, {stops})'></div>"
            f"<div style='position:relative;height:1.3em'><span style='position:absolute;left:0'>{lo_mm:.3f}</span>"
            f"<span style='position:absolute;left:{at:.1f}%;transform:translateX(-50%)'>▲ median {median_mm:.3f}</span>"
            f"<span style='position:absolute;right:0'>{hi_mm:.3f}</span></div></div>")


def colours(values: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """``(N, 3)`` uint8 viridis colours of ``values`` on ``[lo, hi]``."""
    import matplotlib

    t = np.clip((values - lo) / max(hi - lo, 1e-300), 0.0, 1.0)
    return (matplotlib.colormaps["viridis"](t)[:, :3] * 255).astype(np.uint8)


class WorkspacePanel(Panel):
    title = "Workspace"

    def __init__(self, session) -> None:
        super().__init__(session)
        g, s = self.gui, session
        g.add_markdown("Where is this arm accurate? The first-order worst case (eq. 11) at poses sampled over "
                       "the joint ranges, at the current tolerances and mode. Click a point to move the arm there.")
        self.n_input = g.add_number(limits.WORKSPACE_SAMPLES.label, 2000, min=limits.WORKSPACE_SAMPLES.lo,
                                    max=limits.WORKSPACE_SAMPLES.hi, step=1)
        s.bind(self.n_input, limits.WORKSPACE_SAMPLES.check, lambda v: None)
        s.on_click(g.add_button("map the workspace"), self._on_map)
        self.section_box = g.add_checkbox("show a section only (±25 mm)", initial_value=False)
        s.bind(self.section_box, limits.check_bool("show a section only"), lambda v: self._redraw())
        self.section = g.add_slider("section at z [mm]", min=-1000.0, max=1000.0, step=1.0, initial_value=0.0,
                                    disabled=True)
        s.bind(self.section, lambda v: limits.NumberField("section at z [mm]", self.section.min,
                                                          self.section.max).check(v), lambda v: self._redraw())
        self.bar = g.add_html("")
        self.md = g.add_markdown("No map yet.")
        with g.add_folder("which tolerance matters here (Sobol)", expand_by_default=False):
            s.on_click(g.add_button("Sobol indices at this pose"), self._on_sobol)
            self.sobol_md = g.add_markdown("Variance-based indices of the tool error (its norm) for every uncertain "
                                           "parameter, on the exact kinematics: S1 = alone, ST = with interactions.")
        self.sobol_plot = None
        with g.add_folder("ISO 9283 test cube", expand_by_default=False):
            s.on_click(g.add_button("place the test cube"), self._on_cube)
            self.cube_md = g.add_markdown("The standard's cube in front of the robot, its poses P1–P5 on the diagonal "
                                          "plane reached by IK, and AP / RP at each from 30 simulated visits.")
        self.map = None
        self.cube = None

    # -- map ---------------------------------------------------------------------------------------
    def _on_map(self, event) -> None:
        from kin import workspace

        st = self.state
        n = limits.WORKSPACE_SAMPLES.check(self.n_input.value)
        robot, tol, mode = st.robot, kin.Tolerances.from_array(st.bounds), st.mode
        conf, dist, k = st.confidence, st.distribution, st.k_sigma

        def run():
            q = workspace.sample(robot, n, seed=0)
            return workspace.accuracy_map(robot, q, tol, mode=mode, confidence=conf, distribution=dist, k_sigma=k)

        def done(wm):
            self.map = wm
            z = wm.position[:, 2] * 1e3
            self.section.min, self.section.max = float(np.floor(z.min())), float(np.ceil(z.max()))
            self.session.set_widget(self.section, float(np.round(np.median(z))))
            self.section.disabled = False
            eg = wm.e_g * 1e3
            self.bar.content = colour_bar_html(eg.min(), eg.max(), float(np.median(eg)))
            worst = int(np.argmax(wm.e_g))
            self.md.content = (
                f"**{len(wm)} poses** ({mode}): e_g median {np.median(eg):.3f} mm, 99th percentile "
                f"{np.percentile(eg, 99):.3f} mm, max {eg.max():.3f} mm at the tool point ("
                + ", ".join(f"{v:.0f}" for v in wm.position[worst] * 1e3) + ") mm.")
            self.state.layers["workspace"] = True
            self.session.panels["layers"].sync()
            self._redraw()

        self.md.content = f"mapping {n} poses…"
        self.session.run_job("Workspace map", run, done, client=getattr(event, "client", None))

    def _shown(self) -> np.ndarray:
        wm = self.map
        if not self.section_box.value:
            return np.arange(len(wm))
        z = wm.position[:, 2]
        return np.flatnonzero(np.abs(z - self.section.value * 1e-3) <= SECTION_HALF)

    def _redraw(self) -> None:
        if self.map is None:
            return
        idx = self._shown()
        eg = self.map.e_g
        self.session.scene.draw_workspace(self.map.position[idx], colours(eg[idx], eg.min(), eg.max()),
                                          self._on_point_click, bool(self.state.layers.get("workspace")))

    def _on_point_click(self, event) -> None:
        """Move the arm to the pose of the point nearest the click ray."""
        with self.session.lock:
            if self.map is None:
                return
            idx = self._shown()
            P = self.map.position[idx]
            o, d = np.asarray(event.ray_origin), np.asarray(event.ray_direction)
            d = d / np.linalg.norm(d)
            v = P - o
            dist = np.linalg.norm(v - (v @ d)[:, None] * d, axis=1)
            i = idx[int(np.argmin(dist))]
            self.session.set_joints(self.map.q[i])
            self.session.notify(getattr(event, "client", None), "Workspace",
                                f"moved to pose {i}: e_g {self.map.e_g[i] * 1e3:.3f} mm", auto_close_seconds=3)

    # -- Sobol -------------------------------------------------------------------------------------
    def _on_sobol(self, event) -> None:
        from kin import sensitivity

        st = self.state
        robot, q, tol = st.robot, st.q.copy(), st.tolerances
        dist, k = st.distribution, st.k_sigma

        def run():
            return sensitivity.sobol(robot, q, tol, output="norm", n=512, seed=0, distribution=dist, k_sigma=k)

        def done(res):
            order = np.argsort(res.ST)[::-1][:5]
            self.sobol_md.content = ("Top five by total index ST (S1 alone): " + ", ".join(
                f"{res.names[i]} {res.ST[i]:.2f} ({res.S1[i]:.2f})" for i in order) + ".")
            fig = figures.sensitivity_figure(res)
            if self.sobol_plot is None:
                with self.tab:
                    self.sobol_plot = self.gui.add_plotly(fig, aspect=1.1, config=figures.PLOTLY_CONFIG)
            else:
                self.sobol_plot.figure = fig

        self.sobol_md.content = "computing Sobol indices…"
        self.session.run_job("Sobol indices", run, done, client=getattr(event, "client", None))

    # -- ISO 9283 ----------------------------------------------------------------------------------
    def _on_cube(self, event) -> None:
        from kin import iso9283

        st = self.state
        robot, tol = st.robot, kin.Tolerances.from_array(st.bounds)

        def run():
            c = iso9283.cube(robot)
            return c, iso9283.cube_characteristics(robot, c, tol, n_cycles=30)

        def done(result):
            c, chars = result
            self.cube = c
            self.state.layers["cube"] = True
            self.session.panels["layers"].sync()
            self.session.scene.draw_cube(c.corners, c.edges, c.poses, True)
            self.cube_md.content = (f"Cube edge {c.size * 1e3:.0f} mm centred at ("
                                    + ", ".join(f"{v:.0f}" for v in c.centre * 1e3) + f") mm, plane {c.plane}.\n\n"
                                    + _characteristics_table(chars))

        self.cube_md.content = "placing the cube…"
        self.session.run_job("ISO 9283 cube", run, done, client=getattr(event, "client", None))

    def after_view(self, view) -> None:
        sc = self.session.scene
        if self.map is not None:
            sc.show_workspace(bool(self.state.layers.get("workspace")))
        if self.cube is not None:
            sc.show_cube(bool(self.state.layers.get("cube")))

    def on_robot(self, robot) -> None:
        self.map = self.cube = None
        self.md.content = "No map yet."
        self.bar.content = ""
        self.session.scene.draw_workspace(None, None, None, False)
        self.session.scene.draw_cube(None, None, None, False)


def _characteristics_table(pc) -> str:
    """Pose accuracy AP_P and repeatability RP_l at P1–P5 as a markdown table (mm)."""
    ap, rp = np.ravel(pc.ap_p) * 1e3, np.ravel(pc.rp) * 1e3
    rows = ["| pose | AP_P [mm] | RP_l [mm] |", "|---|---:|---:|"]
    rows += [f"| P{k + 1} | {ap[k]:.4f} | {rp[k]:.4f} |" for k in range(ap.size)]
    return f"{pc.n_cycles} simulated visits of one arm built within the tolerances:\n\n" + "\n".join(rows)
