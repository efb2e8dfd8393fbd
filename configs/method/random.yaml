# Run only the random scorer (its parameters: scorers.random in nbv.yaml).
name: random
names: [random]
