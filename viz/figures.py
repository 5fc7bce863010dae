"""TEMPORARY stand-in until the figures module lands (replaced at merge)."""

from __future__ import annotations

PLOTLY_CONFIG = {"displayModeBar": False}


def path_errors_figure(pe, t_s):
    import plotly.graph_objects as go

    fig = go.Figure()
    for i, name in enumerate(("e_x", "e_y", "e_z")):
        fig.add_trace(go.Scatter(x=t_s, y=pe.accuracy.axis[:, i] * 1e3, name=name))
    fig.update_layout(xaxis_title="time [s]", yaxis_title="error [mm]")
    return fig


def path_projection_figure(pe, exaggeration):
    import plotly.graph_objects as go

    P = pe.position * 1e3
    return go.Figure([go.Scatter(x=P[:, 0], y=P[:, 1]), go.Scatter(x=P[:, 0], y=P[:, 2])])


def doe_pareto_figure(fit):
    from doe import plots

    return plots.plotly_pareto(fit)


def doe_interactions_figure(fit):
    from doe import plots

    return plots.plotly_interactions(fit)
