"""The Teacher tab (``armtol serve --shared`` only): push the teacher's camera to every tab, and
a "present" switch that minimises the control panel on every other tab."""

from __future__ import annotations

from .. import limits
from . import Panel


class TeacherPanel(Panel):
    title = "Teacher"

    def __init__(self, session) -> None:
        super().__init__(session)
        g, s = self.gui, session
        g.add_markdown("Teacher mode: every tab shows and drives the same state. The buttons below act from "
                       "**this** tab (the teacher's) on all the others.")
        push = g.add_button("show my view on every tab", hint="copy this tab's camera to every other tab")
        s.on_click(push, self._on_push)
        self.present = g.add_checkbox("present (minimise the panel on other tabs)", initial_value=False)
        s.bind(self.present, limits.check_bool("present"), lambda v: None)
        self.present.on_update(s.guarded(self._on_present))
        self.teacher_id = None

    def _others(self, client):
        return [c for c in self.session.clients() if client is None or c.client_id != client.client_id]

    def _on_push(self, event) -> None:
        client = getattr(event, "client", None)
        if client is None:
            raise limits.FieldError("show my view: press it in a browser tab")
        cam = client.camera
        position, look_at, up = cam.position, cam.look_at, cam.up_direction
        for c in self._others(client):
            with c.atomic():
                c.camera.up_direction = up
                c.camera.position = position
                c.camera.look_at = look_at

    def _on_present(self, event) -> None:
        client = getattr(event, "client", None)
        if client is not None:
            self.teacher_id = client.client_id
        for c in self._others(client):
            if self.present.value:
                c.gui.main_panel.minimize()
            else:
                c.gui.main_panel.expand()
