"""The Hydra configs (YAML) of the VISTA experiments; a wheel installs them as `vista_configs`."""
