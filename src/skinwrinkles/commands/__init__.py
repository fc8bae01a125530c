"""One module per subcommand of the command line: ``add_arguments`` and ``run``.

Every command's ``*.json`` record keeps this run's timings apart, under one
top-level ``"timings"`` key (see :func:`timings_apart`): two runs of one
command on one scene, with one seed, on one machine, write JSON files that
differ only there (docs/guide.md, "What is identical between runs").
"""

from __future__ import annotations

import copy

__all__ = ["timings_apart"]


def timings_apart(record: dict, *paths: str) -> dict:
    """``record`` with the values at ``paths`` moved under its ``"timings"`` key.

    Parameters
    ----------
    record : dict
        A command's JSON record (not modified: a copy is returned).
    *paths : str
        Where the timings are: ``"fps"``, ``"report.timings_s"`` (a key inside
        a table), ``"fields[].seconds"`` (a key of each entry of a list), or
        ``"**.seconds"`` (a key of that name at any depth). Missing ones are
        skipped.

    Returns
    -------
    dict
        The record with ``"timings"`` last: ``{path: value}`` for each path
        found (a list for ``[]`` paths, ``{where: value}`` for ``**`` paths).
    """
    out = copy.deepcopy(record)
    moved: dict = dict(out.pop("timings", {}) or {}) if isinstance(out.get("timings"), dict) \
        else ({"timings": out.pop("timings")} if "timings" in out else {})
    for path in paths:
        if path.startswith("**."):
            key, found = path[3:], {}
            _pop_anywhere(out, key, "", found)
            if found:
                moved[path] = found
            continue
        head, _, rest = path.partition("[].")
        if rest:
            items = _get(out, head)
            if isinstance(items, list):
                vals = [e.pop(rest, None) for e in items if isinstance(e, dict)]
                moved[path] = vals
            continue
        *up, last = path.split(".")
        node = _get(out, ".".join(up)) if up else out
        if isinstance(node, dict) and last in node:
            moved[path] = node.pop(last)
    out["timings"] = moved
    return out


def _get(d, dotted: str):
    for k in dotted.split(".") if dotted else []:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def _pop_anywhere(node, key: str, where: str, found: dict) -> None:
    if isinstance(node, dict):
        if key in node:
            found[where or "."] = node.pop(key)
        for k, v in node.items():
            _pop_anywhere(v, key, f"{where}.{k}" if where else k, found)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            _pop_anywhere(v, key, f"{where}[{i}]", found)
