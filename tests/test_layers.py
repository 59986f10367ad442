"""The package's layers: every module imports only modules above it (lazy imports inside functions count).

The order below is the README's module map from top to bottom: plumbing, data, the synthetic corpus,
the model, running it, measuring it, pictures, course tooling, and last the command line (and the
package's own ``__init__``, which re-exports). A module may import any module listed before it, never
one after it, so there is no import circle and a newcomer can read the package top down.
"""
from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "m3g_lite"

LAYERS: dict[str, list[str]] = {
    "plumbing": ["errors", "bounds", "paths", "fileio", "_env", "runtime"],
    "data": ["rotations", "skeleton", "motion", "bvh", "audio", "textgrid", "text", "align", "data", "inputs"],
    "corpus": ["corpus"],  # the package and its modules, in any order among themselves
    "model": ["losses", "quantize", "tcn", "smoothing", "tokenizer", "part_tokenizers", "fusion", "attention", "predictor", "bundle"],
    "running": ["checkpoint", "train", "face_readout", "stage1", "stage2", "generate", "stream"],
    "measuring": ["seedstats", "feature_net", "metrics", "pairing", "ridge", "floors", "evaluate", "smoothing_fit",
                  "granularity", "granularity_report", "spectrum", "heldout"],
    "experiments": ["experiments"],  # the package: the studies behind the measuring verbs, each run -> results/
    "pictures": ["viz", "video", "render", "view3d", "slides", "predictor_map", "widgets", "explorer"],
    # course/ (what the notebooks and the instructor use around the model) and bench/: packages
    "course": ["course", "bench"],
    "cli": ["cli", "__main__", "corpus.__main__", ""],  # "": the package __init__ (re-exports, lazy submodules)
}
ORDER = [m for layer in LAYERS.values() for m in layer]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def rank(name: str) -> int:
    """Position of a module in ORDER: a submodule of a listed package ranks with its package."""
    if name in ORDER:
        return ORDER.index(name)
    head = name.split(".")[0]
    if head in ORDER:
        return ORDER.index(head)
    raise KeyError(name)


PACKAGES = ("corpus", "cli", "bench", "course", "experiments")  # sub-packages: their modules import each other in this order
INNER: dict[str, list[str]] = {  # within a sub-package, top down: a module imports only siblings listed before it
    "cli": ["values", "options", "course", "data", "generate", "measure", "train", ""],
    "corpus": ["curves", "styles", "transcripts", "stats", "hands", "grammar", "arms", "lower", "speech", "face",
               "gestures", "animate", "build", "", "__main__"],
    "bench": ["common", "generation", "kernels", "streaming", ""],
    "course": ["colab", "slips", "checks", "outcomes", "predict", "doctor", "lab", "edition", "decks", "lessons",
               "sessions", "guide", "site", ""],
    "experiments": ["ablate_tokenizer", "hands_capacity", "sweep_health", "ablate_predictor", "stream_quality",
                    "learning_curves", "human_speech", "heldout_evaluation", "face_path", ""],
}


def inner_rank(name: str) -> int:
    """Position of a sub-package's module among its siblings ("" the package's own __init__)."""
    head, _, child = name.partition(".")
    return INNER[head].index(child)


def imports_of(source: str, name: str, is_package: bool = False) -> list[tuple[str, int]]:
    """(m3g_lite module imported, line) for every import in ``source`` of module ``name``, at any depth."""
    package = name if is_package else name.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".") if package else []
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
                if node.module is None:  # from . import a, b: the submodules themselves
                    out += [((f"{target}." if target else "") + a.name, node.lineno) for a in node.names]
                    continue
            elif node.module and node.module.split(".")[0] == "m3g_lite":
                target = node.module.partition(".")[2]
            else:
                continue
            out.append((target, node.lineno))
        elif isinstance(node, ast.Import):
            out += [(a.name.partition(".")[2], node.lineno) for a in node.names if a.name.split(".")[0] == "m3g_lite"]
    return out


def violations(name: str, imports: list[tuple[str, int]]) -> list[str]:
    """The imports of module ``name`` that reach its own layer's later modules or a layer below."""
    bad = []
    for target, line in imports:
        if target in ("", "m3g_lite") and name != "":
            bad.append(f"line {line}: the package itself")
            continue
        if target == name:
            continue
        if name.split(".")[0] == target.split(".")[0] in PACKAGES:  # two modules of one sub-package
            if inner_rank(target) >= inner_rank(name):
                bad.append(f"line {line}: {target} (later in {name.split('.')[0]}/)")
        elif rank(target) >= rank(name):
            bad.append(f"line {line}: {target}")
    return bad


MODULES = sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def test_every_module_has_a_layer():
    missing = []
    for p in MODULES:
        name = module_name(p)
        try:
            rank(name)
            if name.split(".")[0] in PACKAGES:
                inner_rank(name if "." in name else name + ".")
        except (KeyError, ValueError):
            missing.append(name)
    assert not missing, f"add these modules to a layer in tests/test_layers.py (and the README's map): {missing}"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: module_name(p) or "m3g_lite")
