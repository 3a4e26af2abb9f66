"""Tables and plots of the fidelity benchmark's results (``fidelity/results.md`` and PNGs).

A *row* is one variant of one case: ``{"case": id, "style", "yaw", "pitch", "strokes",
"variant", **metrics}`` with the metrics of :func:`hairgraph.fidelity.evaluate.score` plus
``seconds`` and ``peak_mb``; ``strokes`` is the traced stroke count, or ``"auto"`` for a case
with automatic strokes (kept out of the means per variant, shown beside the traced counts).
Everything here is a pure function of the rows but the plots.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

#: Variants in the order of the issue: (a) baseline ... (d) the full pipeline.
VARIANTS = ("baseline", "structure", "deformed", "full")
VARIANT_DOC = {
    "baseline": "(a) single nearest example, as is",
    "structure": "(b) Retrieve + Combine + Grow + Cut",
    "deformed": "(c) (b) + Deform2D",
    "full": "(d) (c) + HelixFit + Skin + trim",
}
#: metric -> (column title, True when higher is better).
METRICS = {
    "orientation_deg": ("orient. err. °", False),
    "silhouette_iou": ("sil. IoU", True),
    "depth_accuracy_pct": ("depth acc. %", True),
    "depth_common_pct": ("depth acc. on common pairs %", True),
    "occupancy_iou": ("3D occ. IoU", True),
    **{f"{kind}_{t}": (f"{letter}@{t} mm %", True)
       for t in ("2", "5", "10")
       for kind, letter in (("precision", "P"), ("recall", "R"), ("fscore", "F"))},
    "chamfer_mm": ("chamfer mm", False),
    "seconds": ("s", False),
    "peak_mb": ("peak MB", False),
}


def flat(row: dict) -> dict:
    """``row`` with the per-threshold strand-point scores as ``precision_2`` ...
    ``recall_5`` ... ``fscore_10``."""
    out = {k: v for k, v in row.items() if not isinstance(v, dict)}
    for kind in ("precision", "recall", "fscore"):
        for t, v in row.get(f"{kind}_pct", {}).items():
            out[f"{kind}_{t}"] = v
    return out


def _mean(values: Sequence[float]) -> float:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return sum(finite) / len(finite) if finite else float("nan")


def means(rows: list[dict], by: str = "variant") -> dict:
    """{key: {metric: mean}} over ``rows`` grouped by the field ``by`` (NaNs skipped)."""
    groups: dict = {}
    for row in map(flat, rows):
        groups.setdefault(row[by], []).append(row)
    return {key: {m: _mean([r.get(m) for r in group]) for m in METRICS}
            for key, group in groups.items()}


def winners(per_variant: dict) -> dict:
    """{metric: variant with the best mean} (lower or higher is better per :data:`METRICS`)."""
    out = {}
    for metric, (_, higher) in METRICS.items():
        scored = [(v[metric], k) for k, v in per_variant.items() if math.isfinite(v[metric])]
        if scored:
            out[metric] = (max if higher else min)(scored)[1]
    return out


def _fmt(value) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    if isinstance(value, float):
        return f"{value:.3f}" if abs(value) < 1.5 else f"{value:.1f}"
    return str(value)


def table(rows_by_key: dict, first: str) -> list[str]:
    """Markdown lines: one row per key of ``rows_by_key`` ({key: {metric: value}})."""
    head = [first] + [title for title, _ in METRICS.values()]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key, values in rows_by_key.items():
        lines.append("| " + " | ".join([str(key)] + [_fmt(values.get(m)) for m in METRICS])
                     + " |")
    return lines


def traced(rows: list[dict]) -> list[dict]:
    """The rows of cases with traced strokes (not ``"auto"``)."""
    return [r for r in rows if r["strokes"] != "auto"]


def stroke_order(key) -> tuple:
    """Sort key of stroke counts: the numbers, then ``"auto"``."""
    return (isinstance(key, str), key if not isinstance(key, str) else 0)


def markdown(rows: list[dict], title: str, notes: Sequence[str] = ()) -> str:
    """``results.md``: means per variant over the traced-stroke cases (and the winner of each
    metric), the full pipeline per stroke count (automatic strokes beside them) and per yaw,
    then every case."""
    all_rows, rows = rows, traced(rows)
    per_variant = {v: m for v, m in means(rows).items()}
    per_variant = {v: per_variant[v] for v in VARIANTS if v in per_variant}
    win = winners(per_variant)
    lines = [f"# {title}", "", *notes, "", "## Means per variant", ""]
    lines += table({f"{v} {VARIANT_DOC[v]}": m for v, m in per_variant.items()}, "variant")
    lines += ["", "Best mean per metric: " + ", ".join(
        f"{METRICS[m][0]}: **{v}**" for m, v in win.items()), ""]
    for by, label, source in (("strokes", "strokes", all_rows), ("yaw", "yaw °", rows)):
        grouped = means([r for r in source if r["variant"] == "full"], by)
        lines += [f"## Full pipeline per {label}", ""]
        lines += table({k: grouped[k] for k in sorted(grouped, key=stroke_order)}, label)
        lines += [""]
    lines += ["## Every case", ""]
    lines += table({f"{r['case']} {r['variant']}": flat(r) for r in all_rows}, "case") + [""]
    return "\n".join(lines)


def plots(rows: list[dict], folder: Path) -> list[Path]:
    """PNG plots in ``folder``: every metric's mean per variant, and the full pipeline's
    per stroke count and per yaw. Returns the files."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    shown = [m for m in METRICS if m not in ("seconds", "peak_mb")]
    files = []
    all_rows, rows = rows, traced(rows)
    per_variant = means(rows)
    fig, axes = _grid(plt, len(shown))
    for ax, metric in zip(axes, shown, strict=True):
        names = [v for v in VARIANTS if v in per_variant]
        ax.bar(names, [per_variant[v][metric] for v in names], color="#8a5a3c")
        ax.set_title(METRICS[metric][0], fontsize=10)
        ax.tick_params(axis="x", labelrotation=30, labelsize=8)
    files.append(_save(fig, folder / "per_variant.png"))
    for by, source in (("strokes", all_rows), ("yaw", rows)):
        fig, axes = _grid(plt, len(shown))
        for variant in VARIANTS:
            grouped = means([r for r in source if r["variant"] == variant], by)
            keys = sorted(grouped, key=stroke_order)
            for ax, metric in zip(axes, shown, strict=True):
                ax.plot([str(k) for k in keys], [grouped[k][metric] for k in keys],
                        marker="o", label=variant)
                ax.set_title(METRICS[metric][0], fontsize=10)
                ax.set_xlabel(by)
        axes[0].legend(fontsize=8)
        files.append(_save(fig, folder / f"per_{by}.png"))
    plt.close("all")
    return files


def _grid(plt, count: int, columns: int = 5):
    """A figure with ``count`` subplots in rows of ``columns`` (the spare cells hidden)."""
    rows = -(-count // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(3.4 * columns, 3 * rows))
    for ax in axes.flat[count:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:count])


def _save(fig, path: Path) -> Path:
    import io

    from hairgraph.atomic import atomic_write_bytes

    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    atomic_write_bytes(path, buf.getvalue())
    return path
