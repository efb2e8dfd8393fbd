# Two rooms side by side: small enough for a 30-frame CPU capture in a few seconds.
# `layout` overrides vista.sim.layout.SceneLayout fields (see its docstring for all of them).
name: default
layout:
  target: wagon       # ladder, sofa, wagon, person, chair, table, plant, traffic cone, shelf, box
  difficulty: any     # any, easy (target visible from the start), hard (hidden)
  distance: any       # any, close, medium, far (shortest collision-free path length)
