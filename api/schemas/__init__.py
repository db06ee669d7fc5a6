"""Pydantic schemas: the public contract of the REST API (one family per resource)."""
