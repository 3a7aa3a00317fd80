"""Lightning callbacks: environment collection each epoch, the per-epoch progress line, the final evaluation."""

from jedi.callbacks.collector import EnvCollector, find_collector
from jedi.callbacks.evaluation import FinalEvaluation, run_evaluation
from jedi.callbacks.progress import ProgressLine

__all__ = ["EnvCollector", "FinalEvaluation", "ProgressLine", "find_collector", "run_evaluation"]
