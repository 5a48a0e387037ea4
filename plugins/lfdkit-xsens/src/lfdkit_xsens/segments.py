"""The 23 body segments of the Xsens MVN model and the demonstration channels named after them.

Segment IDs 1-23 of the MVN network stream, in this order (``SEGMENTS[i]`` has ID ``i + 1``).
A recording as an lfdkit demonstration holds, per segment, seven channels:
``<key>_x, <key>_y, <key>_z`` (segment origin position, metres) and
``<key>_qw, <key>_qx, <key>_qy, <key>_qz`` (segment orientation, unit quaternion, scalar first),
where ``<key>`` is the segment name in snake case (``"Right Upper Arm"`` -> ``right_upper_arm``).
"""

from __future__ import annotations

SEGMENTS: tuple[str, ...] = (
    "Pelvis", "L5", "L3", "T12", "T8", "Neck", "Head",
    "Right Shoulder", "Right Upper Arm", "Right Forearm", "Right Hand",
    "Left Shoulder", "Left Upper Arm", "Left Forearm", "Left Hand",
    "Right Upper Leg", "Right Lower Leg", "Right Foot", "Right Toe",
    "Left Upper Leg", "Left Lower Leg", "Left Foot", "Left Toe",
)

#: number of body segments in the MVN model (the stream's "number of body segments")
N_SEGMENTS: int = len(SEGMENTS)

#: the MVNX ``label`` of each segment (CamelCase, as MVN Analyze writes it)
MVNX_LABELS: tuple[str, ...] = tuple(name.replace(" ", "") for name in SEGMENTS)

#: channel-name key of each segment
KEYS: tuple[str, ...] = tuple(name.lower().replace(" ", "_") for name in SEGMENTS)

POSITION_SUFFIXES: tuple[str, ...] = ("x", "y", "z")
QUATERNION_SUFFIXES: tuple[str, ...] = ("qw", "qx", "qy", "qz")


def segment_index(name: str) -> int:
    """0-based index of a segment given by stream name, MVNX label or channel key."""
    for table in (SEGMENTS, MVNX_LABELS, KEYS):
        if name in table:
            return table.index(name)
    raise KeyError(f"unknown Xsens segment {name!r}; known: {', '.join(MVNX_LABELS)}")


def position_channels(i: int) -> tuple[str, str, str]:
    """Channel names of segment ``i``'s position (metres)."""
    k = KEYS[i]
    return (f"{k}_x", f"{k}_y", f"{k}_z")


def quaternion_channels(i: int) -> tuple[str, str, str, str]:
    """Channel names of segment ``i``'s orientation quaternion (w, x, y, z)."""
    k = KEYS[i]
    return (f"{k}_qw", f"{k}_qx", f"{k}_qy", f"{k}_qz")
