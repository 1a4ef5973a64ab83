from setuptools import setup

package_name = "my_controller"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name],
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="you",
    maintainer_email="you@example.com",
    description="Minimal external turbine controller for wt_drivetrain (documented topics only)",
    license="Apache-2.0",
    entry_points={"console_scripts": ["controller_node = my_controller.node:main"]},
)
