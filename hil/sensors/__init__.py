"""The sensors of the car, between the plant's outputs and the Sensors frame: what they add
(noise, bias, anti-alias filter, converter range and step, sampling jitter, dropout), the
presets ``perfect``, ``typical`` and ``worst``, and TOML files for one's own (docs/sensors.md).
"""

from hil.sensors.front_end import SensorFrontEnd, front_end_for, report_sensors, sensors_part
from hil.sensors.spec import EFFECTS, PRESETS, ChannelSpec, Dropout, SensorModel, sensor_model

__all__ = ["EFFECTS", "PRESETS", "ChannelSpec", "Dropout", "SensorFrontEnd", "SensorModel",
           "front_end_for", "report_sensors", "sensor_model", "sensors_part"]
