"""hushtune: worker."""
