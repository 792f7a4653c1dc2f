"""Settings of the whole suite: property tests are derandomized unless a run asks otherwise.

``make test`` and CI run every hypothesis test under the ``ci`` profile (``derandomize=True``: the
examples follow from the test's code, the same on every machine and every run, so no outcome depends on
luck). The random lane is run by hand, ``make test-random`` (``pytest --hypothesis-profile=random``):
fresh examples each run, the seed printed with a failure to replay it (``--hypothesis-seed=N``); a
failure it finds becomes an explicit ``@example`` of the test.
"""

from __future__ import annotations

from hypothesis import settings

settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.register_profile("random", derandomize=False, database=None, print_blob=True)
settings.load_profile("ci")
