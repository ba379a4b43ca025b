"""Fixtures shared by every test folder."""
from __future__ import annotations

import pytest
from msbs_testing.domains import DomainLease

from msbs_ros import transport

# every participant this test process creates uses the graph's transport (no Fast DDS shared memory)
transport.configure()


@pytest.fixture
def domain_id():
    """A ROS domain id held by this test alone (see msbs_testing.domains)."""
    held = DomainLease(1)
    yield held.id
    held.release()


@pytest.fixture
def domain_ids():
    """``domain_ids(n)``: n domain ids held by this test alone."""
    leases: list[DomainLease] = []

    def take(n: int) -> list[int]:
        leases.append(DomainLease(n))
        return leases[-1].ids
    yield take
    for held in leases:
        held.release()


def pytest_collection_modifyitems(config, items):
    """Every test that leases a ROS domain starts ROS processes or participants: it is a ``graph`` test (the fast
    tier, ``pytest -m "not graph and not slow" test``, leaves them out)."""
    for item in items:
        if {'domain_id', 'domain_ids'} & set(getattr(item, 'fixturenames', ())):
            item.add_marker(pytest.mark.graph)
