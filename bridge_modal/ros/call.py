"""Services and lifecycle transitions from the command line without ros2cli (which is not on
PyPI): ``bridge-modal call SERVICE`` for a std_srvs/Trigger service, ``bridge-modal lifecycle
NODE TRANSITION`` for a managed node. Each call is one short-lived rclpy node."""

from __future__ import annotations

from bridge_modal.errors import BridgeModalError

#: Transition names as ros2cli spells them → lifecycle_msgs/Transition ids.
TRANSITIONS = {"configure": "TRANSITION_CONFIGURE", "cleanup": "TRANSITION_CLEANUP",
               "activate": "TRANSITION_ACTIVATE", "deactivate": "TRANSITION_DEACTIVATE",
               "shutdown": None}
#: The state each transition leads to.
TARGETS = {"configure": "inactive", "cleanup": "unconfigured", "activate": "active",
           "deactivate": "inactive", "shutdown": "finalized"}


def _call(srv_type, name: str, request, timeout_s: float, idempotent: bool = False):
    """One call of service ``name``: the response (BridgeModalError when no server answers
    within ``timeout_s`` seconds). A server seen is not yet one that sees this client's
    response reader (DDS discovers endpoint by endpoint), and a request sent in that gap is
    carried out but never answered: an ``idempotent`` request is simply sent again; any
    other waits a second for discovery to settle and is sent once."""
    import time

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    rclpy.init(args=None)
    try:
        node = rclpy.create_node("bridge_modal_call")
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        client = node.create_client(srv_type, name)
        start = time.monotonic()
        if not client.wait_for_service(timeout_sec=timeout_s):
            raise BridgeModalError(f"service {name!r}: no server answered within "
                                   f"{timeout_s:g} s (is the node running, on this "
                                   "ROS_DOMAIN_ID?)")
        if not idempotent:
            executor.spin_once(timeout_sec=0.0)
            settle = time.monotonic() + 1.0
            while time.monotonic() < settle:
                executor.spin_once(timeout_sec=0.1)
        while True:
            left = timeout_s - (time.monotonic() - start)
            future = client.call_async(request)
            executor.spin_until_future_complete(
                future, timeout_sec=min(2.0, max(left, 0.1)) if idempotent else max(left, 0.1))
            if future.done() and future.result() is not None:
                return future.result()
            client.remove_pending_request(future)
            if not idempotent or time.monotonic() - start >= timeout_s:
                raise BridgeModalError(f"service {name!r}: no answer within {timeout_s:g} s")
    finally:
        rclpy.try_shutdown()


def call_trigger(name: str, timeout_s: float = 10.0) -> tuple[bool, str]:
    """Call a std_srvs/Trigger service: (success, message)."""
    from std_srvs.srv import Trigger
    r = _call(Trigger, name, Trigger.Request(), timeout_s)
    return bool(r.success), str(r.message)


def lifecycle(node: str, transition: str, timeout_s: float = 10.0) -> tuple[bool, str]:
    """Ask managed node ``node`` (its full name, e.g. /bridge_modal_monitor) for
    ``transition`` (configure, activate, deactivate, cleanup, shutdown) or its state
    ("get"): (success, the state after)."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState
    node = node if node.startswith("/") else "/" + node
    if transition == "get":
        r = _call(GetState, f"{node}/get_state", GetState.Request(), timeout_s,
                  idempotent=True)
        return True, r.current_state.label
    if transition not in TRANSITIONS:
        raise BridgeModalError(f"transition: expected get or one of {', '.join(TRANSITIONS)}, "
                               f"got {transition!r}")
    state = lifecycle(node, "get", timeout_s)[1]
    key = TRANSITIONS[transition] or {"unconfigured": "TRANSITION_UNCONFIGURED_SHUTDOWN",
                                      "inactive": "TRANSITION_INACTIVE_SHUTDOWN",
                                      "active": "TRANSITION_ACTIVE_SHUTDOWN"}.get(state)
    if key is None:
        return False, state
    req = ChangeState.Request()
    req.transition.id = getattr(Transition, key)
    try:
        ok = bool(_call(ChangeState, f"{node}/change_state", req, timeout_s).success)
    except BridgeModalError:
        # Unanswered (a request in the discovery gap is carried out, its answer lost): the
        # state says whether it happened.
        after = lifecycle(node, "get", timeout_s)[1]
        return after == TARGETS[transition] and after != state, after
    return ok, lifecycle(node, "get", timeout_s)[1]
