"""The armtol viewer server: a viser server with one :class:`~viz.session.Session` per browser tab
(or one shared session in teacher mode), behind the token/Origin guard of :mod:`viz.security`."""

from __future__ import annotations

import contextlib
import io
import ipaddress
import logging
import threading
import time

import viser

import kin

from .guard import install_update_guard
from .security import guarded_websockets, new_token
from .session import Session
from .worker import ComputePool

log = logging.getLogger("armtol.viz")


def _is_loopback(host: str) -> bool:
    if host in ("localhost", ""):
        return host == "localhost"
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class ArmtolServer:
    """A running viewer.

    Sessions do their heavy work on one :class:`~viz.worker.ComputePool` of ``compute_threads``
    threads, shared fairly between them (see :mod:`viz.session`).

    Args:
        robot: the robot every new session starts with.
        host, port: where to bind (viser moves to the next free port if ``port`` is busy: read
            :attr:`port`). ``port=0`` picks a free one.
        shared: teacher mode, one state seen and driven by every tab.
        token: ``True`` for a fresh random access token, a string for that token, ``None`` for none.
    """

    def __init__(self, robot: kin.DHRobot, host: str = "127.0.0.1", port: int = 8080, shared: bool = False,
                 token: bool | str | None = True, compute_threads: int = 2) -> None:
        self.robot = robot
        self.host = host
        self.shared = shared
        self.token = new_token() if token is True else (token or None)
        # viser prints a banner with a token-less URL (which would answer 403): keep it off stdout
        with guarded_websockets(self.token), contextlib.redirect_stdout(io.StringIO()):
            self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.server.scene.configure_environment_map(None)  # 11-13 s first frame in software WebGL otherwise
        self.server.scene.configure_default_lights(enabled=True, cast_shadow=False)  # shadows: slow first frame
        self.server.gui.configure_theme(control_width="large", show_share_button=False,
                                        brand_color=(70, 110, 160))
        self.server.gui.set_panel_label("armtol")
        self.sessions: dict[int, Session] = {}
        self._lock = threading.Lock()
        self.pool = ComputePool(compute_threads)
        self.shared_session: Session | None = None
        if shared:
            self.shared_session = Session(self.server.gui, self.server.scene, robot, notify=self._notify_shared,
                                          label="shared", pool=self.pool, shared=True,
                                          clients=lambda: list(self.server.get_clients().values()))
            install_update_guard(self.server.gui, lambda cid, h, why, v: self.shared_session.refuse_type(
                self.server.get_clients().get(cid), h, why, v))
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)

    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def url(self) -> str:
        shown = "localhost" if self.host in ("127.0.0.1", "localhost") else self.host
        return f"http://{shown}:{self.port}/" + (f"{self.token}/" if self.token else "")

    def _notify_shared(self, client, title, body, color=None, **kw) -> None:
        targets = [client] if client is not None else list(self.server.get_clients().values())
        for c in targets:
            c.add_notification(title, body, color=color, **kw)

    def _on_connect(self, client: viser.ClientHandle) -> None:
        try:
            if self.shared_session is not None:
                self.shared_session.frame_camera(client)
                return

            def notify(c, title, body, color=None, **kw):
                (c or client).add_notification(title, body, color=color, **kw)

            session = Session(client.gui, client.scene, self.robot, notify=notify, seed=client.client_id,
                              label=f"client {client.client_id}", pool=self.pool, clients=lambda: [client])
            install_update_guard(client.gui, lambda cid, h, why, v: session.refuse_type(client, h, why, v))
            session.frame_camera(client)
            with self._lock:
                self.sessions[client.client_id] = session
        except Exception:  # noqa: BLE001 - one failed tab must not take the server down
            log.exception("could not start a session for client %s", client.client_id)
            try:
                client.add_notification("armtol", "This tab could not be set up; reload the page.", color="red")
            except Exception:  # noqa: BLE001
                pass

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            session = self.sessions.pop(client.client_id, None)
        if session is not None:
            session.close()

    def stop(self) -> None:
        for s in list(self.sessions.values()):
            s.close()
        if self.shared_session is not None:
            self.shared_session.close()
        self.server.stop()
        self.pool.shutdown()


STOP_SECONDS = 3.0
"""How long ``armtol serve`` waits for the server to stop after Ctrl-C / SIGTERM."""


def serve(args) -> int:
    """``armtol serve``: start the viewer and block until Ctrl-C or SIGTERM; then stop it, status 0.

    Deterministic shutdown: the SIGINT/SIGTERM handlers are installed first, before anything is
    started, and they only set a flag — no ``KeyboardInterrupt`` can land between two statements of
    the start-up (where it used to escape as status 130) or inside a lock. The main thread waits on
    the flag and stops the server, waiting at most :data:`STOP_SECONDS` for it. ``armtol serve``
    then ends the process at once (see ``armtol.cli``), without waiting for busy threads.
    """
    import signal

    stop = threading.Event()
    previous: dict = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, lambda signum, frame: stop.set())
    app = None
    try:
        logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
        robot = kin.load_robot(args.robot, convention=args.convention)
        if not (0 <= args.port <= 65535):
            raise ValueError(f"--port: expected 0..65535, got {args.port}")
        app = ArmtolServer(robot, host=args.host, port=args.port, shared=args.shared, token=not args.no_token)
        lines = [f"armtol viewer: {robot.name} ({robot.convention} DH), "
                 f"{'shared (teacher) mode' if args.shared else 'one state per browser tab'}",
                 f"open  {app.url}"]
        if app.port != args.port and args.port != 0:
            lines.append(f"(port {args.port} was busy; using {app.port})")
        if not _is_loopback(args.host):
            lines.append(f"WARNING: bound to {args.host}: anyone who can reach this address"
                         + (" and has the URL above (it contains the access token)" if app.token else "")
                         + " can view and change the scene. The connection is not encrypted.")
        if not app.token:
            lines.append("WARNING: no access token: any web page open in a browser on this machine could connect.")
        lines.append("Ctrl-C stops the server.")
        print("\n".join(lines), flush=True)
        while not stop.wait(0.25):
            pass
        print("stopping", flush=True)
    finally:
        if app is not None:
            t0 = time.monotonic()
            stopper = threading.Thread(target=app.stop, name="armtol-stop", daemon=True)
            stopper.start()
            stopper.join(STOP_SECONDS)
            if stopper.is_alive():
                log.warning("the server did not stop within %.0f s: leaving without it", STOP_SECONDS)
            else:
                log.info("stopped in %.2f s", time.monotonic() - t0)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0
