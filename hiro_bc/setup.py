from glob import glob

from setuptools import find_packages, setup

package_name = "hiro_bc"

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
    description="Behaviour cloning for the HIRO Hand (dataset, CNN, train, evaluate, policy node).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "train = hiro_bc.train_cli:main",
            "evaluate = hiro_bc.evaluate_cli:main",
            "policy = hiro_bc.policy_node:main",
            "export_lerobot = hiro_bc.export_lerobot_cli:main",
            "paper_table = hiro_bc.paper_table:main",
        ]
    },
)
