"""The Path tab: waypoints, a quintic joint path through them, playback, and the errors along it.

Playback time is the unit everywhere on this tab: the path takes one segment per
``1 / speed`` seconds, the scrub slider and the plots' time axis are in those seconds.
"""

from __future__ import annotations

import dataclasses
import threading
import time

import numpy as np

from kin.trajectory import joint_path, path_errors

from .. import figures, limits
from . import Panel

PLOT_POINTS = 400
PLOT_INTERVAL = 1.0
"""Seconds between two plot updates of one session (a plot is a large message for every tab's
event loop to send; the last state is always plotted)."""


@dataclasses.dataclass(frozen=True)
class PathJob:
    """What the worker needs to (re)compute the path: waypoints (SI) and samples per segment."""

    waypoints: np.ndarray
    samples: int


class PathPanel(Panel):
    title = "Path"

    def __init__(self, session) -> None:
        super().__init__(session)
        g, s = self.gui, session
        self.waypoints: list[np.ndarray] = []
        self.samples = 30
        self.speed = 0.5
        self.position = 0.0  # playback seconds
        self.path = None
        self.errors = None  # kin.trajectory.PathErrors of self.path
        self._plotted = None  # (errors, exaggeration, speed) last sent to the plots
        self._framed = None  # the waypoints the camera was last framed for
        self._plotted_at = -1e9
        self._replot: threading.Timer | None = None
        self.md = g.add_markdown("No waypoints yet: set a pose in the Arm tab, then add it.")
        add = g.add_button("add current pose as waypoint")
        s.on_click(add, self._on_add)
        clear = g.add_button("clear waypoints")
        s.on_click(clear, self._on_clear)
        self.samples_input = g.add_number(limits.PATH_SAMPLES.label, self.samples, min=limits.PATH_SAMPLES.lo,
                                          max=limits.PATH_SAMPLES.hi, step=1)
        s.bind(self.samples_input, limits.PATH_SAMPLES.check, self._on_samples)
        self.play_button = g.add_button("play / pause")
        s.on_click(self.play_button, self._on_play)
        self.scrub = g.add_slider("position on path [s]", min=0.0, max=1.0, step=0.01, initial_value=0.0)
        s.bind(self.scrub, lambda v: limits.NumberField("position on path [s]", 0.0, self.duration).check(v),
               self._on_scrub)
        self.speed_input = g.add_number(limits.PATH_SPEED.label, self.speed, min=limits.PATH_SPEED.lo,
                                        max=limits.PATH_SPEED.hi, step=0.05)
        s.bind(self.speed_input, limits.PATH_SPEED.check, self._on_speed)
        self.ellipsoids_box = g.add_checkbox("ellipsoids along the path", initial_value=True)
        s.bind(self.ellipsoids_box, lambda v: bool(v), lambda v: s.request("view"))
        # plots are made on first use: the first plotly element makes viser send plotly.js (~1.7 MB
        # compressed), which would slow every page load
        self.plot_errors = self.plot_projection = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def duration(self) -> float:
        """Playback seconds from the first to the last waypoint."""
        return max(len(self.waypoints) - 1, 0) / self.speed

    # -- worker side -------------------------------------------------------------------------------
    def snapshot(self) -> PathJob | None:
        if len(self.waypoints) < 2:
            return None
        return PathJob(np.array(self.waypoints), self.samples)

    def compute(self, st, job: PathJob | None):
        """(path, errors) for ``job`` at the state's tolerances (runs on the compute pool)."""
        if job is None:
            return None
        path = joint_path(job.waypoints, samples_per_segment=job.samples, profile="quintic")
        return path, path_errors(st.robot, path, st.tolerances, st.confidence, st.distribution, st.k_sigma)

    def set_result(self, result) -> None:
        self.path, self.errors = (None, None) if result is None else result

    def draw(self, view, st) -> None:
        s = self.session
        s.scene.draw_path(self.errors, view.exaggeration, bool(st.layers.get("path")), bool(self.ellipsoids_box.value))
        key = (id(self.errors), view.exaggeration, self.speed)
        if self.errors is None or key == self._plotted:
            return
        now = time.monotonic()
        if now - self._plotted_at < PLOT_INTERVAL:  # a plot is a large message: at most one a second
            if self._replot is None or not self._replot.is_alive():
                self._replot = threading.Timer(PLOT_INTERVAL - (now - self._plotted_at), s.request, ("view",))
                self._replot.daemon = True
                self._replot.start()
            return
        self._plotted_at = now
        framed = (len(self.waypoints), tuple(np.round(self.waypoints[-1], 9)))
        if framed != self._framed:  # a new path: show all of it
            self._framed = framed
            for c in s.clients():
                s.frame_camera(c)
        self._plotted = key
        # at most PLOT_POINTS samples in a plot: enough for the eye, and a plot is JSON sent to the browser
        idx = np.unique(np.linspace(0, len(self.errors) - 1, min(len(self.errors), PLOT_POINTS)).round().astype(int))
        pe = self.errors.take(idx)
        fig1 = figures.path_errors_figure(pe, self.path.t[idx] / self.speed)
        fig2 = figures.path_projection_figure(pe, view.exaggeration)
        if self.plot_errors is None:
            with self.tab:
                self.plot_errors = self.gui.add_plotly(fig1, aspect=figures.VISER_ASPECT["path_errors"],
                                                       config=figures.PLOTLY_CONFIG)
                self.plot_projection = self.gui.add_plotly(fig2, aspect=figures.VISER_ASPECT["path_projection"],
                                                           config=figures.PLOTLY_CONFIG)
        else:
            self.plot_errors.figure, self.plot_projection.figure = fig1, fig2

    # -- callbacks ---------------------------------------------------------------------------------
    def _describe(self) -> None:
        m = len(self.waypoints)
        if m < 2:
            self.md.content = (f"{m} waypoint: add at least one more." if m else
                               "No waypoints yet: set a pose in the Arm tab, then add it.")
        else:
            n = (m - 1) * self.samples + 1
            self.md.content = (f"{m} waypoints, {n} samples (quintic rest-to-rest segments), "
                               f"{self.duration:g} s at {self.speed:g} segments/s.")
        self.scrub.max = max(self.duration, 0.01)

    def _check_size(self, m: int, samples: int) -> None:
        if m > limits.MAX_WAYPOINTS:
            raise limits.FieldError(f"waypoints: at most {limits.MAX_WAYPOINTS} per path")
        limits.check_budget(f"a path of {(m - 1) * samples + 1} samples",
                            limits.path_bytes((max(m, 2) - 1) * samples + 1, self.state.robot.n))

    def _on_add(self, event) -> None:
        self._check_size(len(self.waypoints) + 1, self.samples)
        self.waypoints.append(self.state.q.copy())
        self._describe()
        self.session.request("path", "view")

    def _on_clear(self, event) -> None:
        self._stop.set()
        self.waypoints = []
        self.position = 0.0
        self._describe()
        self.session.request("path", "view")

    def _on_samples(self, k: int) -> None:
        self._check_size(len(self.waypoints), k)
        self.samples = k
        self._describe()
        self.session.request("path", "view")

    def _on_speed(self, v: float) -> None:
        frac = self.position / self.duration if self.duration else 0.0
        self.speed = v
        self.position = frac * self.duration
        self._describe()
        self.session.set_widget(self.scrub, min(self.position, self.scrub.max))
        self.session.request("view")

    def _on_scrub(self, t: float) -> None:
        self.position = t
        self._move_to(t)

    def _move_to(self, t: float) -> None:
        if self.path is None:
            return
        seg = np.clip(t * self.speed, 0.0, len(self.waypoints) - 1)
        i = int(round(seg / (len(self.waypoints) - 1) * (len(self.path) - 1)))
        self.session.panels["arm"].show_joints(self.path.q[i])
        self.session.request("view")

    def _on_play(self, event) -> None:
        if self._thread is not None and self._thread.is_alive():
            self._stop.set()
            return
        if self.path is None:
            raise limits.FieldError("play: add at least two waypoints first")
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._play, args=(self._stop,), daemon=True,
                                        name=f"armtol-play-{self.session.label}")
        self._thread.start()

    def _play(self, stop: threading.Event) -> None:
        dt = 1 / 20
        while not stop.wait(dt):
            with self.session.lock:
                if self.session.closed or self.path is None or self.duration <= 0:
                    return
                self.position = (self.position + dt) % (self.duration + 1e-9)
                self.session.set_widget(self.scrub, round(min(self.position, self.scrub.max), 2))
                self._move_to(self.position)

    # -- hooks -------------------------------------------------------------------------------------
    def add_waypoints(self, qs) -> None:
        """Replace the waypoints (the tour uses it)."""
        self._stop.set()
        self.waypoints = [np.array(q, dtype=float) for q in qs]
        self._check_size(len(self.waypoints), self.samples)
        self.position = 0.0
        self._describe()
        self.session.request("path", "view")

    def on_robot(self, robot) -> None:
        self._stop.set()
        self.waypoints = []
        self.path = self.errors = None
        self._describe()

    def close(self) -> None:
        self._stop.set()
        if self._replot is not None:
            self._replot.cancel()

    def busy(self) -> bool:
        return self._replot is not None and self._replot.is_alive()
