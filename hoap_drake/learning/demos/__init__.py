"""Demonstration readers and generators shared by chapters 3 and 4."""
