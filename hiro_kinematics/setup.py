from glob import glob

from setuptools import find_packages, setup

package_name = "hiro_kinematics"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (f"share/{package_name}/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="HIRO Hand developers",
    maintainer_email="hiro-hand@example.org",
    description="HIRO Hand description, coupling, kinematics, workspace, URDF and fk_server.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "fk_server = hiro_kinematics.fk_server_node:main",
            "workspace = hiro_kinematics.workspace_cli:main",
            "export_urdf = hiro_kinematics.urdf:main",
        ]
    },
)
