"""Input/output: message schemas and JSON form, recordings (bags), tabular files."""
