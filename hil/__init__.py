"""The HIL test bench: real-time loop, fmpy adapter, roads, recording, metrics, ``hil-run``.

The library entry point is :func:`hil.run.execute` with a :class:`hil.config.RunConfig`.
"""
