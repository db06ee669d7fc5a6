"""Packaged data: rotor geometry and polars, missions, reference gains, measurements, trained weights."""
