# Run only the vista scorer (its parameters: scorers.vista in nbv.yaml).
name: vista
names: [vista]
