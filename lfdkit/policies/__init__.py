"""Runtime policy classes (what ``lfdkit.build("policy", ...)`` returns)."""
