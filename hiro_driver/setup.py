from glob import glob

from setuptools import find_packages, setup

package_name = "hiro_driver"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml", "README.md"]),
        (f"share/{package_name}/config", glob("config/*.yaml")),
        (f"share/{package_name}/doc", glob("doc/*.md")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="HIRO Hand developers",
    maintainer_email="hiro-hand@example.org",
    description="HIRO Hand hardware driver: serial protocol, MCU emulator, PID and the driver node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "driver = hiro_driver.driver_node:main",
            "mcu_emulator = hiro_driver.emulator:main",
            "calibrate = hiro_driver.calibrate:main",
            "set_mode = hiro_driver.set_mode_cli:main",
        ]
    },
)
