"""A report folder for a factorial study: design and responses (CSV), fit, ANOVA, figures, and a
one-page Markdown report that opens with the conclusion."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from .analysis import FactorialFit


def conclusion(fit: FactorialFit, experiment=None) -> str:
    """Plain-language reading of a fit: what drives the response, by share of the variation."""
    an = fit.anova()
    total = an.ss.sum() + an.residual_ss
    where = experiment.response_label if experiment is not None else "the response"
    lines = [f"Over {fit.y.size} runs, {where} ranges from {fit.y.min():.6g} to {fit.y.max():.6g}."]
    if total <= 0:
        return lines[0] + " It does not vary: no factor has any effect."
    order = np.argsort(an.share)[::-1]
    big = [i for i in order if an.share[i] >= 0.01]
    parts = [f"{an.terms[i]} {an.share[i]:.1%} (effect {fit.effects[1 + i]:+.4g})" for i in big]
    lines.append("Share of the variation: " + "; ".join(parts) + ".")
    nil = [an.terms[i] for i in order if an.share[i] < 1e-6]
    if nil:
        lines.append("No effect at all (share below 1e-6): " + ", ".join(nil) + ".")
    if not fit.has_error_estimate:
        lines.append(
            "There is no random error to test against (" + fit.error_estimate.split(":")[0] + "), so the "
            "shares above are the exact decomposition and Student t-tests do not apply."
        )
    else:
        sig = [t for t, s in zip(fit.terms, fit.significant(), strict=True) if s and t != "mean"]
        lines.append(f"Significant at 5 % (t-test, ν = {fit.dof}): {', '.join(sig) or 'none'}.")
    return " ".join(lines)


REPORT_FILES = ("report.md", "design.csv", "fit.txt", "anova.txt")
"""The files :func:`write_report` writes at the top of its folder (figures: ``plots.FIGURE_NAMES``)."""


def report_names(fmt: str = "png") -> list[str]:
    """Every path, relative to the folder, that :func:`write_report` may write."""
    from .plots import FIGURE_NAMES

    return list(REPORT_FILES) + [f"figures/{n}.{fmt}" for n in FIGURE_NAMES]


def write_report(fit: FactorialFit, folder: str | Path, experiment=None, title: str = "Factorial study",
                 notes: str = "") -> Path:
    """Write ``design.csv``, ``fit.txt``, ``anova.txt``, ``figures/*.png`` and ``report.md``; returns the report path."""
    from . import plots

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if experiment is not None:
        experiment.to_csv(folder / "design.csv")
    else:
        with (folder / "design.csv").open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(["run", *fit.names, "y"])
            for r in range(fit.y.size):
                w.writerow([r + 1, *fit.design[r].tolist(), float(fit.y[r])])
    summary = fit.summary()
    anova = fit.anova().to_text()
    (folder / "fit.txt").write_text(summary + "\n", encoding="utf-8")
    (folder / "anova.txt").write_text(anova + "\n", encoding="utf-8")
    figures = plots.save_all(fit, folder / "figures", experiment)
    md = [f"# {title}", "", "## Conclusion", "", conclusion(fit, experiment), ""]
    if notes:
        md += [notes, ""]
    if experiment is not None:
        md += ["## Set-up", "", f"- robot: {experiment.robot.name} ({experiment.robot.convention} DH)",
               f"- response: {experiment.response_label}, aggregate over poses: {experiment.aggregate}",
               f"- levels read as: {experiment.levels_kind}"]
        md += [f"- factor {f.name}: {f.label()}, low {f.low:g}, high {f.high:g}" for f in experiment.factors]
        md.append("")
    md += ["## Design and responses", "", "| run | " + " | ".join(fit.names) + " | y |",
           "|---|" + "---|" * (len(fit.names) + 1)]
    levels = experiment.levels if experiment is not None else fit.design
    for r in range(fit.y.size):
        md.append(f"| {r + 1} | " + " | ".join(f"{v:g}" for v in levels[r]) + f" | {fit.y[r]:.6g} |")
    md += ["", "## Fit", "", "```", summary, "```", "", "## ANOVA", "", "```", anova, "```", "", "## Figures", ""]
    md += [f"![{p.stem}](figures/{p.name})" for p in figures]
    path = folder / "report.md"
    path.write_text("\n".join(md) + "\n", encoding="utf-8")
    return path
