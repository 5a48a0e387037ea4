"""Example lfdkit plugin: the Laplace kernel (``type: laplace``)."""
