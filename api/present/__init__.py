"""Translation of the services' results into the public schemas of `api/schemas/`.

Nothing here queries, writes or decides: each function takes a row or a result object that a
service or `services.store.queries` returned and builds the response model (named gains, links,
null for what JSON cannot carry).
"""
