"""Calling a ROS 2 service from a script or the command line (``ros2 service call`` is not available here).

``call('/msbs_bag_player/pause', 'std_srvs/srv/Trigger')`` creates a short-lived node on its own context (the
domain from ``ROS_DOMAIN_ID``), waits for the service, sends the request and returns the response; with
``node=`` it calls from an existing node instead. Used by ``msbs bag ctl``; meant for the simulation controls too.
"""
from __future__ import annotations

import importlib
import os
import time
from typing import Any

from msbs_core.errors import MsbsError

from msbs_ros import transport

__all__ = ['ServiceError', 'call', 'call_many', 'parameter_request', 'service_class', 'service_name']


class ServiceError(MsbsError):
    """A service call that could not be made or answered: ``<service>: <problem>``."""

    def __init__(self, service: str, problem: str) -> None:
        self.service, self.problem = service, problem
        super().__init__(f'{service}: {problem}')


def service_name(node: str, service: str) -> str:
    """``/node/service`` from a node name (with or without namespace) and a service name relative to it."""
    return f'/{node.strip("/")}/{service.strip("/")}'


def service_class(srv_type: str | type) -> type:
    """The rclpy service class of ``pkg/srv/Name`` (or the class itself); ServiceError if not installed."""
    if not isinstance(srv_type, str):
        return srv_type
    parts = srv_type.split('/')
    if len(parts) != 3 or parts[1] != 'srv' or not all(parts):
        raise ServiceError(srv_type, 'not a pkg/srv/Name service type')
    try:
        return getattr(importlib.import_module(f'{parts[0]}.srv'), parts[2])
    except (ImportError, AttributeError):
        raise ServiceError(srv_type, 'service type is not installed') from None


def call(service: str, srv_type: str | type, request: Any = None, timeout: float = 10.0, *,
         node: Any = None, domain_id: int | None = None) -> Any:
    """Call ``service`` and return its response.

    Args:
        service: the service name, e.g. ``/msbs_bag_player/pause`` (see :func:`service_name`).
        srv_type: ``pkg/srv/Name`` or the service class.
        request: the request (default: an empty ``srv_type.Request()``).
        timeout: seconds to wait for the service to appear and answer, together.
        node: an rclpy node to call from (it must not be spun by another thread); default a temporary node.
        domain_id: ROS domain of the temporary node (default ``ROS_DOMAIN_ID``).
    Raises:
        ServiceError: no such service within ``timeout``, or no answer.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    cls = service_class(srv_type)
    request = cls.Request() if request is None else request
    deadline = time.monotonic() + timeout
    own = node is None
    context = None
    if own:
        # the graph's nodes discover on this host only; so must the client, or it may never see them
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        transport.configure()
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain_id)
        node = rclpy.create_node(f'msbs_service_client_{os.getpid()}', context=context,
                                 start_parameter_services=False)
    client = node.create_client(cls, service)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        while not client.wait_for_service(timeout_sec=0.1):
            if time.monotonic() > deadline:
                raise ServiceError(service, f'no such service within {timeout:g} s (is the node running, on '
                                            f'ROS_DOMAIN_ID={node.context.get_domain_id()}?)')
        future = client.call_async(request)
        executor.spin_until_future_complete(future, timeout_sec=max(0.0, deadline - time.monotonic()))
        if not future.done():
            client.remove_pending_request(future)
            raise ServiceError(service, f'no answer within {timeout:g} s')
        if future.exception() is not None:
            raise ServiceError(service, f'call failed: {future.exception()}')
        return future.result()
    finally:
        executor.remove_node(node)
        executor.shutdown(timeout_sec=0.5)
        node.destroy_client(client)
        if own:
            node.destroy_node()
            rclpy.try_shutdown(context=context)


def call_many(calls: list[tuple[str, Any, Any]], timeout: float = 10.0, domain_id: int | None = None) -> list[Any]:
    """Several calls in order from one temporary node (discovery once); the responses in order."""
    import rclpy

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    transport.configure()
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node(f'msbs_service_client_{os.getpid()}', context=context, start_parameter_services=False)
    deadline = time.monotonic() + timeout
    try:
        return [call(service, srv_type, request, max(0.1, deadline - time.monotonic()), node=node)
                for service, srv_type, request in calls]
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def parameter_request(values: dict[str, Any]):
    """A ``rcl_interfaces/srv/SetParameters`` request setting ``values`` (bool, int, float or str each)."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    return SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
