"""hushtune: the names and the error family every layer shares (no dependencies)."""
