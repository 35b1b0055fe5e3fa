"""SIGINT and SIGTERM stop a node process between two callbacks, never inside one: a callback cut
short could leave a publication uncounted (`<node>.sent.json` against the bag) or a period
half published (`iasbrr_common.ros_io.run_nodes`)."""

import os
import signal

from iasbrr_common.ros_io import _note_signals


def test_a_signal_during_a_callback_lets_it_finish_and_is_noted():
    old = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        received = _note_signals()
        done = []

        def callback():
            done.append("published")
            os.kill(os.getpid(), signal.SIGINT)     # its handler runs before the next line
            done.append("counted")
            os.kill(os.getpid(), signal.SIGTERM)
            done.append("published the next")

        callback()
        assert done == ["published", "counted", "published the next"]
        assert received == [signal.SIGINT, signal.SIGTERM]
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
