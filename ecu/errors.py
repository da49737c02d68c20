"""Exceptions of the ``ecu`` package.

One tree, rooted at :class:`EcuError`::

    EcuError
     +-- ParameterError        (also a ValueError)   bad physical parameter or law option
     +-- UnknownLawError       (also a ValueError)   make_law() got a name it does not know
     +-- UnknownEstimatorError (also a ValueError)   make_estimator() got an unknown kind
     +-- MeasurementError      (also a ValueError)   missing or non-finite sensor value
     +-- CoefficientFileError                        MR coefficient file unreadable / invalid
     +-- FitError                                    MR characterization fit impossible
"""

from __future__ import annotations


class EcuError(Exception):
    """Base class of every error raised by the ``ecu`` package."""


class ParameterError(EcuError, ValueError):
    """A physical parameter or a control-law option is out of its valid range."""


class UnknownLawError(EcuError, ValueError):
    """A control-law name is not one of :data:`ecu.laws.LAW_NAMES`."""


class UnknownEstimatorError(EcuError, ValueError):
    """An estimator kind is not one of :data:`ecu.estimation.ESTIMATOR_KINDS`."""


class MeasurementError(EcuError, ValueError):
    """A measurement is missing a signal or holds a non-finite value."""


class CoefficientFileError(EcuError):
    """The MR coefficient file cannot be read, does not parse or is incomplete."""


class FitError(EcuError):
    """The MR model cannot be fitted to the given characterization data."""
