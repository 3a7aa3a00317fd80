"""Lightning callbacks: environment collection each epoch, world-model diagnostics, the progress line, the final evaluation."""

from jedi.callbacks.collector import EnvCollector, find_collector
from jedi.callbacks.diagnostics import WorldModelDiagnostics
from jedi.callbacks.evaluation import FinalEvaluation, run_evaluation
from jedi.callbacks.progress import ProgressLine

__all__ = ["EnvCollector", "FinalEvaluation", "ProgressLine", "find_collector", "run_evaluation",
           "WorldModelDiagnostics"]
