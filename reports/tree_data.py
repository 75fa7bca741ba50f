"""The whole event tree as compact, compressed data for the interactive view (assets/tree.js).

Each leaf (a branch holding probability as a leaf) becomes one coded row: branch id, outcome
class, leaf probability per flight and, per fault on its path, codes for component, effect,
phase and window (fault time). The browser groups these rows by whatever levels are switched
on. The per-leaf details (decided_by, mitigation, metrics) go in separate chunks that are only
decompressed when a leaf of the chunk is opened. Every blob is zlib (``deflate``) + base64,
inflated in the browser by ``DecompressionStream``. Same run folder, same bytes.
"""

from __future__ import annotations

import base64
import json
import math
import zlib

import pandas as pd

from det.schema import METRICS
from reports.analysis import CLASSES
from reports.figures import OUTCOME_COLOURS
from reports.run_folder import RunData

CHUNK = 2000  # leaves per detail chunk
METRIC_DIGITS = 6  # significant digits of the metrics shown in the detail panel


def pack(obj: object) -> str:
    """Compact JSON of ``obj``, zlib-compressed (level 6), base64 text."""
    text = json.dumps(obj, separators=(",", ":"), allow_nan=False)
    return base64.b64encode(zlib.compress(text.encode(), 6)).decode("ascii")


def split_fault(fault: str) -> tuple[str, str, str]:
    """`motor1.no_torque@200.0` -> (`motor1`, `no_torque`, `200.0`)."""
    label, _, t = fault.partition("@")
    component, _, effect = label.partition(".")
    return component, effect, t


class _Codes:
    """Strings to small integers, codes in order of first use; ``names`` lists them."""

    def __init__(self) -> None:
        self.index: dict[str, int] = {}

    def __call__(self, name: str) -> int:
        return self.index.setdefault(name, len(self.index))

    @property
    def names(self) -> list[str]:
        return list(self.index)


def _phases_by_prefix(branches: pd.DataFrame) -> dict[tuple, str]:
    """Fault path (as a tuple) -> mission phase of its last fault."""
    return {tuple(p): ph for p, ph in zip(branches["fault_path"], branches["phase"])}


def _metric(x: float) -> float | None:
    return None if not math.isfinite(x) else float(f"{x:.{METRIC_DIGITS}g}")


def leaf_order(run: RunData) -> pd.DataFrame:
    """Leaves (``abs_probability`` = probability held as a leaf), most probable first."""
    return run.leaves.sort_values(["abs_probability", "branch_id"], ascending=[False, True])


def index_rows(leaves: pd.DataFrame, branches: pd.DataFrame) -> dict:
    """The coded rows of ``leaves`` and the string tables the codes point into."""
    phase_of = _phases_by_prefix(branches)
    comp, eff, phase, win = _Codes(), _Codes(), _Codes(), _Codes()
    depth, sc, se, sp, sw = [], [], [], [], []
    for path in leaves["fault_path"]:
        path = list(path)
        depth.append(len(path))
        for k, fault in enumerate(path):
            c, e, t = split_fault(fault)
            sc.append(comp(c))
            se.append(eff(e))
            sp.append(phase(phase_of.get(tuple(path[: k + 1]), "?")))
            sw.append(win(t))
    cls = {name: k for k, name in enumerate(CLASSES)}
    return {
        "names": {"component": comp.names, "effect": eff.names, "phase": phase.names,
                  "window": win.names},
        "id": [int(b) for b in leaves["branch_id"]],
        "cls": [cls[o] for o in leaves["outcome"]],
        "m": [float(p) for p in leaves["abs_probability"]],
        "depth": depth,
        "steps": {"component": sc, "effect": se, "phase": sp, "window": sw},
    }


def detail_chunks(leaves: pd.DataFrame, branches: pd.DataFrame) -> list[str]:
    """Packed detail rows of ``leaves`` in chunks of CHUNK, in the order of the index rows."""
    abs_p = branches.set_index("branch_id")["abs_probability"].reindex(leaves["branch_id"])
    chunks = []
    for start in range(0, len(leaves), CHUNK):
        part = leaves.iloc[start : start + CHUNK]
        chunks.append(pack({
            "abs": [float(p) for p in abs_p.iloc[start : start + CHUNK]],
            "decided_by": [str(s) for s in part["decided_by"].fillna("")],
            "mitigation": [str(s) for s in part["mitigation"].fillna("")],
            "metrics": {n: [_metric(x) for x in part[n]] for n, _, _ in METRICS},
        }))
    return chunks


def tree_payload(run: RunData) -> dict:
    """Everything the view needs, JSON-able: metadata, the packed index and detail chunks."""
    leaves = leaf_order(run)
    return {
        "study": run.study_name,
        "hours": run.mission_hours,
        "classes": list(CLASSES),
        "colours": [OUTCOME_COLOURS[c] for c in CLASSES],
        "metrics": [[n, u] for n, u, _ in METRICS],
        "chunk": CHUNK,
        "recorded": sorted(int(b) for b in run.branch_ts),
        "n_leaves": len(leaves),
        "index": pack(index_rows(leaves, run.branches)),
        "details": detail_chunks(leaves, run.branches),
    }
