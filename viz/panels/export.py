"""The Export tab: the analysis as JSON, the path errors as CSV, the robot file, a screenshot."""

from __future__ import annotations

import csv
import io
import json

import numpy as np

import kin

from . import Panel


class ExportPanel(Panel):
    title = "Export"

    def __init__(self, session) -> None:
        super().__init__(session)
        g, s = self.gui, session
        for label, fn in (("download analysis (JSON)", self._on_json), ("download path errors (CSV)", self._on_csv),
                          ("screenshot (PNG)", self._on_screenshot), ("download robot file (TOML)", self._on_robot)):
            s.on_click(g.add_button(label), fn)

    def analysis_dict(self) -> dict:
        st, view = self.state, self.session.view
        out = {
            "robot": st.robot.name, "convention": st.robot.convention,
            "q_display": [float(v) for v in st.robot.to_display(st.q)],
            "q_units": list(st.robot.display_units),
            "tolerances_per_link": [
                {"alpha_deg": float(np.degrees(b[0])), "a_mm": float(b[1] * 1e3),
                 "theta_deg": float(np.degrees(b[2])), "d_mm": float(b[3] * 1e3)} for b in st.bounds
            ],
            "mode": st.mode, "distribution": st.distribution, "k_sigma": st.k_sigma,
        }
        out.update(view.readouts())
        return out

    def _on_json(self, event) -> None:
        _download(event, "armtol-analysis.json", json.dumps(self.analysis_dict(), indent=2).encode())

    def _on_csv(self, event) -> None:
        path = self.session.panels["path"]
        if path.errors is None:
            raise ValueError("path errors: no path yet, add at least two waypoints")
        buf = io.StringIO()
        rows = path.errors.table()
        w = csv.DictWriter(buf, fieldnames=["t_s", *rows[0].keys()])
        w.writeheader()
        for t, r in zip(path.path.t / path.speed, rows, strict=True):
            w.writerow({"t_s": float(t), **r})
        _download(event, "armtol-path-errors.csv", buf.getvalue().encode())

    def _on_robot(self, event) -> None:
        _download(event, f"{self.state.robot.name}.toml", kin.robot_to_toml(self.state.robot).encode())

    def _on_screenshot(self, event) -> None:
        client = getattr(event, "client", None)
        if client is None:
            raise ValueError("a screenshot needs a browser client")
        img = client.get_render(height=720, width=1280, transport_format="png", timeout=20.0)
        import matplotlib.image

        buf = io.BytesIO()
        matplotlib.image.imsave(buf, img, format="png")
        client.send_file_download("armtol-screenshot.png", buf.getvalue(), save_immediately=True)


def _download(event, name: str, data: bytes) -> None:
    client = getattr(event, "client", None)
    if client is None:
        raise ValueError("a download needs a browser client")
    client.send_file_download(name, data, save_immediately=True)
