"""Published figures of the paper (data only)."""
