"""hushtune: api."""
