"""Conflict-resolution service (CR-S): ``ResolveConflict`` -> one separation face per step.

The node converts the request into a :class:`~l2f_deconflict.case.ConflictCase`, asks the
configured policy for decisions and answers; the ``lstm`` policy reads the model file of
the ``lstm_model_path`` parameter (empty: the shipped model). A policy that fails or
raises is replaced by the fallback policy within the same call, and the answer names the
policy that actually answered. A malformed request is answered with ``success = false``
and a message naming the offending field; the node logs it and keeps serving.
"""

from __future__ import annotations

import time

import numpy as np
from l2f_interfaces.srv import ResolveConflict
from rclpy.node import Node

from l2f_core.geometry import NUM_FACES
from l2f_core.model import DoubleIntegrator
from l2f_core.ros.node_main import run_node
from l2f_core.ros.parameters import ParameterBinding
from l2f_deconflict.case import head_on_case
from l2f_deconflict.nodes.conversions import case_from_lookaheads
from l2f_deconflict.nodes.resolution_server_parameters import RESOLUTION_SERVER_PARAMETERS
from l2f_deconflict.registry import LEARNED_POLICIES, make_policy


class ConflictResolutionServer(Node):
    """Serves ``resolve_conflict`` (relative name; the fleet runs it in namespace ``/l2f``)."""

    def __init__(self, **node_options) -> None:
        super().__init__("conflict_resolution_server", **node_options)
        values = ParameterBinding(self, RESOLUTION_SERVER_PARAMETERS).values
        self._policy_name = values["policy"]
        self._fallback_name = values["fallback_policy"]
        self._model_bounds = (values["u_max"], values["v_max"])
        self._seed = values["seed"]
        model_path = values["lstm_model_path"]
        self._learned_options = {"model_path": model_path} if model_path else {}
        self._policies: dict[tuple[str, float], object] = {}
        # Build the default policies now so a bad name fails at start-up, not mid-flight,
        # and answer one conflict with each: the LSTM's first forward pass costs 12 ms
        # against 2 ms later, which the first request of a flight should not pay.
        for param, name in (
            ("policy", self._policy_name),
            ("fallback_policy", self._fallback_name),
        ):
            try:
                self._policy(name, 0.1).decide(head_on_case())
            except ValueError as exc:
                raise ValueError(f"parameter {param}: {exc}") from None
        self._service = self.create_service(ResolveConflict, "resolve_conflict", self._on_request)
        self.get_logger().info(
            f"serving {self._service.srv_name} with policy {self._policy_name!r} "
            f"(fallback {self._fallback_name!r})"
        )

    def _policy(self, name: str, dt: float):
        key = (name, dt)
        if key not in self._policies:
            model = DoubleIntegrator(
                dt=dt, u_max=self._model_bounds[0], v_max=self._model_bounds[1]
            )
            options = self._learned_options if name in LEARNED_POLICIES else {}
            self._policies[key] = make_policy(name, model, seed=self._seed, **options)
        return self._policies[key]

    def _on_request(self, request, response):
        start = time.perf_counter()
        try:
            case = case_from_lookaheads(request.low, request.high, request.delta)
        except ValueError as exc:
            response.success = False
            response.message = f"invalid request: {exc}"
            self.get_logger().warning(response.message)
            return response
        wanted = request.policy or self._policy_name
        decisions, answered, why = None, wanted, ""
        try:
            decisions = np.asarray(self._policy(wanted, case.dt).decide(case))
        except Exception as exc:  # noqa: BLE001 - any policy failure must fall back, not crash
            why = f"policy {wanted!r} failed ({exc}); the fallback answered"
            self.get_logger().warning(why)
        if decisions is not None and not _valid(decisions, case.n_steps):
            why = f"policy {wanted!r} gave invalid decisions; the fallback answered"
            decisions = None
        if decisions is None:
            answered = self._fallback_name
            try:
                decisions = np.asarray(self._policy(answered, case.dt).decide(case))
            except Exception as exc:  # noqa: BLE001 - answer the failure, keep serving
                response.success = False
                response.message = f"{why}; fallback {answered!r} failed too: {exc}"
                self.get_logger().warning(response.message)
                return response
        response.success = True
        response.message = why  # empty when the policy asked for answered
        response.decisions = [int(d) for d in decisions]
        response.policy = answered
        response.compute_time_s = time.perf_counter() - start
        return response


def _valid(decisions: np.ndarray, n_steps: int) -> bool:
    return (
        decisions.shape == (n_steps + 1,)
        and np.all(decisions >= 0)
        and np.all(decisions < NUM_FACES)
    )


def main(args=None) -> None:
    """Run the node until shutdown."""
    run_node(ConflictResolutionServer, args)


if __name__ == "__main__":
    main()
