"""``python -m nodes.standby MODULE ARG...``: a node process kept warm by ``railvib up``.

Imports MODULE (the interpreter, numpy, rclpy: about 1 s) and waits; a line ``go`` on stdin runs
``MODULE.main([MODULE, ARG...])`` as ``python -m MODULE ARG...`` would; end of input exits 0.
So a crashed sensor driver is back in the DDS start time (~0.1 s) instead of a fresh start's ~1 s,
and its device loses that much less data.
"""
import importlib
import signal
import sys


def main() -> int:
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # stopped while waiting: quietly (the node installs its own)
    module = importlib.import_module(sys.argv[1])
    if sys.stdin.readline().strip() != "go":
        return 0
    return module.main([sys.argv[1], *sys.argv[2:]])


if __name__ == "__main__":
    sys.exit(main())
