"""Characterising the microrobot on the rig at hand: speed against rotation frequency with its
step-out (paper Fig. 8D), measured and fitted, so the loop's speed model is the robot's own."""
