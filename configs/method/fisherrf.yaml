# Run only the fisherrf scorer (its parameters: scorers.fisherrf in nbv.yaml).
name: fisherrf
names: [fisherrf]
