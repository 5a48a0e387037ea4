"""Example lfdkit plugin: the ``uniform_phase`` aligner."""
