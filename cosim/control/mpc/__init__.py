"""The paper's LTV MPC: the cvxpy problem (:mod:`.problem`), the model over the horizon (:mod:`.horizon`), the
condensing (:mod:`.condensing`), the terminal cost (:mod:`.terminal`) and the controller that solves it each step
(:mod:`.controller`)."""

from sprayer_cosim.cosim.control.mpc.condensing import held_increments
from sprayer_cosim.cosim.control.mpc.controller import LTVMPC
from sprayer_cosim.cosim.control.mpc.horizon import Stages
from sprayer_cosim.cosim.control.mpc.problem import OK_STATUSES, condensed_problem, output_weights, structure_key
from sprayer_cosim.cosim.control.mpc.terminal import dare_doubling
from sprayer_cosim.cosim.control.protocol import Plan

__all__ = [
    "LTVMPC",
    "OK_STATUSES",
    "Plan",
    "Stages",
    "condensed_problem",
    "dare_doubling",
    "held_increments",
    "output_weights",
    "structure_key",
]
