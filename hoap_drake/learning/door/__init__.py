"""Thesis chapter 4: opening a door (GMR, behaviour selector, sequential imitation / innovation)."""
