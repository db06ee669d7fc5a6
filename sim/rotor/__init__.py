"""hushtune: sim/rotor."""
