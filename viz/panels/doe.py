"""The DOE tab: a 2^k study of the current tolerances at the current pose, analysed with :mod:`doe`.

The factors are the kinds of tolerance that are not zero (Δa, Δd, Δα, Δθ, each on all links); each
runs at two levels derived from the Tolerances tab: **low = half the value set, high = the value
set** (the largest over the links when the links differ). The response is the first-order
worst-case e_g at the tool (eq. 11) in the tab's mode.
"""

from __future__ import annotations

import numpy as np

from .. import figures
from . import Panel

KINDS = (("a", 1, "mm", 1e3), ("d", 3, "mm", 1e3), ("alpha", 0, "deg", 180 / np.pi), ("theta", 2, "deg", 180 / np.pi))
SEED_STUDIES = (
    "seed deviations on every link, e_g² at the tool",
    "seed 2³: link 1 deviations, e_g² at frame 1",
)
STUDIES = ("current tolerances, e_g at the tool",) + SEED_STUDIES


def current_factors(bounds: np.ndarray, mode: str, joint_types: str):
    """The factors of the current-tolerance study and a markdown table of their levels."""
    from doe.experiments import Factor

    factors, rows, notes = [], [], []
    for kind, col, unit, scale in KINDS:
        col_values = bounds[:, col] * scale
        if mode == "repeatability":
            joint_kind = "theta" if kind == "theta" else ("d" if kind == "d" else None)
            if joint_kind is None or (kind == "d" and "P" not in joint_types) or (kind == "theta" and "R" not in joint_types):
                continue
        high = float(col_values.max())
        if high <= 0:
            notes.append(f"Δ{kind} is zero: not a factor")
            continue
        if not np.allclose(col_values, high):
            notes.append(f"Δ{kind} differs between links: the study uses the largest ({high:g} {unit}) on all")
        factors.append(Factor(kind, kind, 0.5 * high, high))
        rows.append(f"| Δ{kind} | {0.5 * high:.4g} {unit} | {high:.4g} {unit} |")
    table = "| factor | low (½ × set) | high (set) |\n|---|---:|---:|\n" + "\n".join(rows)
    return factors, table + ("\n\n" + "; ".join(notes) if notes else "")


class DoePanel(Panel):
    title = "DOE"

    def __init__(self, session) -> None:
        super().__init__(session)
        g = self.gui
        self.study = g.add_dropdown("study", list(STUDIES), initial_value=STUDIES[0])
        from .. import limits

        session.bind(self.study, lambda v: limits.check_choice("study", v, STUDIES), lambda v: None)
        run = g.add_button("run at the current pose")
        session.on_click(run, self._on_run)
        self.md = g.add_markdown("A 2^k design on the current tolerances (low = half the value set, high = the value "
                                 "set), evaluated with `kin` and analysed with `doe`.")
        self.plot_pareto = self.plot_interactions = None
        self.result = None

    def _on_run(self, event) -> None:
        from doe import experiments as E
        from doe.report import conclusion

        st = self.state
        robot, q, which = st.robot, st.q.copy(), self.study.value
        levels_md = ""
        if which == STUDIES[0]:
            factors, levels_md = current_factors(st.bounds, st.mode, robot.joint_types)
            if len(factors) < 2:
                raise ValueError("DOE: set at least two kinds of tolerance above zero in the Tolerances tab")
            mode = st.mode

            def fn():
                return E.tolerance_experiment(robot, q, factors, response="e_g", mode=mode, levels="tolerance")
        elif which == SEED_STUDIES[0]:
            levels_md = "the seed's levels: α −0.005° / +0.0025°, a and d 0.063 / 0.127 mm (signed deviations)"

            def fn():
                return E.seed_arm_study(robot, q)
        else:
            levels_md = "the seed's levels on link 1: α −0.005° / +0.0025°, a and d 0.063 / 0.127 mm (deviations)"

            def fn():
                return E.tolerance_experiment(robot, q, E.seed_factors((1,)), response="e_g2", frame=1,
                                              levels="deviation")

        def run():
            ex = fn()
            fit = ex.fit("full")
            return (ex, fit, conclusion(fit, ex), figures.doe_pareto_figure(fit, ex),
                    figures.doe_interactions_figure(fit, ex))

        def done(result):
            ex, fit, text, fig1, fig2 = result
            an = fit.anova()
            order = np.argsort(an.share)[::-1]
            big = float(np.abs(fit.effects[1:]).max()) if fit.effects.size > 1 else 0.0
            rows = ["| term | effect | share |", "|---|---:|---:|"]
            for i in order[:8]:
                e = fit.effects[1 + i]
                shown = 0.0 if abs(e) < 1e-12 * big else e  # round-off, not an effect
                rows.append(f"| {an.terms[i]} | {shown:+.4g} | {an.share[i]:.1%} |")
            self.result = ex
            self.md.content = (f"**{ex.response_label}**\n\nLevels:\n\n{levels_md}\n\n{text}\n\n" + "\n".join(rows))
            if self.plot_pareto is None:
                with self.tab:
                    self.plot_pareto = self.gui.add_plotly(fig1, aspect=figures.VISER_ASPECT["doe_pareto"],
                                                           config=figures.PLOTLY_CONFIG)
                    self.plot_interactions = self.gui.add_plotly(fig2, aspect=figures.VISER_ASPECT["doe_interactions"],
                                                                 config=figures.PLOTLY_CONFIG)
            else:
                self.plot_pareto.figure, self.plot_interactions.figure = fig1, fig2

        self.md.content = f"running: {which}…\n\nLevels:\n\n{levels_md}"
        self.session.run_job("DOE", run, done, client=getattr(event, "client", None))
