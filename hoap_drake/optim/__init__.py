"""Optimisation over Drake ``MathematicalProgram``s: Differential Evolution and local refinement.

- ``de``: solve a ``MathematicalProgram`` with scipy's ``differential_evolution`` (the global
  search the thesis uses in chapters 3-5), costs and constraints evaluated over the whole
  population at once where the program says how (``add_vectorized_cost`` /
  ``add_vectorized_constraint``), and refine the answer with a Drake NLP solver
  (``refine_with_nlp``).
"""

from hoap_drake.optim.de import (
    DeOptions,
    DeResult,
    InfeasibleProgramError,
    RefineResult,
    RowCache,
    add_vectorized_constraint,
    add_vectorized_cost,
    evaluate_population,
    refine_with_nlp,
    solve_de,
)

__all__ = [
    "DeOptions",
    "DeResult",
    "InfeasibleProgramError",
    "RefineResult",
    "RowCache",
    "add_vectorized_constraint",
    "add_vectorized_cost",
    "evaluate_population",
    "refine_with_nlp",
    "solve_de",
]
