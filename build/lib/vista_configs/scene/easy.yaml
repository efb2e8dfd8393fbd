# Paper's low-occlusion map: 2 x 2 rooms, the target visible from the start pose.
name: easy
layout:
  target: wagon
  difficulty: easy
  distance: any
