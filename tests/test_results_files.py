"""The committed results read the same on every machine (no absolute path of the machine that made them), and
results/ and scripts/ are indexed (results/README.md, scripts/README.md)."""
from __future__ import annotations

import re
from m3g_lite.paths import CHECKPOINTS, ROOT, portable

RESULTS = ROOT / "results"
# A POSIX home, temp or work folder, or a Windows drive, at the start of a JSON string.
ABSOLUTE = re.compile(r'"(?:/(?:work|tmp|home|root|Users|var|mnt|opt|srv|builds)/|[A-Za-z]:\\\\)')


def test_no_results_file_stores_an_absolute_path():
    files = sorted(p for p in RESULTS.iterdir() if p.suffix in {".json", ".jsonl"})
    assert files, "results/ holds no results"
    for p in files:
        hit = ABSOLUTE.search(p.read_text())
        assert hit is None, f"{p.name} stores an absolute path: {p.read_text()[hit.start():hit.start() + 60]!r}"


def test_portable_paths_are_relative_to_the_checkout(tmp_path, monkeypatch):
    assert portable(CHECKPOINTS / "predictor_m3g.pt") == "checkpoints/predictor_m3g.pt"
    assert portable(ROOT / "data_samples") == "data_samples"
    assert portable(tmp_path / "x.pt") == str(tmp_path / "x.pt")  # outside the checkout: kept as given
    monkeypatch.chdir(ROOT / "notebooks")
    assert portable("../data_samples") == "data_samples"  # a relative path, as the notebooks pass it


def test_every_results_file_has_its_row_in_the_index():
    """results/README.md: each file with the command that makes it, who reads it, its cost (issue 34)."""
    index = (RESULTS / "README.md").read_text()
    rows = [line for line in index.splitlines() if line.startswith("| `")]
    named = {name for line in rows for name in re.findall(r"`([^`/ ]+\.jsonl?)`", line.split("|")[1])}
    on_disk = {p.name for p in RESULTS.iterdir() if p.suffix in {".json", ".jsonl"}}
    assert on_disk - named == set(), f"results files without a row in results/README.md: {sorted(on_disk - named)}"
    for line in rows:
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert len(cells) == 5 and all(cells), f"a row needs file, made by, read by, cost and contents: {line}"


def test_every_script_has_its_row_in_the_index():
    """scripts/README.md: each script with its kind (recipe, experiment, tool) and what it makes or does."""
    index = (ROOT / "scripts" / "README.md").read_text()
    rows = {line.split("|")[1].strip().strip("`"): [c.strip() for c in line.strip("|").split("|")]
            for line in index.splitlines() if line.startswith("| `")}
    scripts = ROOT / "scripts"
    on_disk = {p.relative_to(scripts).as_posix() for p in scripts.rglob("*")
               if p.is_file() and p.name != "README.md" and "__pycache__" not in p.parts}
    assert on_disk == set(rows), f"not indexed: {sorted(on_disk - set(rows))}; indexed but gone: {sorted(set(rows) - on_disk)}"
    assert all(cells[1] in ("recipe", "experiment", "tool") and cells[2] for cells in rows.values())
    # each in its kind's folder, none loose at the top
    assert {name: f"{cells[1]}s" for name, cells in rows.items()} == {name: name.split("/")[0] for name in rows}
