"""The procedural sample performers: shadow-boxing, kickboxing and running takes with ground-truth labels.

:func:`generate_take` authors a take for one performer (``energetic`` kickboxer, ``tired``
boxer, ``runner``) from a seed and returns the clip (metres, Y up) and its label segments, the
answer sheet the analysis is measured against. The generator never imports
``usdfight.analysis`` and the analysis never reads the labels.
"""

from __future__ import annotations

from usdfight.synth.body import sample_skeleton
from usdfight.synth.take import PERFORMERS, TAKE_SUFFIXES, generate_take, write_labels

__all__ = ["PERFORMERS", "TAKE_SUFFIXES", "generate_take", "sample_skeleton", "write_labels"]