def test_imports_only_from_layers_above(path):
    name = module_name(path)
    bad = violations(name, imports_of(path.read_text(), name, path.name == "__init__.py"))
    assert not bad, f"m3g_lite.{name or '__init__'} imports from a later module of its layer or a layer below: {bad}"


def test_the_rule_catches_an_upward_import():
    """The check can fail: a model module that imports the training loop, even lazily, is reported."""
    src = (PACKAGE / "tokenizer.py").read_text()
    assert violations("tokenizer", imports_of(src, "tokenizer")) == []
    bad = src + "\n\ndef _fit():\n    from .train import train\n"
    assert violations("tokenizer", imports_of(bad, "tokenizer")) == [f"line {len(bad.splitlines())}: train"]
    assert violations("metrics", [("feature_net", 1)]) == [] and violations("feature_net", [("metrics", 3)])
    # inside a sub-package too: the verbs may use the option helpers, never the other way round
    assert violations("cli.train", [("cli.options", 1)]) == []
    assert violations("cli.options", [("cli.train", 2)]) == ["line 2: cli.train (later in cli/)"]
    assert violations("corpus.animate", [("corpus.build", 5)]) == ["line 5: corpus.build (later in corpus/)"]


def _documented_imports() -> list[tuple[str, str, list[str]]]:
    """(where, module, names) of every ``from m3g_lite... import ...`` in the notebooks' sources and the README."""
    pattern = re.compile(r"^\s*from (m3g_lite(?:\.[\w.]+)?) import \(?([\w, \n]+?)\)?\s*(?:#.*)?$", re.M)
    out = []
    for p in [*sorted((ROOT / "notebooks" / "src").glob("*.py")), ROOT / "README.md"]:
        text = p.read_text()
        for m in pattern.finditer(text):
            names = [n.split(" as ")[0].strip() for n in m.group(2).replace("\n", ",").split(",") if n.strip()]
            out.append((p.name, m.group(1), names))
    return out


def test_every_import_in_the_notebooks_and_readme_resolves():
    found = _documented_imports()
    assert len(found) > 50  # the notebooks import from the library throughout: the pattern must see them
    missing = []
    for where, module, names in found:
        mod = importlib.import_module(module)
        missing += [f"{where}: from {module} import {n}" for n in names if not hasattr(mod, n)
                    and not (hasattr(mod, "__path__") and importlib.util.find_spec(f"{module}.{n}"))]
    assert not missing, missing


def test_the_package_lists_its_submodules_for_tab_completion():
    """dir(m3g_lite) names every public submodule (they load on first use), without importing any of them."""
    import subprocess
    import sys

    code = "import sys, m3g_lite; d = dir(m3g_lite); print('torch' in sys.modules, d.count('tokenizer'), d.count('setup'))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT).stdout.split()
    assert out == ["False", "1", "1"], out  # listed once each, and listing them imported nothing heavy
    import m3g_lite

    public = {p.stem for p in PACKAGE.glob("*.py") if not p.name.startswith("_")} | {
        p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists() and not p.name.startswith("_")}
    assert public <= set(dir(m3g_lite))


def lines_per_layer() -> dict[str, tuple[int, int]]:
    """{layer: (modules, lines)} of the package, by LAYERS (a listed package counts all its modules)."""
    def path(name):
        return (PACKAGE / name.replace(".", "/") if name else PACKAGE / "__init__").with_suffix(".py")

    listed = {path(n) for names in LAYERS.values() for n in names if n not in PACKAGES}  # e.g. corpus.__main__
    out = {}
    for layer, names in LAYERS.items():
        paths = []
        for name in names:
            if name in PACKAGES:
                paths += [p for p in MODULES if p.is_relative_to(PACKAGE / name) and p not in listed]
            else:
                paths.append(path(name))
        paths = [p for p in dict.fromkeys(paths) if p.exists()]
        out[layer] = (len(paths), sum(len(p.read_text().splitlines()) for p in paths))
    return out


def test_the_readme_states_the_lines_per_layer():
    """The README's table "Lines per layer" holds each layer's module count exactly and its lines within 10 %
    (rounded there to tens), as measured here: the figures are the package's, not typed in once."""
    text = (ROOT / "README.md").read_text()
    section = text.split("Lines per layer", 1)[1].split("\n\n", 2)[1]
    rows = {c[0]: c[1:] for c in ([x.strip() for x in line.strip("|").split("|")] for line in section.splitlines()
                                  if line.startswith("| ") and not line.startswith("| layer"))}
    measured = lines_per_layer()
    assert set(rows) == set(measured), (sorted(rows), sorted(measured))
    for layer, (modules, lines) in measured.items():
        stated_modules, stated_lines = int(rows[layer][0]), int(rows[layer][1].replace(",", ""))
        assert stated_modules == modules and abs(stated_lines - lines) <= 0.1 * lines, (layer, rows[layer], modules, lines)
