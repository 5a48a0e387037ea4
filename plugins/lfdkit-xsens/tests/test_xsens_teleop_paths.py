"""A teleop recording given relative to the task file is found there (ExecutionContext.base_dir)."""

from __future__ import annotations

import numpy as np
import pytest

from lfdkit.plugin import DataError
from lfdkit_xsens.motion import spiral
from lfdkit_xsens.mvnx import write_mvnx
from lfdkit_xsens.teleop_backend import _motion
from lfdkit_xsens.teleop_spec import TeleopSpec


def test_relative_recording_is_taken_from_the_task_folder(tmp_path):
    motion = spiral(duration=1.0)
    (tmp_path / "rec").mkdir()
    write_mvnx(motion, tmp_path / "rec" / "me.mvnx")
    spec = TeleopSpec.model_validate({"type": "teleop", "motions": [{"recording": "rec/me.mvnx"}]})
    loaded = _motion(spec.motions[0], tmp_path)
    np.testing.assert_allclose(loaded.t, motion.t, atol=1e-3)
    with pytest.raises(DataError, match="no task file folder"):
        _motion(spec.motions[0], None)
    missing = TeleopSpec.model_validate({"type": "teleop", "motions": [{"recording": "rec/none.mvnx"}]})
    with pytest.raises(DataError, match="no such file"):
        _motion(missing.motions[0], tmp_path)
