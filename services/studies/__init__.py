"""Studies: the spec (``spec``), its resolution into a scenario (``resolve``), the service
functions the CLI and the API share (``service``), and the scheduler loop (``engine``) with
its leases (``lease``) and idempotent result records (``records``).
"""
