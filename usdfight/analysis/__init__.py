"""Capture analysis: foot contacts, segmentation, classification, pose clustering, the action
graph and the offense/defense table (paper sections 3 and 5.4).

Modules: :mod:`~usdfight.analysis.joints` (role joints by name, ``--joint-map`` files),
:mod:`~usdfight.analysis.contacts` (foot contacts), :mod:`~usdfight.analysis.bodyframe`
(heading and body-frame poses), :mod:`~usdfight.analysis.segment` (cuts at double-support
centres), :mod:`~usdfight.analysis.classify` (kind, label, height, direction and figures),
:mod:`~usdfight.analysis.graph` (pose nodes, strongly connected repair),
:mod:`~usdfight.analysis.counters` (matching, kinematic replay, :class:`CounterTable`) and
:mod:`~usdfight.analysis.library` (:func:`build_library`, the whole of ``usdfight ingest``
short of file I/O). None of them reads labels or imports :mod:`usdfight.synth`.
"""
