"""The packages form layers, each importing only those below it (DESIGN.md 2): the models
(sim_jax) at the bottom, then the fault catalog and the vehicles, the engine (det), the reports
that read its run folders, and the `det` command (uam_det) above them all."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OURS = ("sim_jax", "fault_catalog", "vehicles", "det", "reports", "uam_det")
BELOW = {
    "sim_jax": set(),
    "fault_catalog": {"sim_jax"},
    "vehicles": {"sim_jax"},
    "det": {"sim_jax", "fault_catalog", "vehicles"},
    "reports": {"sim_jax", "fault_catalog", "vehicles", "det"},
    "uam_det": {"sim_jax", "fault_catalog", "vehicles", "det", "reports"},
}


def _imported(path: Path) -> set[str]:
    """Our packages that the module imports, anywhere in it (function-level imports too)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names & set(OURS)


def test_every_package_imports_only_the_layers_below_it():
    wrong = []
    for package in OURS:
        for path in sorted((ROOT / package).rglob("*.py")):
            extra = _imported(path) - BELOW[package] - {package}
            wrong += [f"{path.relative_to(ROOT)} imports {name}" for name in sorted(extra)]
    assert not wrong, wrong
