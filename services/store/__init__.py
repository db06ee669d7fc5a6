"""hushtune: services/store."""
