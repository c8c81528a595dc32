"""Domain leases: only the IDs safe on Linux, and a clear error when none is free."""

import pytest

from planar_quad_eval.launcher import SAFE_DOMAINS, NoFreeDomain, domain_lease


def test_only_safe_domain_ids_are_leased():
    assert set(SAFE_DOMAINS) == set(range(1, 102)) | set(range(215, 233))
    seen = set()
    for _ in range(40):
        with domain_lease() as d:
            seen.add(d)
    assert seen <= set(SAFE_DOMAINS) and not seen & set(range(102, 215))


def test_no_free_domain_says_so():
    with domain_lease() as d, pytest.raises(NoFreeDomain, match=r"no free ROS_DOMAIN_ID: all 1 safe domains"):
        with domain_lease((d,)):
            pass
