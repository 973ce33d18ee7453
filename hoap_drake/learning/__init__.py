"""Learning from demonstration (thesis chapters 3 and 4): demos/, standup/ (ch. 3), door/ (ch. 4)."""
