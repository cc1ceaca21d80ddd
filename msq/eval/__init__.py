"""Measuring quality: a small contrastive text-motion evaluator trained here (the HumanML3D
evaluator's weights are not available) and the metrics computed with it."""

from msq.eval.evaluator import Evaluator
from msq.eval.model import EvaluatorConfig, TextMotionEvaluator

__all__ = ["Evaluator", "EvaluatorConfig", "TextMotionEvaluator"]
