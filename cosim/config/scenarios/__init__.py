"""The built-in scenario files (data only)."""
