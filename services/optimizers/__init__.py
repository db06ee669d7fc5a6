"""hushtune: services/optimizers."""
