"""Example lfdkit plugin: a point-mass robot backend (``execute: {type: point_mass}``)."""
