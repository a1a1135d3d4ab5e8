"""The ROS 2 edge: the only code in digsite that imports rclpy (lazily, inside functions).

``conversions`` turns digsite's types into ROS 2 messages and back (it needs neither rclpy nor
the message packages), ``qos`` and ``topics`` state the QoS and names of every topic,
``runtime.RosRuntime`` owns a context, a node and the executor thread, ``machine.RosMachine``
implements the ``Machine`` port over topics, ``sim_node.SimNode`` serves a simulated machine on
the same topics and ``executive_node.ExecutivePublisher`` publishes the plan, tree and status.
"""
