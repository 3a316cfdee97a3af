"""Package list for setuptools; everything else is in pyproject.toml.

The built-in motion plugins live in the top-level ``plugins/`` directory and install as the import
package ``h5gym_plugins``; the built-in motion files of ``motions/`` install as ``h5gym_motions``.
pyproject.toml cannot map directories to other package names while finding the ``h5gym`` packages
automatically, so all are given here.
"""

from setuptools import find_namespace_packages, setup

setup(
    packages=[*find_namespace_packages(include=["h5gym", "h5gym.*"]), "h5gym_plugins", "h5gym_motions"],
    package_dir={"h5gym_plugins": "plugins", "h5gym_motions": "motions"},
    package_data={"h5gym_motions": ["*.yaml", "robots/*.yaml"]},
)
