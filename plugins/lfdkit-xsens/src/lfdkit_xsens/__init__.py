"""lfdkit-xsens: Xsens MVN motion capture for lfdkit.

* :mod:`lfdkit_xsens.mxtp` - the MVN real-time network protocol (``MXTP02`` datagrams);
* :mod:`lfdkit_xsens.receiver` - sample reassembly with drops counted by cause;
* :mod:`lfdkit_xsens.stream` - UDP record / replay;
* :mod:`lfdkit_xsens.mvnx` - MVNX (MVN Analyze XML export) writer and streaming reader;
* :mod:`lfdkit_xsens.motion` - a kinematic human model and generated motions;
* :mod:`lfdkit_xsens.recording` - conversion to and from lfdkit demonstrations.
"""

__version__ = "0.1.0"
