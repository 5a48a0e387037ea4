"""lfdkit-tablet: handwritten demonstrations from a browser capture page.

``lfdkit record tablet --out DIR`` serves a page on 127.0.0.1 that records pen, mouse and touch
strokes through Pointer Events and saves each demonstration into ``DIR`` in lfdkit's ``.npz``
format; the ``tablet`` interface reads such folders in a task file.
"""

__version__ = "0.1.0"
