"""PNG figures of a campaign summary (matplotlib, Agg backend)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .pod import PodFit

#: Hit/miss markers are drawn this far off 0 and 1 (in POD) so that they stay visible.
MARKER_OFFSET = 0.02


def write_plots(summary: dict, records: list[dict], directory) -> list[Path]:
    """POD curves (one per group) and the points' relative errors; returns the files.

    A damage-map summary: found against true damages
    (:func:`.map_summary.write_map_plots`) and the points' relative errors.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory = Path(directory)
    written = []
    if summary.get("kind") == "map":
        from .map_summary import write_map_plots
        written += write_map_plots(summary, directory)
    for name, fit in summary.get("pod", {}).items():
        if not fit.get("sizes"):
            continue
        fig, ax = plt.subplots(figsize=(6, 4))
        sizes, hits = np.array(fit["sizes"]), np.array(fit["hits"], dtype=float)
        ax.plot(sizes, hits * (1 - 2 * MARKER_OFFSET) + MARKER_OFFSET, "k|", alpha=0.5,
                label="hit / miss")
        if fit.get("status") == "ok":
            curve = PodFit(**{k: fit[k] for k in PodFit.__dataclass_fields__})
            grid = np.linspace(max(sizes.min(), 1e-4), sizes.max(), 200)
            ax.plot(grid, curve.pod(grid), label=f"POD ({fit['link']})")
            ax.plot(grid, curve.pod_lower(grid), "--", label="95 % lower bound (Wald)")
            for value, style, label in ((fit["a90"], ":", "a90"),
                                        (fit["a90_95"], "-.", "a90/95")):
                if value is not None and np.isfinite(value):
                    ax.axvline(value, ls=style, color="grey", label=f"{label} = {value:.3g}")
        ax.axhline(0.9, color="grey", lw=0.5)
        ax.set(xlabel="damage level (stiffness loss)", ylabel="probability of detection",
               title=f"POD, {name.replace('_', ' ')}: {fit.get('status')}", ylim=(-0.05, 1.05))
        ax.legend(fontsize=7, loc="lower right")
        path = directory / f"pod_{name}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    errors = [(p["b"], p["relative_error"], p["covered"]) for r in records for p in r["points"]
              if p.get("relative_error") is not None]
    if errors:
        b, err, covered = (np.array(v) for v in zip(*errors, strict=True))
        fig, (left, right) = plt.subplots(1, 2, figsize=(9, 3.6))
        left.hist(err * 100, bins=40)
        left.set(xlabel="(a measured - a predicted) / |a predicted|  [%]", ylabel="points")
        right.scatter(b[covered], err[covered] * 100, s=6, label="interval covers")
        right.scatter(b[~covered], err[~covered] * 100, s=6, color="red",
                      label="interval misses")
        right.set(xlabel="b", ylabel="relative error [%]")
        right.legend(fontsize=7)
        fig.tight_layout()
        path = directory / "point_errors.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written
