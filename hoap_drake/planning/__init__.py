"""Planning (thesis 6.3): the COM path through the perceived room (Bi-RRT), footstep-ready."""
