"""Prolog rules over the knowledge base: feasibility with explanations, action sequences,
task specs (``robohow.pl``, asked through :class:`knowledge.reasoner.Reasoner`)."""
from .reasoner import (  # noqa: F401
    ActionVerdict,
    Feasibility,
    InfeasibleTaskError,
    PrologUnavailableError,
    Reasoner,
    render_chain,
)
