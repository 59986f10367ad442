"""The committed results read the same on every machine: no absolute path of the machine that made them."""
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
