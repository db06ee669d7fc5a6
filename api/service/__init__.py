"""Service functions behind the handlers: each opens its own unit of work on the `Store`.

Handlers stay thin (authenticate, call one function here, return its schema); the functions raise
`api.errors.ApiError` subclasses for expected failures (404, 409, 422).
"""
