"""Figures (the paper's Figs. 5-7 style) and a self-contained HTML report of one run."""
from __future__ import annotations

import base64
import html
import json
from pathlib import Path

import numpy as np

from .analysis import RunData, dof_spectra, oscillation

PAPER_FREQUENCIES_HZ = (0.27, 2.51, 66.52, 187.46, 249.40, 290.74, 435.30, 716.19)
PAPER_GENERATOR_HARMONICS_HZ = (16.8, 41.6, 58.4)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_time_series(run: RunData, path: str | Path, title: str = "") -> Path:
    """Fig. 6 style: 8 stacked panels (hub ... generator) of the rotational oscillation [mrad]
    (absolute angle minus the best-fit uniform rotation)."""
    plt = _plt()
    t, x = oscillation(run)
    fig, axes = plt.subplots(len(run.dof), 1, figsize=(9, 12), sharex=True)
    for i, (ax, name) in enumerate(zip(axes, run.dof)):
        if np.ptp(x[:, i]) < 1e-9:  # round-off only: a body this variant does not couple
            ax.plot(t, np.zeros_like(t), lw=0.7)
            ax.set_ylim(-1, 1)
            ax.text(0.5, 0.5, "no motion (not coupled in this model variant)", transform=ax.transAxes,
                    ha="center", va="center", fontsize=8, color="0.4")
        else:
            ax.plot(t, 1e3 * x[:, i], lw=0.7)
        ax.set_ylabel(f"{name}\n[mrad]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title or "Rotational angles about the mean rotation (Fig. 6 style). From top: hub ... generator",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_spectra(run: RunData, path: str | Path, fmax: float = 100.0, skip_s: float = 0.0,
                 marks: dict[str, float] | None = None) -> Path:
    """Fig. 7 style: amplitude-frequency characteristic of each DOF (one-sided amplitude, Hann)."""
    plt = _plt()
    f, A = dof_spectra(run, skip_s)
    sel = (f > 0) & (f <= fmax)
    fig, axes = plt.subplots(len(run.dof), 1, figsize=(9, 12), sharex=True)
    for i, (ax, name) in enumerate(zip(axes, run.dof)):
        ax.semilogy(f[sel], np.maximum(A[sel, i], 1e-15), lw=0.7)
        for label, fr in (marks or {}).items():
            if 0 < fr <= fmax:
                ax.axvline(fr, color="tab:red", lw=0.5, alpha=0.5)
        ax.set_ylabel(f"{name}\n[rad]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3, which="both")
    axes[-1].set_xlabel("frequency [Hz]")
    fig.suptitle("Amplitude-frequency characteristics of the rotational angles (Fig. 7 style); red: natural "
                 "frequencies", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_loads(run: RunData, path: str | Path) -> Path:
    """Shaft torques [kN*m] and tooth forces per contact [kN] over time."""
    plt = _plt()
    names = list(run.load_names)
    fig, axes = plt.subplots(len(names), 1, figsize=(9, 1.4 * len(names) + 1), sharex=True)
    for ax, name in zip(np.atleast_1d(axes), names):
        unit = "kN*m" if name in ("lss", "internal_shaft", "hss") else "kN"
        ax.plot(run.t, 1e-3 * run.load(name), lw=0.7)
        ax.set_ylabel(f"{name}\n[{unit}]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    fig.suptitle("Loads in the gearbox: shaft torques and tooth forces (per contact)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def _img(path: Path) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode()
    return f'<img alt="{html.escape(path.name)}" src="data:image/png;base64,{data}" style="max-width:100%">'


def _table(rows: list[list], header: list[str]) -> str:
    h = "".join(f"<th>{html.escape(str(c))}</th>" for c in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{body}</table>"


def _fmt(v, nd=4):
    return f"{v:.{nd}g}" if isinstance(v, (int, float)) and v == v else str(v)


def write_report(run: RunData, config, summary: dict, outdir: str | Path, findings: list[str] | None = None,
                 extra_images: dict[str, Path] | None = None) -> Path:
    """Write figures and ``report.html`` (self-contained: images embedded) into ``outdir``."""
    from .drivetrain import assemble, modal_analysis

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    refs = summary.get("reference_frequencies_hz", {})
    modes = {k: v for k, v in refs.items() if k.startswith("mode")}
    images = {
        "Time series (Fig. 6 style)": plot_time_series(run, outdir / "time_series.png"),
        "Amplitude-frequency characteristics (Fig. 7 style)":
            plot_spectra(run, outdir / "spectra.png", fmax=100.0, marks=modes),
    }
    if run.loads is not None:
        images["Gearbox loads"] = plot_loads(run, outdir / "loads.png")
    images.update(extra_images or {})

    # modal table: ours (both variants) beside the paper
    paper = modal_analysis(assemble(config.drivetrain, "paper")).frequencies_hz
    kin = modal_analysis(assemble(config.drivetrain, "kinematic")).frequencies_hz
    modal_rows = [[i + 1, PAPER_FREQUENCIES_HZ[i], _fmt(paper[i], 5),
                   f"{100 * (paper[i] - PAPER_FREQUENCIES_HZ[i]) / PAPER_FREQUENCIES_HZ[i]:+.2f}",
                   _fmt(kin[i], 5)] for i in range(8)]

    peak_rows = []
    for dof, peaks in summary.get("spectral_peaks", {}).items():
        for p in peaks[:3]:
            peak_rows.append([dof, _fmt(p["frequency_hz"]), _fmt(p["amplitude_rad"], 3), p["label"] or "-"])
    load_rows = [[k, _fmt(v["mean"]), _fmt(v["min"]), _fmt(v["max"]), _fmt(v["daf"], 3)]
                 for k, v in summary.get("loads", {}).items()]
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>wt_drivetrain report</title>",
        "<style>body{font-family:sans-serif;max-width:1000px;margin:auto}table{border-collapse:collapse}"
        "td,th{border:1px solid #aaa;padding:2px 8px;font-size:13px}</style></head><body>",
        "<h1>wt_drivetrain run report</h1>",
        f"<p>Drive-train variant <b>{html.escape(str(config.drivetrain.model))}</b>, "
        f"step {summary.get('step_s', 0):g} s, duration {summary.get('duration_s', 0):g} s, "
        f"wind model <b>{html.escape(str(getattr(config.wind, 'kind', '?')))}</b>.</p>",
    ]
    if findings:
        parts.append("<h2>Findings beside the paper</h2><ul>" +
                     "".join(f"<li>{html.escape(s)}</li>" for s in findings) + "</ul>")
    parts += [
        "<h2>Natural frequencies [Hz]</h2>",
        _table(modal_rows, ["mode", "paper", "ours (paper variant)", "diff %", "ours (kinematic)"]),
        "<h2>Largest spectral peaks per DOF</h2>",
        _table(peak_rows, ["DOF", "f [Hz]", "amplitude [rad]", "nearest reference"]),
        "<h2>Loads (N*m for shafts, N per tooth contact)</h2>",
        _table(load_rows, ["element", "mean", "min", "max", "DAF"]),
    ]
    for title, p in images.items():
        parts += [f"<h2>{html.escape(title)}</h2>", _img(Path(p))]
    parts += ["<h2>Summary (JSON)</h2><pre>", html.escape(json.dumps(summary, indent=1, default=str)), "</pre>",
              "</body></html>"]
    out = outdir / "report.html"
    out.write_text("\n".join(parts))
    return out
