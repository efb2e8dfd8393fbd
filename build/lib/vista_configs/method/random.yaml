# Uniformly random picks (the trial's own random stream).
random:
  _target_: vista.study.nbv.methods.random
