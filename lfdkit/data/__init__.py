"""Demonstration data: containers, file formats and dataset loaders (numerics only).

``Demonstration`` and ``Dataset`` live in :mod:`lfdkit.data.demonstration`; file reading and
writing in :mod:`lfdkit.data.formats`; dataset loaders in :mod:`lfdkit.data.lasa`,
:mod:`lfdkit.data.letters` and :mod:`lfdkit.data.synthetic_door`.
"""

from lfdkit.data.demonstration import AttrValue, Dataset, Demonstration, phase

__all__ = ["AttrValue", "Dataset", "Demonstration", "phase"]
