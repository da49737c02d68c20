"""Fixtures of the ecu tests."""

from __future__ import annotations

import pytest
from mr_synthetic import synthetic_arrays

from ecu.mr_model import MRInverseModel, model_from_arrays


@pytest.fixture(params=[False, True], ids=["const-denominator", "generic"])
def synthetic_model(request) -> MRInverseModel:
    upper, lower = synthetic_arrays(request.param)
    return model_from_arrays(upper, lower, i_max=3.5)
