"""The wheel's packages, which pyproject.toml cannot list: those found under ``vservo_sim/``, and the shipped
data, mapped from the repository's top-level folders into the package: ``scenarios/`` as
``vservo_sim/_data/scenarios`` and ``models/`` (robots, meshes, scenes) as ``vservo_sim/_data/models``.
``vservo_sim/resources.py`` reads them there, or in a checkout where they are."""

from setuptools import find_namespace_packages, find_packages, setup
from setuptools.command.build_py import build_py

#: The folders of shipped data and the files of each that are data.
DATA = {"scenarios": ["*.toml"], "models": ["*.xml", "*.stl", "*.md"]}

data_packages = {f"vservo_sim._data.{top}": top for top in DATA}
for top in DATA:  # every sub-folder (models/scenes, models/ur5/meshes, ...) is a package of data
    data_packages |= {f"vservo_sim._data.{top}.{sub}": f"{top}/{sub.replace('.', '/')}"
                      for sub in find_namespace_packages(top, exclude=["__pycache__", "*.__pycache__"])}


class DataWithoutScripts(build_py):
    """The data folders' files only: not the scripts beside them (models/make_*.py, which generate the models)."""

    def find_package_modules(self, package, package_dir):
        return [] if package in data_packages else super().find_package_modules(package, package_dir)


setup(
    packages=find_packages(include=["vservo_sim", "vservo_sim.*"]) + sorted(data_packages),
    package_dir=data_packages,
    package_data={name: DATA[name.split(".")[2]] for name in data_packages},
    cmdclass={"build_py": DataWithoutScripts},
)
