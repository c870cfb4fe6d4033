"""Test program that ignores SIGINT (a badly behaved node), to test shutdown escalation.

Not a Node on purpose: the launcher must be able to stop any program.
"""
from __future__ import annotations

import signal
import sys
import time

if __name__ == "__main__":
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    print("stubborn: ignoring SIGINT", flush=True)
    while True:
        time.sleep(0.1)
        sys.stdout.flush()
