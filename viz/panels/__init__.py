"""The viewer's GUI, one module per tab.

Each panel owns its GUI elements and the part of the session's state its tab edits; it validates
what it stores (:mod:`viz.limits`), asks the session's worker for work (``session.request``) and
never draws scene nodes of another tab. The hooks a panel may implement:

- ``on_robot(robot)``: the robot changed (rebuild robot-dependent controls).
- ``after_view(view)``: a new view was drawn (refresh texts that show its numbers).
- ``readout_extra(view)``: markdown appended to the readout.
- ``close()``: the session ends (stop background threads).
- ``busy()``: work still scheduled outside the worker.
"""

from __future__ import annotations


class Panel:
    """Base of the panels: keeps the session and its GUI API; every hook does nothing by default."""

    title = ""

    def __init__(self, session) -> None:
        self.session = session
        self.gui = session.gui

    @property
    def state(self):
        return self.session.state

    def on_robot(self, robot) -> None:
        pass

    def after_view(self, view) -> None:
        pass

    def readout_extra(self, view) -> str:
        return ""

    def close(self) -> None:
        pass

    def busy(self) -> bool:
        """Work of this panel still scheduled (a deferred plot, say): :meth:`Session.wait_idle` waits for it."""
        return False


def build_panels(session) -> dict[str, Panel]:
    """The legend above the tabs, then the tabs in the order a first-time user meets them."""
    from .arm import ArmPanel
    from .calibration import CalibrationPanel
    from .doe import DoePanel
    from .export import ExportPanel
    from .layers import LayersPanel
    from .path import PathPanel
    from .teacher import TeacherPanel
    from .tolerances import TolerancesPanel
    from .tour import TourPanel
    from .workspace import WorkspacePanel

    panels: dict[str, Panel] = {"layers": LayersPanel(session)}
    tabs = session.gui.add_tab_group()
    for key, cls in (("tour", TourPanel), ("arm", ArmPanel), ("tolerances", TolerancesPanel), ("path", PathPanel),
                     ("doe", DoePanel), ("workspace", WorkspacePanel), ("calibration", CalibrationPanel),
                     ("export", ExportPanel)):
        tab = tabs.add_tab(cls.title)
        with tab:
            panel = cls(session)
        panel.tab = tab
        panels[key] = panel
    if session.shared:
        with tabs.add_tab(TeacherPanel.title):
            panels["teacher"] = TeacherPanel(session)
    session.tabs = tabs
    return panels
