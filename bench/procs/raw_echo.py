"""Echo for the raw-zenoh baseline: key bench/ping -> bench/pong, payload untouched.

With --handoff the zenoh callback only queues the payload and the main thread re-publishes
it, the thread structure an executor has (callbacks run in spin, not on zenoh's thread).
"""

import contextlib
import queue
import signal
import sys
import threading

import zenoh

from rclpy_zenoh import session as zsession


def main():
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    s = zenoh.open(zsession.session_config())
    pub = s.declare_publisher('bench/pong')
    if '--handoff' in sys.argv:
        q: queue.SimpleQueue = queue.SimpleQueue()
        s.declare_subscriber('bench/ping', lambda sample: q.put(sample.payload.to_bytes()))
        print('ready', flush=True)
        while not stop.is_set():
            with contextlib.suppress(queue.Empty):
                pub.put(q.get(timeout=0.2))
    else:
        s.declare_subscriber('bench/ping', lambda sample: pub.put(sample.payload.to_bytes()))
        print('ready', flush=True)
        stop.wait()
    s.close()


if __name__ == '__main__':
    main()
