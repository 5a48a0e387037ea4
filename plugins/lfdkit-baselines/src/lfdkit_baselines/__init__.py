"""lfdkit-baselines: the movement-primitive methods people compare against (thesis chapter 4),
as lfdkit policies: ``promp`` and ``dmp`` (movement_primitives), ``gmr`` (gmr) and ``kmp``
(written from the thesis, 4.69 and 4.71)."""

__version__ = "0.1.0"
