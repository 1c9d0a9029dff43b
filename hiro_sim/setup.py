from glob import glob

from setuptools import find_packages, setup

package_name = "hiro_sim"
model_dir = "models/hiro_hand"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml", "README.md"]),
        (f"share/{package_name}/config", glob("config/*.yaml")),
        (f"share/{package_name}/{model_dir}", glob(f"{model_dir}/*.xml") + glob(f"{model_dir}/*.md")),
        (f"share/{package_name}/{model_dir}/assets", glob(f"{model_dir}/assets/*")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="HIRO Hand developers",
    maintainer_email="hiro-hand@example.org",
    description="MuJoCo simulation of the HIRO Hand behind the driver's ROS interface.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim = hiro_sim.sim_node:main",
            "generate_model = hiro_sim.model_builder:main",
            "wearer = hiro_sim.wearer_node:main",
            "closed_loop = hiro_sim.closed_loop_node:main",
            "repeatability = hiro_sim.experiments.repeatability:main",
            "fingertip_force = hiro_sim.experiments.fingertip_force:main",
            "bottle_lift = hiro_sim.experiments.bottle_lift:main",
            "grasp_taxonomy = hiro_sim.experiments.grasp_taxonomy:main",
            "teach_replay = hiro_sim.experiments.teach_replay:main",
            "typing_great = hiro_sim.experiments.typing_great:main",
            "physical_experiments = hiro_sim.experiments.physical:main",
        ]
    },
)
