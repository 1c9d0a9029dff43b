"""Root pytest configuration: ROS isolation for every test, and the process harness.

Importing this file (pytest does so before any test module) pins discovery to this machine
and gives the test session its own ROS_DOMAIN_ID, so parallel runs never see each other and
no DDS traffic leaves loopback.
"""

from __future__ import annotations

import os

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)
if "HIRO_TEST_DOMAIN_ID" in os.environ:
    os.environ["ROS_DOMAIN_ID"] = os.environ["HIRO_TEST_DOMAIN_ID"]
else:
    # 1..100: valid on Linux with the default port mapping; derived from the pid so that two
    # sessions started side by side differ.
    os.environ["ROS_DOMAIN_ID"] = str(1 + os.getpid() % 100)

pytest_plugins = ["tests.harness"]
