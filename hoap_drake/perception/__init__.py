"""Perception (thesis 6.2): the room camera, the point-cloud pipeline, the environment file and
the PerceptionFrontEnd system."""
