"""Alembic migrations of the hushtune study database (shipped inside the package).

Apply with ``hushtune db upgrade``; ``services.store.migrate`` drives Alembic
programmatically, so no ``alembic.ini`` is needed at run time.
"""
