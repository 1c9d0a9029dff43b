"""Root pytest configuration: ROS isolation for every test, and the process harness.

Importing this file (pytest does so before any test module) pins discovery to this machine
and gives the test session its own ROS_DOMAIN_ID (reserved by a lock file, so two sessions on
one machine never share one) and no DDS traffic leaves loopback.
"""

from __future__ import annotations

from hiro_msgs_py.ros_isolation import isolate

isolate("HIRO_TEST_DOMAIN_ID")

pytest_plugins = ["tests.harness"]
