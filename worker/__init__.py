"""The simulation worker: the Celery app (``app``), the ``evaluate_batch`` task (``tasks``) and
the JSON payload both executors share (``evaluate``). Imports the simulator only: no database.
"""
