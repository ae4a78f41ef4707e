"""The closed-loop navigator (paper Algorithm 2, Fig. 1): global replanning, the switch to local
escape, steering and the collision veto."""
