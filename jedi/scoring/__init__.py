"""Atari100k scoring: HNS, the Agent/Human-Optimal split, Sym-HNS and rliable-style aggregates.

Import-light on purpose: numpy only (no torch, no Lightning), so `jedi report` starts fast.
"""

from jedi.scoring.hns import hns
from jedi.scoring.improvement import probability_of_improvement
from jedi.scoring.io import ScoreFileError, group_runs, load_baselines, read_run_dirs, read_score_file
from jedi.scoring.profiles import performance_profile
from jedi.scoring.scores import MethodScores
from jedi.scoring.subsets import Split, derive_split
from jedi.scoring.summary import IncompleteScoresError, summarize, summarize_all

__all__ = [
    "IncompleteScoresError",
    "MethodScores",
    "ScoreFileError",
    "Split",
    "derive_split",
    "group_runs",
    "hns",
    "load_baselines",
    "performance_profile",
    "probability_of_improvement",
    "read_run_dirs",
    "read_score_file",
    "summarize",
    "summarize_all",
]
