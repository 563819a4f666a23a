"""Evaluation: methods from checkpoints, trials on held-out seeds, failure attribution, videos."""

from buds.evaluation.evaluate import EvalConfig, TrialResult, run, run_trial, summarize
from buds.evaluation.failures import LABELS, attribute_failure
from buds.evaluation.methods import METHODS, MODEL_PARTS, Method, load_method
from buds.evaluation.seeds import EVAL_SEED_BASE, TRAIN_SEED_LIMIT, check_train_seed, eval_seed, eval_seeds

__all__ = [
    "EVAL_SEED_BASE",
    "LABELS",
    "METHODS",
    "MODEL_PARTS",
    "TRAIN_SEED_LIMIT",
    "EvalConfig",
    "Method",
    "TrialResult",
    "attribute_failure",
    "check_train_seed",
    "eval_seed",
    "eval_seeds",
    "load_method",
    "run",
    "run_trial",
    "summarize",
]
