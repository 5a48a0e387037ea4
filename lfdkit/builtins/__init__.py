"""Built-in components: thin hook implementations and spec classes.

They register through the same hooks as any third-party plugin (see
:mod:`lfdkit.hookspecs`); the implementations live in the numerics packages
and are imported only when a component is built.
"""
