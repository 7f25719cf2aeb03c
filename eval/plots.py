"""Box plots of the benchmark report (matplotlib, headless Agg backend)."""

from __future__ import annotations

from pathlib import Path

from eval.report import POLICY_ORDER, _order, _values, pooled


def _pyplot():
    try:
        import matplotlib
    except ImportError as e:  # pragma: no cover - the report needs it
        raise ImportError('box plots need matplotlib: pip install matplotlib') from e
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_study(recs: list[dict], study: str, out_dir: Path,
               metric: str = "mission_time") -> Path | None:
    """``<study>_<metric>.png``: boxes by team size, grouped by policy, a panel per fault count.

    Cells that differ in keys other than team size and faults are pooled.
    """
    policies = sorted({r["policy"] for r in recs if r["study"] == study},
                      key=lambda p: _order(p, POLICY_ORDER))
    sizes, faults = _values(recs, study, "n_robots"), _values(recs, study, "n_faults")
    if not policies or not any(pooled(recs, study, p, metric) for p in policies):
        return None
    plt = _pyplot()
    from matplotlib.patches import Patch

    palette = plt.get_cmap("tab10").colors
    # a policy keeps its colour across studies
    unknown = sorted({r["policy"] for r in recs} - set(POLICY_ORDER))
    colors = {p: palette[(POLICY_ORDER.index(p) if p in POLICY_ORDER
                          else len(POLICY_ORDER) + unknown.index(p)) % len(palette)]
              for p in policies}
    fig, axes = plt.subplots(1, len(faults), figsize=(4.5 * len(faults), 4), squeeze=False,
                             sharey=True)
    width = 0.8 / len(policies)
    for ax, f in zip(axes[0], faults, strict=True):
        for k, p in enumerate(policies):
            data = [(i, pooled(recs, study, p, metric, n_faults=f, n_robots=n))
                    for i, n in enumerate(sizes)]
            data = [(i, d) for i, d in data if d]
            if not data:
                continue
            box = ax.boxplot([d for _, d in data], widths=width * 0.9, patch_artist=True,
                             positions=[i - 0.4 + width * (k + 0.5) for i, _ in data],
                             manage_ticks=False, medianprops={"color": "black"})
            for patch in box["boxes"]:
                patch.set_facecolor(colors[p])
        ax.set_xticks(range(len(sizes)), [str(n) for n in sizes])
        ax.set_xlim(-0.6, len(sizes) - 0.4)
        ax.set_xlabel("team size N")
        ax.set_title(study if faults == [0] else f"{study}: {f} fault{'s' if f != 1 else ''}")
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel(f"{metric.replace('_', ' ')} (s)")
    axes[0][-1].legend(handles=[Patch(facecolor=colors[p], label=p) for p in policies],
                       loc="best")
    fig.tight_layout()
    path = Path(out_dir) / f"{study}_{metric}.png"
    fig.savefig(path, dpi=100, metadata={"Software": None})
    plt.close(fig)
    return path


# -- header, errors, csv ----------------------------------------------------------------------
