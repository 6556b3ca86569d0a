"""Success tables (with 95 % Wilson intervals) by category, height, distance and terrain."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hlc.evaluation.stats import wilson_interval
from hlc.io import atomic_write_bytes, atomic_write_json

#: Table-height bins in [m] of the success-vs-height table and plot.
HEIGHT_BINS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6)
FAILURES = ("dropped", "fallen", "unsettled", "invalid_spawn", "timeout")


def _height_bin(h: float) -> str:
    i = int(np.clip(np.searchsorted(HEIGHT_BINS, h, side="right") - 1, 0, len(HEIGHT_BINS) - 2))
    return f"{HEIGHT_BINS[i]:.1f}-{HEIGHT_BINS[i + 1]:.1f}"


def breakdown(records: Sequence[dict], key: str) -> list[dict]:
    """Rows of success statistics of ``records`` grouped by ``key``.

    ``key`` is a record field, or ``"height_bin"`` (the table height binned by
    :data:`HEIGHT_BINS`). Each row: value, n, successes, success rate and its 95 % interval,
    lifted-and-held rate, failure rate and the count of each failure outcome.
    """
    groups: dict[str, list[dict]] = {}
    for r in records:
        value = _height_bin(r["table_height"]) if key == "height_bin" else r[key]
        if isinstance(value, float):
            value = f"{value:.2f}"
        groups.setdefault(str(value), []).append(r)
    rows = []
    for value in sorted(groups):
        rs = groups[value]
        n = len(rs)
        s = sum(bool(r["success"]) for r in rs)
        lo, hi = wilson_interval(s, n)
        row = {
            key: value,
            "n": n,
            "successes": s,
            "success_rate": s / n,
            "ci95": [lo, hi],
            "lifted_rate": sum(bool(r["lifted"]) for r in rs) / n,
            "failure_rate": 1.0 - s / n,
        }
        row |= {f"fail_{f}": sum(r["outcome"] == f for r in rs) for f in FAILURES}
        rows.append(row)
    return rows


def _markdown(title: str, key: str, rows: list[dict]) -> str:
    head = f"| {key} | n | success % (95% CI) | lifted+held % | " + " | ".join(FAILURES) + " |"
    sep = "|" + "---|" * (4 + len(FAILURES))
    lines = [f"### {title}", "", head, sep]
    for r in rows:
        lo, hi = r["ci95"]
        fails = " | ".join(str(r[f"fail_{f}"]) for f in FAILURES)
        lines.append(
            f"| {r[key]} | {r['n']} | {100 * r['success_rate']:.1f} ({100 * lo:.1f}-{100 * hi:.1f})"
            f" | {100 * r['lifted_rate']:.1f} | {fails} |"
        )
    return "\n".join(lines) + "\n"


#: the per-episode diagnostics the failure-mode table summarizes (median per outcome),
#: with their column titles
DIAGNOSTICS = (
    ("closest_gripper_m", "closest gripper-object [m]"),
    ("max_displacement_m", "object moved [m]"),
    ("ee_target_error_m", "EE from its target [m]"),
    ("base_command_saturated", "base command saturated"),
    ("yaw_flips_per_step", "yaw flips per step"),
    ("forward_tracking", "achieved / commanded v_x"),
    ("yaw_tracking", "achieved / commanded yaw rate"),
    ("lowlevel_failures", "QP/IK failure ticks"),
    ("fallback_switches", "fallback switches"),
)


def failure_modes(records: Sequence[dict]) -> list[dict]:
    """Per outcome: the episodes' count and the median of each of :data:`DIAGNOSTICS`.

    Why episodes end as they do: how close the gripper got, how far the object moved,
    how well the low level followed the commands (an episode lacking a field, e.g. one
    recorded before it existed, is left out of that median; None when none has it).
    """
    groups: dict[str, list[dict]] = {}
    for r in records:
        groups.setdefault(r["outcome"], []).append(r)
    rows = []
    for outcome in sorted(groups, key=lambda o: (o != "success", o)):
        rs = groups[outcome]
        row: dict = {"outcome": outcome, "n": len(rs)}
        for key, _ in DIAGNOSTICS:
            values = [r[key] for r in rs if r.get(key) is not None]
            row[key] = float(np.median(values)) if values else None
        rows.append(row)
    return rows


def _failure_markdown(rows: list[dict]) -> str:
    head = "| outcome | n | " + " | ".join(title for _, title in DIAGNOSTICS) + " |"
    lines = [
        "### Failure modes (medians per outcome)",
        "",
        head,
        "|" + "---|" * (2 + len(DIAGNOSTICS)),
    ]
    for r in rows:
        cells = ["-" if r[k] is None else f"{r[k]:.3g}" for k, _ in DIAGNOSTICS]
        lines.append(f"| {r['outcome']} | {r['n']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


TABLES = (
    ("Success by object category", "category"),
    ("Success by table height [m]", "height_bin"),
    ("Success by start distance [m]", "start_distance"),
    ("Success and failures by terrain", "terrain"),
)


def write_report(
    records: Sequence[dict], out_dir: str | Path, header: dict, name: str = "eval"
) -> dict:
    """Write ``<name>.json``, ``<name>.md`` and ``<name>_height.png`` into ``out_dir``.

    Args:
        records: one dict per episode (``LocoManipEnv.last_episodes`` entries).
        out_dir: output folder (created).
        header: what produced the records (command, checkpoint, backend, machine...),
            written at the top of both files.
        name: file stem.

    Returns:
        The JSON document.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    n = len(records)
    s = sum(bool(r["success"]) for r in records)
    overall = {"n": n, "successes": s, "success_rate": s / n if n else 0.0}
    overall["ci95"] = list(wilson_interval(s, n))
    overall["lifted_rate"] = sum(bool(r["lifted"]) for r in records) / n if n else 0.0
    # the score without the success hold (the object's first 0.1 m, as scored before)
    first = sum(bool(r.get("success_first_crossing", r["success"])) for r in records)
    overall["success_first_crossing_rate"] = first / n if n else 0.0
    overall["success_first_crossing_ci95"] = list(wilson_interval(first, n))
    tables = {key: breakdown(records, key) for _, key in TABLES}
    modes = failure_modes(records)
    doc = {
        "header": header,
        "overall": overall,
        "tables": tables,
        "failure_modes": modes,
        "episodes": list(records),
    }
    atomic_write_json(out / f"{name}.json", doc)
    md = [f"# {header.get('title', 'Evaluation')}", ""]
    md += [f"- {k}: `{v}`" for k, v in header.items() if k != "title"]
    lo, hi = overall["ci95"]
    md += [
        "",
        f"Overall success: {100 * overall['success_rate']:.1f} % ({100 * lo:.1f}-{100 * hi:.1f}, "
        f"n = {n}); lifted and held: {100 * overall['lifted_rate']:.1f} %",
        "",
        "Scored at the first crossing of the displacement threshold instead (the earlier "
        "definition, without the object still on its support or held 1 s later): "
        f"{100 * overall['success_first_crossing_rate']:.1f} % "
        f"({100 * overall['success_first_crossing_ci95'][0]:.1f}-"
        f"{100 * overall['success_first_crossing_ci95'][1]:.1f})",
        "",
    ]
    for title, key in TABLES:
        md.append(_markdown(title, key, tables[key]))
    md.append(_failure_markdown(modes))
    atomic_write_bytes(out / f"{name}.md", "\n".join(md).encode())
    _plot_height(tables["height_bin"], out / f"{name}_height.png", header.get("title", ""))
    return doc


