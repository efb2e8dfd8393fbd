# Run only the uniform scorer (its parameters: scorers.uniform in nbv.yaml).
name: uniform
names: [uniform]
