"""Campaign and per-run figures (matplotlib, extra `plot`). Never imported on the drone.

Per run (from summary.json + trace.json): the observer torque over time with the detection threshold and the
probing phase shaded, and the YZ path with the true and the estimated roof planes. Per campaign: estimated vs
true incline (colour per set, symbol per run, black stars for the truth) and the error vs the truth.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import numpy as np

from uamflight.plots import pyplot

logger = logging.getLogger(__name__)

MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "h")
AXIS_STYLE = {"x": ("roll (x)", "tab:green"), "y": ("pitch (y)", "tab:blue"), "z": ("yaw (z)", "tab:orange")}
PLANE_HALF_SPAN_M = 0.8  # drawn extent of the planes beyond the contacts (the trace has no roof size)


class PlotInputError(ValueError):
    """A run directory without the files or fields the figures need."""


def load_run(run_dir: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    out = []
    for name in ("summary.json", "trace.json"):
        p = run_dir / name
        try:
            out.append(json.loads(p.read_text()))
        except FileNotFoundError as exc:
            raise PlotInputError(f"{p}: missing (write a run with `uamflight sim --log DIR`)") from exc
        except (OSError, json.JSONDecodeError) as exc:
            raise PlotInputError(f"{p}: unreadable: {exc}") from exc
    summary, trace = out
    if not isinstance(trace, dict) or not {"observer", "path", "true_roof"} <= trace.keys():
        raise PlotInputError(f"{run_dir / 'trace.json'}: not a uamflight trace (observer, path, true_roof)")
    return summary, trace


def torque_figure(summary: dict[str, Any], trace: dict[str, Any], path: Path) -> Path:
    plt = pyplot()
    obs = trace["observer"]
    t = np.asarray(obs["t_s"], dtype=float)
    tau = np.asarray(obs["tau_nm"], dtype=float).reshape(-1, 3)
    thr = float(trace.get("threshold_nm") or 0.0)
    axes = trace.get("detector_axes") or ["x"]
    fig, ax = plt.subplots(figsize=(9.0, 4.8), dpi=120)
    probe_label = "probing phase"
    for ph in summary.get("phases", []):
        end = ph["end_s"] if ph["end_s"] is not None else (t[-1] if len(t) else ph["start_s"])
        if ph["name"] == "probe":
            ax.axvspan(ph["start_s"], end, color="0.85", zorder=0, label=probe_label)
            probe_label = "_"
        if end - ph["start_s"] > 0.05:  # instantaneous phases (plan, done) would overprint their neighbour
            ax.axvline(ph["start_s"], color="0.6", lw=0.6, ls=":", zorder=0)
            ax.text(
                ph["start_s"],
                0.98,
                f" {ph['name']}",
                transform=ax.get_xaxis_transform(),
                fontsize=7,
                va="top",
                ha="right",
                rotation=90,
                color="0.3",
            )
    for i, key in enumerate("xyz"):
        label, colour = AXIS_STYLE[key]
        ax.plot(
            t,
            tau[:, i],
            color=colour,
            lw=0.9 if key in axes else 0.6,
            alpha=1.0 if key in axes else 0.6,
            label=f"{label}{' (detector axis)' if key in axes else ''}",
        )
    if thr > 0:
        ax.axhline(thr, color="tab:red", ls="--", lw=1.0, label=f"threshold ±{thr:g} N m")
        ax.axhline(-thr, color="tab:red", ls="--", lw=1.0)
    for c in summary.get("contacts", []):
        ax.axvline(c["t_s"], color="k", lw=0.8, alpha=0.7)
        ax.text(
            c["t_s"],
            0.02,
            f" {c['arm']}",
            transform=ax.get_xaxis_transform(),
            fontsize=7,
            rotation=90,
            va="bottom",
        )
    ax.plot([], [], color="k", lw=0.8, label="detected contact")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("estimated external torque [N m]")
    ax.set_title(f"Torque observer, {_run_title(summary)}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), fontsize=7, ncol=4)
    return _save(fig, path)


def _run_title(s: dict[str, Any]) -> str:
    est = s.get("estimated_incline_deg")
    true = s.get("true_incline_deg")
    parts = [str(s.get("scenario", "run"))]
    if true is not None:
        parts.append(f"true {true:.1f}°")
    if est is not None:
        parts.append(f"estimated {est:.2f}°")
    parts.append("landed" if s.get("landed") else f"not landed ({s.get('reason') or s.get('outcome')})")
    return ", ".join(parts)


def _plane_yz(normal: list[float], point: list[float], x_m: float, y: np.ndarray) -> np.ndarray | None:
    """Up (-z) of the plane's intersection with the vertical plane x = x_m, at east positions y."""
    nx, ny, nz = normal
    if abs(nz) < 1e-6:
        return None  # a vertical plane has no height profile
    z = point[2] - (nx * (x_m - point[0]) + ny * (y - point[1])) / nz
    return np.asarray(-z)


