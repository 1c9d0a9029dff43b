from glob import glob

from setuptools import find_packages, setup

package_name = "hiro_teach"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml", "README.md"]),
        (f"share/{package_name}/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="HIRO Hand developers",
    maintainer_email="hiro-hand@example.org",
    description="Record hand-over-hand demonstrations to rosbag2 (crash-safe) and replay them.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "recorder = hiro_teach.recorder_node:main",
            "teach = hiro_teach.teach:main",
            "replay = hiro_teach.replay_node:main",
            "episodes = hiro_teach.tools:episodes_main",
            "recover = hiro_teach.tools:recover_main",
            "export_csv = hiro_teach.tools:export_csv_main",
        ]
    },
)
