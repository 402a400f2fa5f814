"""Robotiq 2F-85 drivers behind one ``[0, 0.085] m`` gripper-width interface (``GripperBackend``)."""
