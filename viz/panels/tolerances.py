"""The Tolerances tab: ± bounds per kind for all links or one link, mode, distribution, confidence,
exaggeration (auto or fixed), Monte Carlo samples and the perturbed arm's draw."""

from __future__ import annotations

import math

import numpy as np

from .. import limits
from ..model import ViewState
from ..scene import _put
from . import Panel

TOL_FIELDS = (  # field, column of the (n, 4) table, display unit -> SI factor
    (limits.TOL_A, 1, 1e-3),
    (limits.TOL_D, 3, 1e-3),
    (limits.TOL_ALPHA, 0, math.pi / 180),
    (limits.TOL_THETA, 2, math.pi / 180),
)
MODES = ("accuracy", "repeatability")
ALLOCATE_OVER = ("the current pose", "the path", "a workspace sample (200 poses)")
DISTRIBUTIONS = ("uniform", "normal")


class TolerancesPanel(Panel):
    title = "Tolerances"

    def __init__(self, session) -> None:
        super().__init__(session)
        g, s = self.gui, session
        self.link_dropdown = g.add_dropdown("apply to", self._link_options(), initial_value="all links")
        s.bind(self.link_dropdown, lambda v: limits.check_choice("apply to", v, self._link_options()),
               lambda v: self._sync_inputs())
        self.tol_inputs = []
        for field, col, unit in TOL_FIELDS:
            h = g.add_number(field.label, float(self.state.bounds[0, col] / unit), min=field.lo, max=field.hi,
                             step=0.001, hint=f"± bound on this parameter ({field.allowed})")
            s.bind(h, field.check, lambda v, col=col, unit=unit: self._on_tolerance(col, v * unit))
            self.tol_inputs.append(h)
        self.mode_dropdown = g.add_dropdown("mode", list(MODES), initial_value="accuracy",
                                            hint="accuracy: all parameters uncertain; repeatability: joint variables only")
        s.bind(self.mode_dropdown, lambda v: limits.check_choice("mode", v, MODES), self._set("mode"))
        self.dist_dropdown = g.add_dropdown("distribution", list(DISTRIBUTIONS), initial_value="uniform",
                                            hint="uniform on ±Δ, or normal with ±Δ = ±kσ")
        s.bind(self.dist_dropdown, lambda v: limits.check_choice("distribution", v, DISTRIBUTIONS), self._on_distribution)
        self.k_input = g.add_number(limits.K_SIGMA.label, 3.0, min=limits.K_SIGMA.lo, max=limits.K_SIGMA.hi, step=0.5,
                                    visible=False, hint="normal errors: ±Δ is read as ±kσ")
        s.bind(self.k_input, limits.K_SIGMA.check, self._set("k_sigma"))
        self.conf_slider = g.add_slider(limits.CONFIDENCE.label, min=limits.CONFIDENCE.lo, max=limits.CONFIDENCE.hi,
                                        step=0.1, initial_value=95.0)
        s.bind(self.conf_slider, limits.CONFIDENCE.check, lambda v: self._set("confidence")(v / 100.0))
        self.auto_box = g.add_checkbox("auto exaggeration", initial_value=True,
                                       hint="scale the overlays so the largest spans about a tenth of the arm")
        s.bind(self.auto_box, limits.check_bool("auto exaggeration"), self._on_auto)
        self.exag_input = g.add_number(limits.EXAGGERATION.label, 1.0, min=limits.EXAGGERATION.lo,
                                       max=limits.EXAGGERATION.hi, step=1.0, disabled=True,
                                       hint="deviations and overlays are drawn this many times their size")
        s.bind(self.exag_input, limits.EXAGGERATION.check, self._on_exaggeration)
        self.mc_input = g.add_number(limits.MC_SAMPLES.label, 0, min=0, max=limits.MC_SAMPLES.hi, step=100)
        s.bind(self.mc_input, limits.MC_SAMPLES.check, self._on_mc)
        self.draw_md = g.add_markdown("")
        redraw = g.add_button("draw another perturbed arm")
        s.on_click(redraw, self._on_redraw)
        self.allocation_folder = g.add_folder("allocate tolerances for a spec", expand_by_default=False)
        with self.allocation_folder:
            self.spec_input = g.add_number(limits.SPEC_MM.label, 0.5, min=limits.SPEC_MM.lo, max=limits.SPEC_MM.hi,
                                           step=0.01, hint="the tool must stay within this e_g (eq. 11, worst case)")
            s.bind(self.spec_input, limits.SPEC_MM.check, lambda v: None)
            self.over = g.add_dropdown("over", list(ALLOCATE_OVER), initial_value=ALLOCATE_OVER[0])
            s.bind(self.over, lambda v: limits.check_choice("over", v, ALLOCATE_OVER), lambda v: None)
            run = g.add_button("allocate", hint="the cheapest tolerances (cost Σ Δref/Δ) meeting the spec")
            s.on_click(run, self._on_allocate)
            self.alloc_md = g.add_markdown("Finds the cheapest per-link tolerances whose first-order worst case "
                                           "meets the spec (a convex program, solved to its global optimum).")
        self.allocation = None

    # -- helpers -----------------------------------------------------------------------------------
    def _link_options(self) -> list[str]:
        return ["all links"] + [f"link {i + 1}" for i in range(self.state.robot.n)]

    def _rows(self) -> np.ndarray:
        v = self.link_dropdown.value
        if v == "all links":
            return np.arange(self.state.robot.n)
        return np.array([self._link_options().index(v) - 1])

    def _sync_inputs(self) -> None:
        i = self._rows()[0]
        for h, (_, col, unit) in zip(self.tol_inputs, TOL_FIELDS, strict=True):
            self.session.set_widget(h, float(round(self.state.bounds[i, col] / unit, 9)))

    def _set(self, attr: str):
        def apply(value) -> None:
            setattr(self.state, attr, value)
            self.session.request("view", "path")

        return apply

    # -- callbacks ---------------------------------------------------------------------------------
    def _on_tolerance(self, col: int, value_si: float) -> None:
        new = self.state.bounds.copy()
        new[self._rows(), col] = value_si
        self.state.bounds = new
        self.session.request("view", "path")

    def _on_distribution(self, value: str) -> None:
        self.state.distribution = value
        self.k_input.visible = value == "normal"
        self.session.request("view", "path")

    def _on_auto(self, auto: bool) -> None:
        self.exag_input.disabled = auto
        self.state.exaggeration = None if auto else float(self.exag_input.value)
        self.session.request("view", "path")

    def _on_exaggeration(self, k: float) -> None:
        if self.state.exaggeration is None:
            raise limits.FieldError("exaggeration ×: untick 'auto exaggeration' to type a factor")
        self.state.exaggeration = k
        self.session.request("view", "path")

    def _on_mc(self, n: int) -> None:
        limits.check_budget(f"{n} Monte Carlo samples", limits.monte_carlo_bytes(n, self.state.robot.n))
        self.state.mc_samples = n
        self.session.request("view")

    def _on_redraw(self, event) -> None:
        self.state.redraw()
        self.session.request("view")

    def _on_allocate(self, event) -> None:
        import kin

        st = self.state
        spec = limits.SPEC_MM.check(self.spec_input.value) * 1e-3
        over = limits.check_choice("over", self.over.value, ALLOCATE_OVER)
        robot = st.robot
        if over == ALLOCATE_OVER[0]:
            q = st.q[None].copy()
        elif over == ALLOCATE_OVER[1]:
            path = self.session.panels["path"].path
            if path is None:
                raise limits.FieldError("allocate over the path: add at least two waypoints in the Path tab first")
            q = path.q[:: max(1, len(path) // 200)].copy()
        else:
            from kin import workspace

            q = workspace.sample(robot, 200, seed=0, margin=0.05)

        def run():
            return kin.allocate(robot, q, spec, verify=False)

        def done(al):
            self.allocation = al
            self.set_tolerances_si(al.tolerances.as_array(robot.n))
            self.alloc_md.content = (
                f"**Spec {spec * 1e3:g} mm over {over}** ({len(q)} pose{'s' if len(q) != 1 else ''}): cost "
                f"{al.cost:.2f} against {al.baseline_cost:.2f} for the reference scaled uniformly "
                f"(×{al.baseline_factor:.3g}): **saving {al.saving:.1%}**; the spec binds at "
                f"{len(al.active)} pose{'s' if len(al.active) != 1 else ''}; duality gap {al.duality_gap:.1e}. "
                "The fields above now hold the allocation (per link: choose a link in 'apply to').")

        self.alloc_md.content = f"allocating for {spec * 1e3:g} mm over {over}…"
        self.session.run_job("Allocation", run, done, client=getattr(event, "client", None))

    def readout_extra(self, view) -> str:
        al = self.allocation
        if al is None or view.mode != "accuracy":
            return ""
        eg = view.accuracy.global_error
        met = eg <= al.spec * (1 + 1e-9)
        return (f"\n\n**Spec {al.spec * 1e3:g} mm** (allocated): e_g here {eg * 1e3:.3f} mm, "
                + ("met ✓" if met else "**not met ✗** at this pose"))

    # -- hooks -------------------------------------------------------------------------------------
    def set_tolerances_si(self, bounds: np.ndarray) -> None:
        """Put a whole ``(n, 4)`` table in force (the allocation and the tour use it)."""
        self.state.bounds = np.array(bounds, dtype=float)
        self.session.set_widget(self.link_dropdown, "all links" if np.allclose(bounds, bounds[0]) else "link 1")
        self._sync_inputs()
        self.session.request("view", "path")

    def set_mode(self, mode: str) -> None:
        self.state.mode = mode
        self.session.set_widget(self.mode_dropdown, mode)
        self.session.request("view", "path")

    def reset(self) -> None:
        st = self.state
        fresh = ViewState.default(st.robot, draw_seed=st.draw_seed)
        st.q, st.bounds, st.mode, st.distribution, st.k_sigma = fresh.q, fresh.bounds, "accuracy", "uniform", 3.0
        st.confidence, st.mc_samples, st.exaggeration = 0.95, 0, None
        s = self.session
        s.set_widget(self.link_dropdown, "all links")
        self._sync_inputs()
        for h, v in ((self.mode_dropdown, "accuracy"), (self.dist_dropdown, "uniform"), (self.k_input, 3.0),
                     (self.conf_slider, 95.0), (self.auto_box, True), (self.mc_input, 0)):
            s.set_widget(h, v)
        self.k_input.visible = False
        self.exag_input.disabled = True
        s.request("view", "path")

    def on_robot(self, robot) -> None:
        self.link_dropdown.options = self._link_options()
        self.session.set_widget(self.link_dropdown, "all links")
        self._sync_inputs()

    def after_view(self, view) -> None:
        if view.auto and self.exag_input.value != view.exaggeration:
            self.session.set_widget(self.exag_input, float(view.exaggeration))
        _put(self.draw_md, content=f"Perturbed arm: draw #{view.draw_seed} (the same settings always show the same "
                                f"arm); drawn ×{view.exaggeration:g}{' (auto)' if view.auto else ''}.")

