"""One viewer session: a thin coordinator between its panels, its state, its worker and its scene.

A session draws on a ``gui`` and a ``scene`` API: a browser tab's own (``client.gui``,
``client.scene``) for per-tab sessions, or the server's (shared by every tab) in teacher mode.

How a change flows:

1. viser calls a panel's callback on its shared thread pool. The callback (wrapped by
   :meth:`Session.bind` / :meth:`Session.on_click`) validates the value against :mod:`viz.limits`,
   stores it in the session's state under a short lock and calls :meth:`Session.request`. A refused
   value leaves the state as it was, puts the widget back to the value in force and shows one
   notification naming the field and the allowed range.
2. The session's :class:`~viz.worker.SessionWorker` wakes, snapshots the latest state (updates that
   arrived meanwhile are merged: latest value wins) and computes on the server's shared, bounded
   :class:`~viz.worker.ComputePool` — :func:`viz.model.compute` and, when asked, the path errors.
3. It draws the result (:class:`viz.scene.SceneDrawer`) and tells each panel (``after_view``).

Longer jobs (a DOE study, a calibration) run through :meth:`Session.run_job`: one at a time per
session, on the same pool. So a tab that floods the server only queues work behind itself.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import traceback
from collections.abc import Callable

import numpy as np

import kin

from . import limits
from .limits import FieldError
from .model import ViewState, compute, readout_markdown
from .scene import SceneDrawer, _put
from .worker import ComputePool, SessionWorker

log = logging.getLogger("armtol.viz")


class Session:
    """A viewer session on a (gui, scene) pair; see the module docstring.

    Args:
        gui, scene: viser's GUI and scene APIs to draw on.
        robot: the robot to start with.
        notify: ``notify(client_or_None, title, body, color=..., **kw)`` shows a notification
            (``None``: the session's own tab, or every tab in teacher mode).
        pool: the server's compute pool (a private one of 1 thread when not given).
        clients: returns the browser clients this session is shown to (for the camera).
        shared: teacher mode (one state for every tab).
    """

    def __init__(self, gui, scene, robot: kin.DHRobot, notify: Callable, seed: int = 0, label: str = "session",
                 pool: ComputePool | None = None, clients: Callable[[], list] | None = None,
                 shared: bool = False) -> None:
        from .panels import build_panels

        self.gui = gui
        self.scene_api = scene
        self._notify = notify
        self.label = label
        self.shared = shared
        self.pool = pool or ComputePool(1)
        self._own_pool = pool is None
        self.clients = clients or (lambda: [])
        self.lock = threading.RLock()
        self.state = ViewState.default(robot, draw_seed=seed)
        self.view = None
        self.calib: dict | None = None
        self.last_update_s = float("nan")
        self.closed = False
        self._quiet = 0  # > 0 while the session itself sets GUI values (their callbacks are skipped)
        self._in_force: dict[str, object] = {}  # widget uuid -> value in force (to put a refused value back)
        self._fields: dict[str, str] = {}  # widget uuid -> "label: allowed range" (for type refusals)
        self.errors = 0  # unexpected handler exceptions caught (shown to the user as notifications)
        self.refused = 0  # values, files and requests refused with a ValueError (shown too)
        self._job: threading.Thread | None = None
        self.scene = SceneDrawer(scene, robot, self.state.q)
        with gui.add_folder("Readout", expand_by_default=True):
            self.readout = gui.add_markdown("computing…")
        self.panels = build_panels(self)
        self.worker = SessionWorker(self._process, self._worker_error, name=f"armtol-{label}")
        self.request("view", "path")

    # -- plumbing ----------------------------------------------------------------------------------
    def notify(self, client, title: str, body: str, color: str | None = None, **kw) -> None:
        try:
            self._notify(client, title, body, color=color, **kw)
        except Exception:  # noqa: BLE001 - a notification must never take a session down
            log.exception("notification failed")

    @contextlib.contextmanager
    def quiet(self):
        """Context in which GUI values set by the session do not fire its callbacks."""
        with self.lock:
            self._quiet += 1
            try:
                yield
            finally:
                self._quiet -= 1

    def set_widget(self, handle, value) -> None:
        """Show ``value`` in a widget without running its callback, and record it as in force."""
        with self.quiet():
            handle.value = value
        self._in_force[handle._impl.uuid] = handle.value

    def _handle_error(self, client, exc: BaseException) -> None:
        if isinstance(exc, ValueError):  # a refused value or file: say why, nothing else happened
            self.refused += 1
            self.notify(client, "Not applied", str(exc), color="red", auto_close_seconds=8)
        else:
            self.errors += 1
            log.error("handler failed in %s:\n%s", self.label, "".join(traceback.format_exception(exc)))
            self.notify(client, "Something went wrong", f"{type(exc).__name__}: {exc}. The viewer "
                        "keeps running; the last valid state is shown.", color="red")

    def guarded(self, fn: Callable) -> Callable:
        """Wrap a callback: lock, run, and turn any exception into a notification."""

        def wrapper(event=None):
            client = getattr(event, "client", None)
            try:
                with self.lock:
                    if self.closed or self._quiet:
                        return
                    fn(event)
            except Exception as exc:  # noqa: BLE001
                self._handle_error(client, exc)

        return wrapper

    def bind(self, handle, check: Callable, apply: Callable, allowed: str = "") -> None:
        """Run ``apply(check(value))`` when ``handle`` changes; on a refusal put the widget back.

        ``check`` returns the clean value or raises :class:`~viz.limits.FieldError` (a
        :class:`~viz.limits.NumberField`'s ``check``, say); ``apply`` stores it and requests work
        (it must not compute). Any exception leaves the widget showing the value in force.
        """
        uuid = handle._impl.uuid
        self._in_force[uuid] = handle.value
        self._fields[uuid] = allowed or getattr(getattr(check, "__self__", None), "allowed", "")

        def on_update(event):
            client = getattr(event, "client", None)
            with self.lock:
                if self.closed or self._quiet:
                    return
                try:
                    apply(check(event.target.value))
                    self._in_force[uuid] = event.target.value
                except Exception as exc:  # noqa: BLE001 - refused or failed: put the value in force back
                    with self.quiet():
                        event.target.value = self._in_force[uuid]
                    self._handle_error(client, exc)

        handle.on_update(on_update)

    def on_click(self, button, fn: Callable) -> None:
        button.on_click(self.guarded(fn))

    def refuse_type(self, client, handle, reason: str, value=None) -> None:
        """Called by :mod:`viz.guard` for a value of the wrong type (already put back)."""
        self.refused += 1
        label = getattr(handle, "label", None) or "value"
        allowed = self._fields.get(handle._impl.uuid, "")
        said = f"expected {allowed}" if allowed else reason
        self.notify(client, "Not applied", f"{label}: {said}, got {limits._short(value)}", color="red",
                    auto_close_seconds=8)

    def request(self, *kinds: str) -> None:
        """Ask the worker for ``"view"``, ``"path"`` and/or ``"robot"`` work (returns at once)."""
        if not self.closed:
            self.worker.request(*kinds)

    def wait_idle(self, timeout: float = 60.0) -> bool:
        """Wait until every change made so far is computed and drawn (tests, benchmarks)."""
        import time

        end = time.monotonic() + timeout
        while True:
            with self.lock:
                job = self._job
            if job is not None:
                job.join(max(0.0, end - time.monotonic()))
            if not self.worker.wait_idle(max(0.0, end - time.monotonic())):
                return False
            if not any(p.busy() for p in self.panels.values()) and (self._job is None or not self._job.is_alive()):
                return self.worker.wait_idle(max(0.0, end - time.monotonic()))
            if time.monotonic() > end:
                return False
            time.sleep(0.02)  # a deferred plot is due within a second

    def close(self) -> None:
        with self.lock:
            self.closed = True
        for p in self.panels.values():
            p.close()
        self.worker.close()
        if self._own_pool:
            self.pool.shutdown()

    # -- jobs --------------------------------------------------------------------------------------
    def run_job(self, what: str, fn: Callable, done: Callable, client=None) -> None:
        """Run ``fn()`` on the compute pool in the background, then ``done(result)`` under the lock.

        One job per session at a time; a notification shows that it runs and how it ended.
        """
        if self._job is not None and self._job.is_alive():
            raise FieldError(f"{what}: another study is still running in this session")
        note = None
        with contextlib.suppress(Exception):
            if client is not None:
                note = client.add_notification(what, "running…", loading=True, with_close_button=False)

        def target():
            try:
                result = self.pool.run(fn)
                with self.lock:
                    if self.closed:
                        return
                    done(result)
                self.request("view")
                if note is not None:
                    note.title, note.body, note.loading, note.with_close_button = f"{what}: done", "", False, True
                    note.color = "green"
            except Exception as exc:  # noqa: BLE001
                log.info("%s failed in %s: %s", what, self.label, exc)
                if note is not None:
                    note.title, note.body, note.loading, note.with_close_button = f"{what} failed", str(exc), False, True
                    note.color = "red"
                else:
                    self._handle_error(client, exc)

        self._job = threading.Thread(target=target, daemon=True, name=f"armtol-job-{self.label}")
        self._job.start()

    # -- the worker --------------------------------------------------------------------------------
    def _worker_error(self, exc: BaseException) -> None:
        self._handle_error(None, exc)

    def _process(self, kinds: set[str]) -> None:
        with self.lock:
            if self.closed:
                return
            st = self.state.copy()
            calib = self.calib
            path_panel = self.panels["path"]
            path_job = path_panel.snapshot() if ("path" in kinds or "robot" in kinds) else None
        import time

        t0 = time.perf_counter()
        view = self.pool.run(compute, st, calib)
        path_result = self.pool.run(path_panel.compute, st, path_job) if path_job is not None else None
        with self.lock:
            if self.closed:
                return
            if "robot" in kinds or self.scene.robot is not st.robot:
                self.scene.set_robot(st.robot, st.q)
                for c in self.clients():
                    self.frame_camera(c)
            self.view = view
            self.scene.draw(view, st.layers)
            if path_job is not None:
                path_panel.set_result(path_result)
            path_panel.draw(view, st)
            _put(self.readout, content=readout_markdown(view) + "".join(p.readout_extra(view) for p in self.panels.values()))
            for p in self.panels.values():
                p.after_view(view)
        self.last_update_s = time.perf_counter() - t0

    def frame_camera(self, client) -> None:
        """Point ``client``'s camera at the whole arm."""
        path = self.panels["path"].errors
        pos, target = self.scene.camera_pose(self.state.q, None if path is None else path.position)
        client.camera.position = tuple(pos)
        client.camera.look_at = tuple(target)

    # -- state changes used by several panels ------------------------------------------------------
    def set_robot(self, robot: kin.DHRobot) -> None:
        """Switch robot: state, every panel's controls, then (on the worker) the scene and camera."""
        self.calib = None
        self.state.set_robot(robot)
        for p in self.panels.values():
            p.on_robot(robot)
        self.request("robot", "view", "path")

    def set_joints(self, q: np.ndarray) -> None:
        """Move the arm to ``q`` (SI), clipped to the sliders, and show it in the sliders."""
        self.panels["arm"].show_joints(q)
        self.request("view")

