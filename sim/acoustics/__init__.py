"""hushtune: sim/acoustics."""