def _plot_height(rows: list[dict], path: Path, title: str) -> None:
    plot_success_bars(
        [r["height_bin"] for r in rows],
        [r["success_rate"] for r in rows],
        [r["ci95"] for r in rows],
        path,
        title or "Success vs. table height",
        xlabel="table height [m]",
    )


def plot_success_bars(
    labels: Sequence[str],
    rates: Sequence[float],
    intervals: Sequence[Sequence[float]],
    path: Path,
    title: str,
    xlabel: str = "",
    marks: Sequence[float] | None = None,
    mark_label: str = "",
) -> None:
    """Write a PNG bar chart of success rates in [0, 1] with their 95 % intervals.

    ``marks``: a second rate per bar, drawn as a dash (e.g. another scoring of the same
    episodes), named ``mark_label`` in the legend.
    """
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.2), dpi=100)
    x = np.arange(len(labels))
    rate = 100 * np.asarray(rates, dtype=float)
    ci = 100 * np.asarray(intervals, dtype=float).reshape(-1, 2)
    ax.bar(x, rate, color="#4477aa", label="success" if marks is not None else None)
    ax.errorbar(x, rate, yerr=[rate - ci[:, 0], ci[:, 1] - rate], fmt="none", ecolor="k", capsize=3)
    if marks is not None:
        ax.scatter(x, 100 * np.asarray(marks), marker="_", s=400, color="#cc6677", label=mark_label)
        ax.legend(fontsize=8, loc="upper right")
    ax.set_xticks(x, list(labels))
    if xlabel:
        ax.set_xlabel(xlabel)
    ax.set_ylabel("success [%]")
    ax.set_ylim(0, 100)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
