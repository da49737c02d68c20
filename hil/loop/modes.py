"""The names of the loop's modes, for the command line and the config without loading the
loop (a leaf, no imports): how an offline run steps and how a late real-time tick treats an
ECU behind it. The scheduler's overrun strategies stay with it (:mod:`hil.loop.scheduler`)."""

#: How an offline run steps (``--offline-loop``), the default first: compiled where that gives
#: the Python loop's rows (auto), or the Python loop always (the reference).
OFFLINE_LOOPS = ("auto", "python")
#: How a late tick treats an ECU behind it (``--catch-up``), the default first: it waits while
#: the ECU is more than ``catch_up_lag`` frames behind, runs at once, or waits every tick.
CATCH_UP_MODES = ("wait", "race", "lockstep")
