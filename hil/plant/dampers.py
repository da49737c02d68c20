"""The dampers a run can give the plant (``--damper``): the value of the embedded plant's
``damper_mode`` parameter for each, and the input role each drives. A leaf (no imports), so
that the command line and the config know the names without loading the plant."""

#: The embedded plant's damper modes (its ``damper_mode`` parameter).
DAMPERS = {"passive": 0, "ideal": 1, "mr": 2}
#: Which input role each damper of the bench drives.
DAMPER_INPUT = {"passive": None, "ideal": "c_cmd", "mr": "current"}
