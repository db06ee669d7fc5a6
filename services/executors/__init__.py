"""hushtune: services/executors."""
