"""Echo node for the round-trip benchmark: /bench/ping -> /bench/pong (plain rclpy)."""

import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


class Echo(Node):
    def __init__(self):
        super().__init__('bench_echo')
        self.pub = self.create_publisher(PoseStamped, '/bench/pong', 10)
        self.create_subscription(PoseStamped, '/bench/ping', self.pub.publish, 10)


def main():
    rclpy.init()
    node = Echo()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
