"""Reading the learning curves back (m3g_lite.experiments.learning_curves): grouped by G, sorted by step, the best step found."""
import json

import matplotlib

matplotlib.use("Agg")

from m3g_lite.experiments.learning_curves import best_step, plot_curves
from m3g_lite.experiments import learning_curves  # noqa: E402


def _line(g, step, loss, readout="expected"):
    return {"G": g, "step": step, "train_seconds": step * 0.5, "val_loss": loss, "face_mse": 0.004 - step * 1e-7,
            "face_mse_floor": 0.0045, "fgd": 1e-3, "sync_gap": 0.05, "sync_gap_ground_truth": 0.02,
            "face_readout": readout}


def test_curves_are_grouped_sorted_and_their_best_step_skips_the_untrained_model(tmp_path):
    path = tmp_path / "curves.jsonl"
    rows = [_line(4, 1000, 12.0), _line(1, 500, 19.0), _line(4, 0, 5.0, None), _line(4, 500, 11.0, None),
            _line(1, 1000, 20.0)]
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    curves = learning_curves.load(path)
    assert list(curves) == [4, 1] and [r["step"] for r in curves[4]] == [0, 500, 1000]
    assert best_step(curves[4]) == 500  # step 0's loss is lower, but it is no candidate
    assert best_step([r for r in curves[4] if r["face_readout"] == "expected"], "face_mse") == 1000
    fig = plot_curves(curves)
    face_ax = fig.axes[1]
    assert len(face_ax.lines[0].get_xdata()) == 1  # G=4's face MSE: only its expected-code line
    assert [len(ax.lines) for ax in fig.axes] == [2, 4, 2, 4]  # two curves; the dashed references
