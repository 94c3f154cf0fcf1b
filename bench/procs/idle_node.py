"""An idle node (for the memory figure): one publisher, one subscription, spins."""

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from std_msgs.msg import String


def main():
    rclpy.init()
    node = Node('bench_idle')
    node.create_publisher(String, '/bench/idle', 10)
    node.create_subscription(String, '/bench/idle_in', lambda m: None, 10)
    print('ready', flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
