"""Package layout that pyproject.toml cannot express: configs/ installs as the package `vista_configs`.

The Hydra configs stay at the top of the repository (configs/, as the layout promises) and ship
inside the wheel, so a non-editable install runs `python -m experiments.nbv` from any folder;
`vista.study.configs.config_dir()` finds the checkout's folder first, else the installed copy.
Everything else (metadata, dependencies) is in pyproject.toml.
"""

from setuptools import find_packages, setup

setup(
    packages=find_packages(include=["vista", "vista.*", "vista_kernels", "vista_kernels.*", "experiments", "experiments.*"])
    + ["vista_configs"],
    package_dir={"vista_configs": "configs"},
    package_data={"vista_configs": ["*.yaml", "*/*.yaml", "*/*/*.yaml"],
                  "vista": ["explore/*.json"]},  # the explore study's cached text embeddings
)
