"""Prolog rules over the knowledge base: feasibility with explanations, action sequences,
task specs (``robohow.pl``, asked through :class:`knowledge.reasoner.Reasoner`)."""
from .reasoner import (
    ActionVerdict,
    Feasibility,
    InfeasibleTaskError,
    PrologUnavailableError,
    Reasoner,
    render_chain,
)

__all__ = ["ActionVerdict", "Feasibility", "InfeasibleTaskError", "PrologUnavailableError",
           "Reasoner", "render_chain"]
