"""Active learning from demonstration: which demonstration to ask for next (thesis ch. 10)."""
