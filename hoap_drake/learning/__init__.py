"""Learning from demonstration: demos/ (shared), standup/ (thesis ch. 3), door/ (ch. 4)."""
