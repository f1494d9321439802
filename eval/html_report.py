"""report.html: one self-contained, offline page (tables, figures as inline PNGs, what reproduces it).

Nothing is fetched when it is opened: the figures are matplotlib PNGs in data: URIs and the page
has no external script or style. A few lines of inline script mark, on <body>, how many figures
decoded (data-figures-ok="k/n"), which the rendering test reads from a real headless browser.
"""

from __future__ import annotations

import base64
import html
from pathlib import Path
from typing import Any

from locobench.eval import plots
from locobench.eval.report import code_table, contact_tables, family_tables, scenario_tables
from locobench.eval.run_info import read_runs

STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1440px; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: left; }
th { background: #f3f3f3; }
figure { display: block; margin: 1em 0; }
figure img { max-width: 100%; }
code, pre { background: #f6f6f6; }
pre { padding: 0.5em; overflow-x: auto; font-size: 0.8em; }
"""
CHECK_SCRIPT = """
window.addEventListener("load", function () {
  var figures = document.querySelectorAll("img.figure");
  var ok = 0;
  figures.forEach(function (img) { if (img.complete && img.naturalWidth > 0) { ok += 1; } });
  document.body.setAttribute("data-figures-ok", ok + "/" + figures.length);
});
"""


def _table(title: str, header: list[str], body: list[list[str]]) -> str:
    head = "".join(f"<th>{html.escape(h.strip('`'))}</th>" for h in header)
    rows = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in body)
    return f"<h3>{html.escape(title)}</h3><table><tr>{head}</tr>{rows}</table>"


def _figure(png: bytes | None, caption: str) -> str:
    if png is None:
        return ""
    data = base64.b64encode(png).decode("ascii")
    return (f'<figure><img class="figure" alt="{html.escape(caption)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def _reproduce(out_dir: Path, records: list[dict[str, Any]]) -> str:
    runs = read_runs(out_dir)
    seeds = sorted({int(r["seed"]) for r in records})
    parts = ["<h2>What reproduces this</h2>",
             f"<p>{len(records)} episodes, seeds {html.escape(_ranges(seeds))}, from "
             f"<code>{html.escape(str(out_dir / 'results.jsonl'))}</code>. "
             "<code>locobench report DIR</code> writes this page again from it.</p>"]
    for run in runs:
        libs = ", ".join(f"{k} {v}" for k, v in (run.get("libraries") or {}).items() if v)
        machine = run.get("machine") or {}
        text = (f"{run.get('command', '?')}\n"
                f"started {run.get('started_utc')}, locobench {run.get('locobench_commit')} "
                f"(version {run.get('locobench_version')}), Python {run.get('python')}\n{libs}\n"
                f"{machine.get('cpu')}, {machine.get('cores')} cores, {machine.get('platform')}")
        parts.append(f"<pre>{html.escape(text)}</pre>")
    if not runs:
        parts.append("<p>No run.json in this directory: the commands that made these results are not known.</p>")
    return "".join(parts)


def _ranges(values: list[int]) -> str:
    if not values:
        return "none"
    out, start, prev = [], values[0], values[0]
    for v in values[1:] + [None]:
        if v is not None and v == prev + 1:
            prev = v
            continue
        out.append(f"{start}" if start == prev else f"{start}–{prev}")
        if v is not None:
            start = prev = v
    return ", ".join(out)


def report_figures(records: list[dict[str, Any]], families: list[dict[str, Any]], robot: str,
                   colors: dict[str, str]) -> list[tuple[Any, str]]:
    """(matplotlib figure or None, caption) of every figure of one robot, in page order."""
    return [
        (plots.push_envelope(families, robot, colors), f"{robot}: push threshold by direction"),
        (plots.speed_envelope(families, robot, colors), f"{robot}: speed envelope"),
        (plots.terrain_ladders(families, robot, colors), f"{robot}: terrain ladders"),
        (plots.mismatch_curves(families, robot, colors), f"{robot}: model mismatch"),
        (plots.cost_of_transport(records, robot, colors), f"{robot}: cost of transport against speed"),
        (plots.timing_cdfs(records, robot, colors, "act_ms"), f"{robot}: act() time CDF"),
        (plots.timing_cdfs(records, robot, colors, "solve_ms"), f"{robot}: solve time CDF"),
    ]


def write_html(out_dir: Path, records: list[dict[str, Any]], rows: list[dict[str, Any]],
               families: list[dict[str, Any]], comparisons: list[dict[str, Any]] | None = None) -> Path:
    robots = list(dict.fromkeys(r["robot"] for r in records))
    colors = plots.row_colors([*records, *families])
    body = ["<h1>locobench results</h1>",
            "<p>Success cells: success % [95 % Wilson interval] n=episodes, the achieved forward speed and the "
            "cycle-averaged velocity error (RMS, m/s). Family cells: the level at which the success probability, "
            "fitted over every level run, crosses 80 %, with its 95 % profile-likelihood interval (figures: error "
            "bars and bands). Each row says what the controller read of the terrain: <em>map</em> or "
            "<em>blind</em>; a controller has one colour in every figure, and its variants a line style (blind: "
            "dashed, realtime: dotted) or a hatch.</p>"]
    if comparisons:
        from locobench.eval.comparisons import markdown as comparison_markdown

        body.append("<h2>Paired comparisons</h2>" + _markdown_as_table(comparison_markdown(comparisons)))
    for robot in robots:  # every table first ...
        body.append(f"<h2>{html.escape(robot)}: tables</h2>")
        body += [_table(*t) for t in family_tables([f for f in families if f["robot"] == robot])]
        body += [_table(*t) for t in scenario_tables([r for r in rows if r["robot"] == robot])]
        body += [_table(*t) for t in contact_tables([r for r in records if r["robot"] == robot])]
    body.append(_table(*code_table(records)))
    for robot in robots:  # ... then the figures
        body.append(f"<h2>{html.escape(robot)}: figures</h2>")
        body += [_figure(plots.png(fig), caption) for fig, caption in report_figures(records, families, robot, colors)]
    body.append(_reproduce(out_dir, records))
    page = (f"<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>locobench report</title>"
            f"<style>{STYLE}</style><script>{CHECK_SCRIPT}</script></head><body>{''.join(body)}</body></html>\n")
    path = out_dir / "report.html"
    path.write_text(page)
    return path


def _markdown_as_table(text: str) -> str:
    """The comparison markdown (a paragraph and a pipe table) as HTML."""
    lines = [ln for ln in text.splitlines() if ln.strip()]
    rows = [[c.strip() for c in ln.strip("|").split("|")] for ln in lines if ln.startswith("|")]
    intro = " ".join(ln for ln in lines if not ln.startswith("|"))
    header, body = rows[0], [r for r in rows[2:]]
    return f"<p>{html.escape(intro)}</p>" + _table("", header, body).replace("<h3></h3>", "")
