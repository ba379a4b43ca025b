"""A small blocking ROS service client (``ros2 service call`` is not installed here), on its own rclpy context.

:func:`call` calls one service and returns its response; :func:`set_parameters` sets a node's parameters through
its standard ``<node>/set_parameters`` service.  Both raise :class:`ServiceError` with the service's name when it
does not answer within the timeout.
"""
from __future__ import annotations

import os
import time
from typing import Any

from msbs_core.errors import MsbsError


class ServiceError(MsbsError):
    """A service did not answer (not on the graph, or too slow)."""


def call(service: str, srv_type: Any, request: Any, timeout: float = 10.0, domain_id: int | None = None) -> Any:
    """Call ``service`` of type ``srv_type`` with ``request``; the response, or ServiceError after ``timeout`` s."""
    return call_many([(service, srv_type, request)], timeout, domain_id)[0]


def call_many(calls: list[tuple[str, Any, Any]], timeout: float = 10.0, domain_id: int | None = None) -> list[Any]:
    """Several calls in order on one node (discovery once); the responses in order."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    # the graph's nodes discover on this host only; so must the client, or it may never see them
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = rclpy.create_node(f'msbs_service_client_{os.getpid()}', context=ctx, start_parameter_services=False)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    deadline = time.monotonic() + timeout
    out = []
    try:
        for service, srv_type, request in calls:
            client = node.create_client(srv_type, service)
            while not client.service_is_ready():
                if time.monotonic() > deadline:
                    raise ServiceError(f'{service}: no such service on ROS domain '
                                       f'{domain_id if domain_id is not None else os.environ.get("ROS_DOMAIN_ID", 0)} '
                                       f'after {timeout:g} s (is the graph running?)')
                executor.spin_once(timeout_sec=0.05)
            future = client.call_async(request)
            while not future.done():
                if time.monotonic() > deadline:
                    raise ServiceError(f'{service}: no answer within {timeout:g} s')
                executor.spin_once(timeout_sec=0.05)
            out.append(future.result())
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return out


def parameter_request(values: dict[str, Any]):
    """A ``rcl_interfaces/srv/SetParameters`` request setting ``values`` (bool, int, float or str each)."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    return SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
