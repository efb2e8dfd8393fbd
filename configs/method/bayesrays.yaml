# Run only the bayesrays scorer (its parameters: scorers.bayesrays in nbv.yaml).
name: bayesrays
names: [bayesrays]
