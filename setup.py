"""Package list for setuptools; everything else is in pyproject.toml.

The built-in motion plugins live in the top-level ``plugins/`` directory and install as the import
package ``h5gym_plugins``. pyproject.toml cannot map a directory to another package name while
finding the ``h5gym`` packages automatically, so both are given here.
"""

from setuptools import find_namespace_packages, setup

setup(
    packages=[*find_namespace_packages(include=["h5gym", "h5gym.*"]), "h5gym_plugins"],
    package_dir={"h5gym_plugins": "plugins"},
)
