"""The protocols, one folder each with the same rooms: ``plan`` (what it runs, typed), ``summary``
(the figures, from the bags), ``report`` (Markdown and figures) and ``cli`` (its command line
and its part of ``run_suite``); ``common`` holds what every command line shares.

``synthetic`` (CI-1, CI-2: batched Monte Carlo), ``ci3`` (CI-3 through the graph), ``sweep``
(the filter sweep), ``h2h`` (the head-to-head against training-time smoothing).
"""
