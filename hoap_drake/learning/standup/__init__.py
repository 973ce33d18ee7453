"""Thesis chapter 3: standing up from a chair by reward imitation and innovation."""
