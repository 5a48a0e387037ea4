"""GP numerics: kernels, safe Cholesky, exact and replicated inference, optimisation.

Imports no pydantic, pluggy or YAML: arrays in, arrays (or small named results) out.
"""
