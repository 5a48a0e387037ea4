"""The letters figures encode their inputs with the policy's input schema (the one encoder), not
by the position of a letter in the list of panels."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np

from lfdkit.inputs import InputSchema, Variable
from lfdkit.report.letters import plot_letters


class _Recorder:
    """A fitted policy stand-in: records the inputs it is asked to predict at."""

    def __init__(self) -> None:
        self.input_schema = InputSchema([Variable("phase"), Variable("size", "integer"),
                                         Variable("letter", "categorical", ("C", "G"))])
        self._X = self.input_schema.encode({"phase": np.linspace(0, 1, 4), "size": 4, "letter": "G"})
        self._Y = np.zeros((4, 2))
        self.asked: list[np.ndarray] = []

    def predict(self, X: np.ndarray) -> SimpleNamespace:
        self.asked.append(np.asarray(X))
        return SimpleNamespace(mean=np.zeros((len(X), 2)), var=np.ones((len(X), 2)))


def test_panels_in_another_order_than_the_levels_predict_their_own_letter(tmp_path: Path) -> None:
    """Panel j was predicted at letter code j: with panels (G, C) and levels (C, G), 'G' was drawn
    with C's code."""
    policy = _Recorder()
    plot_letters(policy, tmp_path / "letters.png", letters=("G",), sizes=(4,), detail_size=4, n=5)
    codes = {float(c) for X in policy.asked for c in X[:, 2]}
    assert codes == {1.0}  # 'G' is level 1 of (C, G)
    assert (tmp_path / "letters.png").is_file()
