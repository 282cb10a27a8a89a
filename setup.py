"""Maps the stage folders at the repository's top into the one ``tacit`` namespace.

``tacit/`` is the package ``tacit`` (API and command line); ``core/``, ``perception/``,
``features/``, ``reconstruction/`` and ``robots/`` install as ``tacit.core``, ... with every
subpackage found in them; nothing else is installed at top level. Everything else is in
pyproject.toml.
"""

from setuptools import find_packages, setup

STAGES = ("core", "perception", "features", "reconstruction", "robots")

packages = find_packages(include=["tacit", "tacit.*"])
package_dir = {"tacit": "tacit"}
for stage in STAGES:
    packages += [f"tacit.{stage}"] + [f"tacit.{stage}.{sub}" for sub in find_packages(stage)]
    package_dir[f"tacit.{stage}"] = stage

setup(packages=packages, package_dir=package_dir)
