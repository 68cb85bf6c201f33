"""Scenario files: the schema, loading and validation, the task function and the plant of a scenario."""