def yz_figure(summary: dict[str, Any], trace: dict[str, Any], path: Path) -> Path:
    plt = pyplot()
    pos = np.asarray(trace["path"]["pos_ned_m"], dtype=float).reshape(-1, 3)
    contacts = np.asarray([c["point_world_m"] for c in summary.get("contacts", [])], dtype=float).reshape(
        -1, 3
    )
    est = trace.get("estimated_plane")
    roof = trace["true_roof"]
    fig, ax = plt.subplots(figsize=(7.0, 5.5), dpi=120)
    ax.plot(pos[:, 1], -pos[:, 2], color="tab:blue", lw=1.0, label="true path (body origin)")
    if len(pos):
        ax.plot(pos[-1, 1], -pos[-1, 2], "o", color="tab:blue", ms=5, label="final position")
    # Slice both planes at the estimate's centroid (else the roof centre): where the vehicle landed.
    x_cut = est["centroid_ned_m"][0] if est else roof["point_ned_m"][0]
    ref = contacts[:, 1] if len(contacts) else np.array([roof["point_ned_m"][1]])
    y = np.linspace(ref.min() - PLANE_HALF_SPAN_M, ref.max() + PLANE_HALF_SPAN_M, 50)
    planes = []
    if roof.get("present"):
        planes.append(("true plane", roof["normal_ned"], roof["point_ned_m"], "k", "-"))
    if est:
        planes.append(("estimated plane", est["normal"], est["centroid_ned_m"], "tab:red", "--"))
    for label, n, p0, colour, ls in planes:
        up = _plane_yz(n, p0, x_cut, y)
        if up is None:
            continue
        ax.plot(y, up, color=colour, ls=ls, lw=1.6, label=label)
        c_up = _plane_yz(n, p0, x_cut, np.array([p0[1]]))
        assert c_up is not None
        ax.plot(p0[1], c_up[0], "x", color=colour, ms=7)
        ax.annotate(
            "",
            xy=(p0[1] + 0.3 * n[1], c_up[0] - 0.3 * n[2]),
            xytext=(p0[1], c_up[0]),
            arrowprops={"arrowstyle": "->", "color": colour, "lw": 1.2},
        )
    if len(contacts):
        ax.scatter(
            contacts[:, 1],
            -contacts[:, 2],
            marker="*",
            s=70,
            color="tab:purple",
            zorder=5,
            label="detected contacts",
        )
    lo = min([*pos[:, 1], *y]) if len(pos) else float(y.min())
    hi = max([*pos[:, 1], *y]) if len(pos) else float(y.max())
    ax.plot([lo - 0.2, hi + 0.2], [0.0, 0.0], color="k", lw=3.0, label="ground")
    ax.plot([], [], "x", color="0.3", label="centroid (arrow: normal)")
    ax.set_aspect("equal")
    ax.set_xlabel("east (y) [m]")
    ax.set_ylabel("up (-z) [m]")
    ax.set_title(f"YZ path at north {x_cut:.2f} m\n{_run_title(summary)}", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=7)
    return _save(fig, path)


def run_figures(run_dir: Path, out_dir: Path | None = None) -> list[Path]:
    summary, trace = load_run(run_dir)
    out = out_dir or run_dir
    out.mkdir(parents=True, exist_ok=True)
    paths = [
        torque_figure(summary, trace, out / "torque_time.png"),
        yz_figure(summary, trace, out / "path_yz.png"),
    ]
    mcap = run_dir / "flight.mcap"
    if mcap.is_file():  # the flight log's 3-D scene, as Foxglove's 3-D panel would show it
        from uamflight.scene_figure import SceneLogError, scene_figure

        try:
            paths.append(scene_figure(mcap, out / "scene_3d.png"))
        except SceneLogError as exc:
            logger.warning("no 3-D scene figure: %s", exc)
    return paths


