"""Task-file models, YAML loading with source positions, and error formatting."""
