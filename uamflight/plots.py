"""The paper's figures (matplotlib, extra `plot`). Never imported on the drone."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from uamflight.config import ARM_SIDES, VehicleConfig
from uamflight.model.arm import workspace
from uamflight.model.frames import FloatArray


def pyplot() -> Any:
    """matplotlib.pyplot on the Agg backend (no display; files only)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _shift_any(m: np.ndarray, op: str) -> np.ndarray:
    p = np.pad(m, 1, constant_values=(op == "all"))
    views = [
        p[1 + di : p.shape[0] - 1 + di, 1 + dj : p.shape[1] - 1 + dj]
        for di in (-1, 0, 1)
        for dj in (-1, 0, 1)
    ]
    out: np.ndarray = np.logical_or.reduce(views) if op == "any" else np.logical_and.reduce(views)
    return out


def _closing(m: np.ndarray, steps: int = 2) -> np.ndarray:
    """Morphological closing: fills the sampling gaps so the outline follows the region, not the dots."""
    for _ in range(steps):
        m = _shift_any(m, "any")
    for _ in range(steps):
        m = _shift_any(m, "all")
    return m.astype(float)


def _outline(ax, a: FloatArray, b: FloatArray, cell_m: float = 0.01) -> None:  # type: ignore[no-untyped-def]
    """Blue outline of a 2-D point cloud: the 0.5 contour of its occupancy grid."""
    pad = 3 * cell_m
    ea = np.arange(a.min() - pad, a.max() + pad + cell_m, cell_m)
    eb = np.arange(b.min() - pad, b.max() + pad + cell_m, cell_m)
    H, _, _ = np.histogram2d(a, b, bins=(ea, eb))
    occ = _closing(H > 0)
    ca = 0.5 * (ea[1:] + ea[:-1])
    cb = 0.5 * (eb[1:] + eb[:-1])
    ax.contour(ca, cb, occ.T, levels=[0.5], colors="tab:blue", linewidths=1.5)


def workspace_figures(vehicle: VehicleConfig, out_dir: Path, n: int = 200_000) -> list[Path]:
    """Write the YZ (pivot plane, 360 deg) and XZ (out-of-plane reach) workspace figures."""
    plt = pyplot()
    from matplotlib.patches import Rectangle

    out_dir.mkdir(parents=True, exist_ok=True)
    pts = np.vstack([workspace(vehicle.arms[s], n // 2, seed=i) for i, s in enumerate(ARM_SIDES)])
    up = -pts[:, 2]  # FRD z is down; figures show up as up
    body = vehicle.body
    rotor_d_m = 0.229  # 9-inch propellers (paper Table I)
    paths = []
    views = (
        (
            "workspace_yz.png",
            pts[:, 1],
            "body y (right) [m]",
            body.width_m,
            [r.position_body_m[1] for r in vehicle.rotors],
        ),
        (
            "workspace_xz.png",
            pts[:, 0],
            "body x (forward) [m]",
            body.length_m,
            [r.position_body_m[0] for r in vehicle.rotors],
        ),
    )
    for name, horiz, label, body_len, rotor_pos in views:
        fig, ax = plt.subplots(figsize=(6.0, 6.0), dpi=120)
        ax.scatter(
            horiz[::10], up[::10], s=1.0, c="0.55", alpha=0.6, linewidths=0, label="sampled end-effector"
        )
        _outline(ax, horiz, up)
        ax.add_patch(
            Rectangle((-body_len / 2, -body.height_m / 2), body_len, body.height_m, color="k", alpha=0.8)
        )
        for c in sorted(set(round(p, 4) for p in rotor_pos)):
            ax.plot(
                [c - rotor_d_m / 2, c + rotor_d_m / 2], [body.height_m / 2 + 0.02] * 2, color="tab:red", lw=3
            )
        ax.plot([], [], color="tab:blue", label="workspace outline")
        ax.plot([], [], color="tab:red", lw=3, label="rotor discs (to scale)")
        ax.set_aspect("equal")
        ax.set_xlabel(label)
        ax.set_ylabel("up (-z) [m]")
        plane = "YZ plane (pivot plane, both arms)" if "yz" in name else "XZ plane (out-of-plane reach)"
        ax.set_title(f"Workspace, {plane}")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
        path = out_dir / name
        fig.tight_layout()
        fig.savefig(path)
        plt.close(fig)
        paths.append(path)
    return paths
