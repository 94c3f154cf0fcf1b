"""Counts 256x256 mono8 images on /bench/image (reliable, depth 100) until SIGINT; prints stats."""

import json
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image


class Sink(Node):
    def __init__(self):
        super().__init__('bench_image_sink')
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.count = 0
        self.first = self.last = None
        self.frame_ids = set()
        self.create_subscription(Image, '/bench/image', self.on_image, qos)

    def on_image(self, msg):
        now = time.perf_counter()
        self.first = self.first or now
        self.last = now
        self.count += 1
        self.frame_ids.add(msg.header.frame_id)


def main():
    rclpy.init()
    node = Sink()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        span = (node.last - node.first) if node.count > 1 else 0.0
        sys.stdout.write(
            json.dumps({'received': node.count, 'unique': len(node.frame_ids), 'span_s': span})
            + '\n'
        )
        sys.stdout.flush()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
