"""Predict, then run (m3g_lite.course.predict): deterministic text, clear errors."""
import pytest

from m3g_lite.course import predict


def test_reveal_sets_the_prediction_beside_the_measurement(capsys):
    predict.ask("t1", "how many?", lo=0, hi=10)
    assert "a number from 0 to 10" in capsys.readouterr().out
    assert predict.reveal("t1", 4, measured=5) is None  # a cell shows the printed line only
    assert capsys.readouterr().out == "you predicted 4, measured 5: off by 1, 20% of the measured value\n"
    rec = predict.records()["t1"]
    assert rec.predicted == 4.0 and rec.measured == 5.0
    predict.reveal("t1", None, measured=5)
    assert "No prediction written" in capsys.readouterr().out
    assert predict.summary()[-1] == "t1: predicted -, measured 5"


def test_bad_predictions_are_named():
    predict.ask("t2", "how far?", lo=0, hi=1)
    with pytest.raises(ValueError, match="outside the question's range 0..1"):
        predict.reveal("t2", 3, measured=0.5)
    with pytest.raises(ValueError, match="my_prediction must be a number, got 'a lot'"):
        predict.reveal("t2", "a lot", measured=0.5)
    with pytest.raises(KeyError, match="no such question"):
        predict.reveal("never asked", 1, measured=1)
    with pytest.raises(ValueError, match="lo < hi"):
        predict.ask("t3", "?", lo=2, hi=1)
