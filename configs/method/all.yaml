# Every method in one process (the default demo); the initial training phase is shared.
name: all
names: [vista, fisherrf, bayesrays, random, uniform]
