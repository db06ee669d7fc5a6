"""hushtune: sim."""
