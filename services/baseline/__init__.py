"""hushtune: services/baseline."""
