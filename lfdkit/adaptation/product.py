"""Combination of policies (thesis 6.4.2, 6.91-6.96): the product of M policies' predictives.

Each policy ``pi_i`` encodes a set of task constraints; assuming them independent, the combined
policy is ``prod_i N(mu_i*, Sigma_i*)`` (6.93), a Gaussian with precision the sum of the
precisions and mean the precision-weighted mean (6.94-6.96): where one policy is certain and the
others are not, the product follows it.

``joint=False`` (default) multiplies each query point's marginal distributions (the result does
not depend on which other points are queried); ``joint=True`` multiplies the full predictive
distributions over the query set (``predict`` then needs ``full_cov`` from every policy).

The combined policy takes the ``input_schema`` of its policies (they must agree where they have
one), so that it predicts from a mapping ``{input name: values}`` like the base policies.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np

from lfdkit.adaptation.adapted import AdaptedPolicy
from lfdkit.adaptation.gaussian import gaussian_product
from lfdkit.errors import DataError
from lfdkit.inputs import InputSchema
from lfdkit.persist import saves_input_schema, write_adapted
from lfdkit.policies.base import query_design
from lfdkit.policies.gp import Prediction


class PolicyProduct:
    """The product operator; ``apply(p1, p2, ...)`` returns a :class:`ProductPolicy`.

    Args:
        joint: multiply the joint predictive distributions over the query set (see module).
    """

    def __init__(self, joint: bool = False):
        self.joint = bool(joint)

    def apply(self, policy: Any, *others: Any, context: Any = None) -> "ProductPolicy":
        """A new policy combining ``policy`` and ``others`` (deep copies; none is modified);
        ``context`` (the run's, as every adaptation takes it) is not used."""
        policies = [policy, *others]
        if len(policies) == 1 and isinstance(policy, (list, tuple)):
            policies = list(policy)
        if len(policies) < 1:
            raise ValueError("product needs at least one policy")
        return ProductPolicy([copy.deepcopy(p) for p in policies], joint=self.joint)


def common_schema(policies: list[Any]) -> InputSchema | None:
    """The ``input_schema`` of the first of ``policies`` that has one (None if none has);
    a policy with a different schema is a :class:`DataError`."""
    schemas = [(i, s) for i, p in enumerate(policies) if (s := getattr(p, "input_schema", None)) is not None]
    if not schemas:
        return None
    first, schema = schemas[0]
    for i, other in schemas[1:]:
        if other != schema:
            raise DataError(f"product: policy {i} has the inputs {other.to_json()}, policy {first} "
                            f"{schema.to_json()}; combined policies must share their inputs")
    return schema


class ProductPolicy(AdaptedPolicy):
    """The combined policy (6.94-6.96). ``predict(Xs, full_cov=False) -> Prediction``; ``Xs`` may
    be a mapping name -> values, encoded with ``input_schema`` (:func:`common_schema`)."""

    def __init__(self, policies: list[Any], joint: bool = False):
        self.policies = policies
        self.joint = joint
        self.input_schema: InputSchema | None = common_schema(policies)

    @property
    def input_dim(self) -> int:
        """Input columns of the combined policies (0 where none says)."""
        return max([int(getattr(p, "input_dim", 0) or 0) for p in self.policies] or [0])

    @property
    def output_dim(self) -> int:
        """Outputs of the combined policies (0 where none says)."""
        return max([int(getattr(p, "output_dim", 0) or 0) for p in self.policies] or [0])

    def predict(self, Xs: Any, full_cov: bool = False) -> Prediction:
        Xs = query_design(self, Xs)  # a mapping name -> values uses the input schema
        preds = [p.predict(Xs, full_cov=self.joint) for p in self.policies]
        n, m = preds[0].mean.shape
        mean = np.empty((n, m))
        var = np.empty((n, m))
        cov = np.empty((m, n, n)) if full_cov else None
        for j in range(m):
            if self.joint:
                mu, S = gaussian_product([p.mean[:, j] for p in preds], [p.cov[j] for p in preds])
                var[:, j] = np.clip(np.diag(S), 0.0, None)
            else:
                mu, S = gaussian_product([p.mean[:, j] for p in preds], [p.var[:, j] for p in preds])
                var[:, j] = S
                S = np.diag(S)
            mean[:, j] = mu
            if cov is not None:
                cov[j] = S
        return self._prediction(mean, var, cov)

    @saves_input_schema
    def save(self, directory: str | Path) -> Path:
        """Save into ``directory``: each combined policy in ``factors/0``, ``factors/1``, ...
        (its own format, recursively) and ``joint`` in ``policy.json``; :func:`lfdkit.load_policy`
        reads it."""
        return write_adapted(directory, {"type": "product", "joint": self.joint}, {},
                             {f"factors/{i}": p for i, p in enumerate(self.policies)})

    @classmethod
    def from_saved(cls, spec: Any, arrays: Any, parts: list[Any]) -> "ProductPolicy":
        """The policy written by :meth:`save` (``parts``: the loaded combined policies)."""
        joint = spec["joint"]
        if not isinstance(joint, bool):
            raise DataError(f"adapted.joint must be true or false, got {joint!r}")
        return cls(parts, joint=joint)
