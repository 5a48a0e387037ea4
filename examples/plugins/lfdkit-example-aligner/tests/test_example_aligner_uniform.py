"""The uniform_phase aligner passes lfdkit's aligner contract."""

import numpy as np
import pytest

from lfdkit.plugin import DataError
from lfdkit.testing import check_aligner, example_demonstrations
from lfdkit_example_aligner.plugin import UniformPhaseSpec


def test_uniform_phase_contract():
    aligned = check_aligner(UniformPhaseSpec(n_samples=30))
    assert all(np.array_equal(d.t, aligned[0].t) for d in aligned)


def test_uniform_phase_names_a_missing_channel():
    with pytest.raises(DataError, match="has no channel 'w'"):
        UniformPhaseSpec().build().align(example_demonstrations(), ["x", "w"])
