"""hushtune: services/studies."""
