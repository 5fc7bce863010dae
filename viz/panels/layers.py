"""The legend above the tabs: every layer with its colour, what it shows, and a switch to hide it."""

from __future__ import annotations

from ..limits import check_bool
from ..model import LAYERS
from ..scene import LAYER_COLOURS, _hex, _put
from . import Panel


def legend_html(view, layers: dict, have: dict) -> str:
    """The legend as HTML: a colour swatch, the layer's name and a line saying what it is."""
    k = f"×{view.exaggeration:g}"
    conf = f"{view.confidence * 100:g} %"
    meaning = {
        "nominal": "the arm as designed (its DH table) at the joint values set",
        "ghost": f"one draw (#{view.draw_seed}) within the tolerances, deviation {k}",
        "ellipsoid": (f"{conf} of arms put the tool inside (accuracy), {k}" if view.mode == "accuracy"
                      else f"{conf} of returns to the pose land inside (repeatability), {k}"),
        "box": f"eq. (10) per-axis bounds, e_g of eq. (11) ({view.mode}), {k}",
        "cloud": (f"tool points of {view.mc.n_samples} Monte Carlo arms, {k}" if view.mc is not None
                  else "off: set Monte Carlo samples in Tolerances"),
        "path": "the tool path; red outlines: the ellipsoids along it" if have.get("path") else "off: add waypoints in Path",
        "calibrated": ("the perturbed arm with compensated commands; green ellipsoid: what calibration leaves, " + k
                       if have.get("calibrated") else "off: run Calibration"),
        "frames": "DH frames 0 … n (x red, y green, z blue)",
        "workspace": ("tool points over the workspace, coloured by e_g (bar in Workspace)" if have.get("workspace")
                      else "off: map it in Workspace"),
        "cube": "ISO 9283 test cube and its poses P1–P5" if have.get("cube") else "off: place it in Workspace",
    }
    rows = []
    for key, name in LAYERS.items():
        on = layers.get(key) and (have.get(key, True))
        rgb = LAYER_COLOURS[key]
        swatch = (f"<span style='display:inline-block;width:0.9em;height:0.9em;border-radius:2px;"
                  f"background:{_hex(rgb)};margin-right:0.4em;vertical-align:middle;"
                  f"{'' if on else 'opacity:0.25;'}'></span>")
        style = "" if on else "color:#999;"
        rows.append(f"<div style='{style}line-height:1.25;margin:2px 0' data-layer='{key}'>{swatch}"
                    f"<b>{name}</b>{'' if on else ' (hidden)'}: {meaning[key]}</div>")
    return "<div style='font-size:0.82em'>" + "".join(rows) + "</div>"


class LayersPanel(Panel):
    title = "Legend"

    def __init__(self, session) -> None:
        super().__init__(session)
        g = self.gui
        self.folder = g.add_folder("Legend and layers", expand_by_default=True)
        with self.folder:
            self.html = g.add_html("")
            self.switches = {}
            with g.add_folder("show / hide", expand_by_default=False):
                for key, name in LAYERS.items():
                    h = g.add_checkbox(name, initial_value=bool(self.state.layers.get(key)))
                    session.bind(h, check_bool(name), lambda v, key=key: self._toggle(key, v))
                    self.switches[key] = h

    def _toggle(self, key: str, on: bool) -> None:
        self.state.layers[key] = on
        self.session.request("view")

    def sync(self) -> None:
        """Show the state's layer switches (after a panel changed them)."""
        for key, h in self.switches.items():
            self.session.set_widget(h, bool(self.state.layers.get(key)))

    def after_view(self, view) -> None:
        ws = self.session.panels.get("workspace")
        have = {"path": self.session.panels["path"].errors is not None, "calibrated": view.calibrated is not None,
                "cloud": view.mc is not None, "workspace": ws is not None and ws.map is not None,
                "cube": ws is not None and ws.cube is not None}
        _put(self.html, content=legend_html(view, self.state.layers, have))

