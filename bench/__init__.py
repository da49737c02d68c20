"""Benchmarks of the HIL bench: real-time quality, peers, bus latency, soak, FMU cost.

Each module is a script with ``main(argv)`` (``python -m bench.<name> --help``) and a
function returning its figures as a dict; ``python -m bench.run_all`` regenerates
``docs/benchmarks.md``. Not run by CI's tests except as smoke tests on tiny sizes.
"""
