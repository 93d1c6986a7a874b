"""The documented scene of the example: a 10 m x 10 m yard, a wall with a 2 m gap, two more obstacles."""
from planner import Disc, Obstacle, Scene

SCENE = Scene(
    bounds=(0.0, 10.0, 0.0, 10.0),
    start=(1.0, 5.0, 0.0),                 # facing east, halfway up the west side
    goal=(9.0, 5.0),
    goal_radius=0.6,
    obstacles=(
        Obstacle.box(3.0, 0.0, 4.0, 4.0),                      # the wall south of the gap
        Obstacle.box(3.0, 6.0, 4.0, 10.0),                     # the wall north of the gap
        Obstacle.polygon([(6.0, 3.5), (7.5, 5.0), (6.0, 6.5)]),  # a wedge in front of the goal
        Obstacle.box(6.5, 0.5, 8.5, 2.0),                      # a block in the south-east
    ),
)

# The same yard with round obstacles (other agents, trees, bollards), bounded through the spec's polynomial
# `disc` constraint (car_discs.yaml) instead of half-spaces.
DISC_SCENE = Scene(
    bounds=(0.0, 10.0, 0.0, 10.0),
    start=(1.0, 5.0, 0.0),
    goal=(9.0, 5.0),
    goal_radius=0.6,
    obstacles=(
        Disc((3.5, 2.2), 1.4),
        Disc((3.5, 7.8), 1.4),
        Disc((6.6, 5.0), 0.8),
        Disc((7.5, 1.2), 0.8),
    ),
)
