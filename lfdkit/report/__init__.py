"""report.json, plots and console summaries of a run."""
