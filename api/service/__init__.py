"""Only the controller-evaluation service remains here, pending the jobs branch (issue 11).

Everything else moved: reads to `services.store.queries`, rules and writes to `services/`, and the
translation of results into schemas to `api.present`. `api/service/evaluations.py` goes when
controller evaluations, traces and noise maps become work items of the scheduler.
"""
