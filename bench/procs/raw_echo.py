"""Echo for the raw-zenoh baseline: key bench/ping -> bench/pong, payload untouched."""

import signal
import threading

import zenoh

from rclpy_zenoh import session as zsession


def main():
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    s = zenoh.open(zsession.session_config())
    pub = s.declare_publisher('bench/pong')
    s.declare_subscriber('bench/ping', lambda sample: pub.put(sample.payload.to_bytes()))
    print('ready', flush=True)
    stop.wait()
    s.close()


if __name__ == '__main__':
    main()
