"""The suspension ECU: what would run on the real controller.

Control laws (``ecu.laws``), state estimation (``ecu.estimation``), the polynomial MR damper
model and its inverse (``ecu.mr_model``, coefficients in ``ecu/data``), their fit
(``ecu.mr_fit``), one tick of computation (``ecu.core.EcuCore``, built by
``ecu.factory.build_core``) and the CAN node ``ecu-run`` (``ecu.node``, ``ecu.cli``).
It never imports the bench (``hil``); the CAN database is shared through ``can_protocol``.
"""
