"""Contract tests that third-party plugin packages can run on their own components."""
