# Paper's high-occlusion map: 2 x 2 rooms, walls and furniture hide the target from the start.
name: hard
layout:
  target: wagon
  difficulty: hard
  distance: any
