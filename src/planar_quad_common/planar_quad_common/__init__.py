"""planar_quad_common: what every node of the graph shares, and nothing else.

``params`` (parameter specs and their checks), ``node`` (managed node and run loop), ``qos``
(the graph's QoS profiles), ``cdr`` (the messages as bytes), ``seeding`` (random streams per
rollout) and ``protocol`` (topic names, handshake counters, status codes). It knows no
simulator, policy or suppressor, so the suppressor drops into another stack with it alone.
"""
