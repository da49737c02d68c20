"""ECU regression from a recorded run: ``hil-run replay RUN_FOLDER``.

The Sensors (and SensorsTrueVel, BenchStatus) frames of a run's CAN trace are fed to an ECU
in their recorded order and timing, and the ECU's answers are compared, frame by frame, with
the CurrentCommand frames the run recorded:

- :mod:`hil.replay.recording`: the run folder (its config, its trace, the ECU it ran with);
- :mod:`hil.replay.answers`: which command answered which sensor frame (the echoed counter);
- :mod:`hil.replay.drivers`: the ECU's own code in this process on the recorded clock
  (``in-process``), or a real ECU on a bus, paced on the wall clock (``external``);
- :mod:`hil.replay.compare`: the differences, the first mismatch and the verdict
  (identical / within tolerance / different), ``replay.json`` and ``replay.csv``.
"""