def incline_scatter(records: list[dict[str, Any]], path: Path) -> Path:
    """The paper's figure: estimated vs true incline per set; black stars mark the truth.

    Below it the error (real - estimated) of the same runs on a zoomed axis: sub-degree errors vanish under
    the stars at the top panel's scale. Runs of a set are spread slightly in x so no symbol hides another.
    """
    plt = pyplot()
    sets = list(dict.fromkeys(r["set"] for r in records))
    colours = plt.get_cmap("tab10" if len(sets) <= 10 else "tab20")
    n_max = max((sum(r["set"] == s for r in records) for s in sets), default=0)
    wide = n_max > len(MARKERS)
    fig, (ax, ae) = plt.subplots(
        2, 1, figsize=(6.5, 7.5), dpi=120, sharex=True, gridspec_kw={"height_ratios": [3, 1.3]}
    )
    truths = sorted({r["true_incline_deg"] for r in records if r.get("true_incline_deg") is not None})
    lim = max([*truths, *(r.get("estimated_incline_deg") or 0.0 for r in records), 1.0]) + 3.0
    ax.plot([0, lim], [0, lim], color="0.7", lw=0.8, zorder=0)
    spread_deg = 0.0 if wide else 0.5
    for si, name in enumerate(sets):
        colour = colours(si % colours.N)
        recs = [r for r in records if r["set"] == name and r.get("estimated_incline_deg") is not None]
        for i, r in enumerate(recs):
            x = r["true_incline_deg"] + spread_deg * (i - (len(recs) - 1) / 2)
            style = {
                "color": colour,
                "marker": "o" if wide else MARKERS[i],
                "s": 20 if wide else 45,
                "edgecolors": "k" if not r.get("landed") else "none",
                "linewidths": 1.2,
                "alpha": 0.85,
                "zorder": 3,
            }
            ax.scatter(x, r["estimated_incline_deg"], **style)
            ae.scatter(x, r["incline_error_deg"], **style)
        ax.scatter([], [], color=colour, marker="s", label=f"set {name}")
    if not wide:
        for i in range(n_max):
            ax.scatter([], [], color="0.5", marker=MARKERS[i], label=f"exp. {i + 1}")
    ax.scatter(truths, truths, marker="*", color="k", s=40 if wide else 110, zorder=2, label="ground truth")
    ax.scatter([], [], facecolors="none", edgecolors="k", label="not landed (outlined)")
    ax.set_xlim(-1, lim)
    ax.set_ylim(-1, lim)
    ax.set_ylabel("estimated incline [deg]")
    ax.set_title("Estimated incline vs ground truth")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize=7)
    ae.axhline(0.0, color="k", lw=0.8)
    errs = [abs(r["incline_error_deg"]) for r in records if r.get("incline_error_deg") is not None]
    span = max([*errs, 0.25]) * 1.3
    ae.set_ylim(-span, span)
    ae.set_xlabel("true incline [deg]")
    ae.set_ylabel("real - estimated [deg]")
    ae.grid(True, alpha=0.3)
    return _save(fig, path)


def error_figure(records: list[dict[str, Any]], path: Path) -> Path:
    """Error (real - estimated) against the true incline and the roof heading: where the estimate degrades."""
    plt = pyplot()
    recs = [r for r in records if r.get("incline_error_deg") is not None]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10.0, 4.0), dpi=120, sharey=True)
    for ax, key, label in (
        (a1, "true_incline_deg", "true incline [deg]"),
        (a2, "true_roof_heading_deg", "true roof heading [deg]"),
    ):
        pts = [
            (r[key], r["incline_error_deg"], bool(r.get("landed"))) for r in recs if r.get(key) is not None
        ]
        for landed, colour, lab in ((True, "tab:blue", "landed"), (False, "tab:red", "not landed")):
            sel = [(x, e) for x, e, ok in pts if ok == landed]
            if sel:
                ax.scatter(*zip(*sel, strict=True), s=18, color=colour, label=lab)
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set_xlabel(label)
        ax.grid(True, alpha=0.3)
    a1.set_ylabel("error real - estimated [deg]")
    if a1.get_legend_handles_labels()[0]:
        a1.legend(fontsize=8)
    fig.suptitle("Incline estimation error")
    return _save(fig, path)


def sensing_figure(records: list[dict[str, Any]], path: Path) -> Path | None:
    """Per detection channel: the latency from the first true touch, and the roof's force at detection
    (issue #18). None when no run recorded a true contact."""
    contacts = [
        c for r in records for c in r.get("contacts") or [] if c.get("detection_latency_s") is not None
    ]
    if not contacts:
        return None
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10.0, 4.0), dpi=120)
    colours = {"load": "tab:green", "torque": "tab:blue", "blocked": "tab:orange"}
    lat_max = max(c["detection_latency_s"] for c in contacts)
    bins = np.linspace(0.0, max(0.5, lat_max), 26)
    for ch, colour in colours.items():
        cs = [c for c in contacts if c.get("method") == ch]
        if not cs:
            continue
        lat = [c["detection_latency_s"] for c in cs]
        a1.hist(
            lat, bins=bins, color=colour, alpha=0.6, label=f"{ch} ({len(cs)}, median {np.median(lat):.2f} s)"
        )
        pts = [
            (c["detection_latency_s"], c["force_at_detection_n"])
            for c in cs
            if c.get("force_at_detection_n") is not None
        ]
        if pts:
            a2.scatter(*zip(*pts, strict=True), s=14, color=colour, alpha=0.7, label=ch)
    a1.set_xlabel("latency from the first true touch [s]")
    a1.set_ylabel("contacts")
    a1.legend(fontsize=8)
    a2.set_xlabel("latency from the first true touch [s]")
    a2.set_ylabel("roof force on the arm at detection [N]")
    if a2.get_legend_handles_labels()[0]:
        a2.legend(fontsize=8)
    for ax in (a1, a2):
        ax.grid(True, alpha=0.3)
    fig.suptitle("Feeling the roof: how soon and how hard, per detection channel")
    return _save(fig, path)


def campaign_figures(records: list[dict[str, Any]], out_dir: Path) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    figs = [
        incline_scatter(records, out_dir / "incline_scatter.png"),
        error_figure(records, out_dir / "error.png"),
    ]
    sensing = sensing_figure(records, out_dir / "sensing.png")
    return figs if sensing is None else [*figs, sensing]


def _save(fig: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
