"""`locobench report --strict`: refuse a results directory whose rows cannot be traced to one code.

A table is a claim about code: every row's episodes must name the code that ran them (commit,
hashes of the episode's source, robot model and policy file), all of one row's episodes the same
code, committed, and the code the checkout has now (else the row describes a controller that has
since changed). Every family cell must have its threshold interval, and the rows of a cell the same
base seeds, so that they are paired.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable
from typing import Any

from locobench.eval.benchmark import Planned, family_results
from locobench.eval.code_identity import CodeIdentity
from locobench.eval.report import report_records, row_name

MAX_LISTED = 10


def _key(c: CodeIdentity) -> tuple[str, str, str]:
    return (c.source, c.model, c.policy)


def audit(records: list[dict[str, Any]], planned: list[Planned],
          current: Callable[[str, str], CodeIdentity]) -> list[str]:
    """Every reason the directory fails --strict (empty: it passes). `current(robot, controller)` is
    the identity of the checkout's code for a row (eval/provenance.code_identity)."""
    problems: list[str] = []
    used = report_records(records)
    rows: dict[tuple[str, str, str, str], list[CodeIdentity]] = defaultdict(list)
    unnamed = 0
    for r in used:
        code = CodeIdentity.from_dict(r.get("code"))
        if code is None or not code.complete:
            unnamed += 1
            continue
        rows[(r["robot"], r["controller"], r.get("terrain_offered", "map"), r.get("timing", "sync"))].append(code)
    machines: dict[tuple[str, str, str], set[str]] = defaultdict(set)
    for r in used:
        if r.get("timing") == "realtime":
            machines[(r["robot"], r["controller"], r.get("terrain_offered", "map"))].add(r.get("machine") or "unknown")
    for (robot, controller, info), names in machines.items():
        if len(names) > 1:
            problems.append(f"{robot} {controller} ({info}) [realtime] was timed on {len(names)} machines "
                            f"({'; '.join(sorted(names))}): its delays are not one machine's")
    if unnamed:
        problems.append(f"{unnamed} record(s) name no code (written before records carried it, or by a checkout "
                        f"git could not read): rerun them")
    for (robot, controller, info, timing), codes in rows.items():
        name = f"{robot} {row_name({'controller': controller, 'terrain_info': info, 'timing': timing})}"
        kinds = {_key(c) for c in codes}
        if len(kinds) > 1:
            problems.append(f"{name} mixes {len(kinds)} versions of its code ({len(codes)} episodes)")
        dirty = sum(c.dirty for c in codes)
        if dirty:
            problems.append(f"{name}: {dirty} episode(s) ran uncommitted code")
        try:
            now = current(robot, controller)
        except (ValueError, ImportError) as exc:
            problems.append(f"{name}: cannot identify the checkout's code for it ({exc})")
            continue
        if kinds and kinds != {_key(now)}:
            commits = sorted({c.commit[:8] for c in codes})
            problems.append(f"{name} ran code {', '.join(commits)} that the checkout no longer has "
                            f"(its source, robot model or policy changed): rerun it")
    for f in family_results(planned, used):
        name = f"{f['robot']} {row_name(f)} {f['family']} {f['axis']}"
        if not f["complete"]:
            problems.append(f"{name}: the search is unfinished")
        elif f["value"] is None:
            problems.append(f"{name}: no threshold (no level was run)")
    seeds: dict[tuple, set[tuple[int, ...]]] = defaultdict(set)
    for p in planned:
        seeds[p.cell].add(p.seeds)
    for cell, sets in seeds.items():
        if len(sets) > 1:
            problems.append(f"{' '.join(cell)}: its rows ran different base seeds ({sorted(sets)}), so they are "
                            f"not paired")
    if len(problems) > MAX_LISTED:
        problems = problems[:MAX_LISTED] + [f"... and {len(problems) - MAX_LISTED} more"]
    return problems
