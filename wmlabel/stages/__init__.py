"""Stage runners: each stage's load → check → run → write → report for one input, written once.

The single-stage commands (``wmlabel ingest``, ``retarget``, ``smooth``, ``annotate``, ``scene
infer``) and the pipeline (``wmlabel run``) both call these, so for the same input and parameters
they write the same Parquet files (data and metadata, with the provenance written inside the stage)
and the same reports, ``<out>/_reports/<clip>.<stage>.json``.

| module | stage |
|---|---|
| ``ingest`` | source file → human_motion |
| ``retarget`` | source file → robot_motion (ingest + retarget) |
| ``smooth`` | robot_motion → smoothed robot_motion |
| ``annotate`` | robot_motion + scene (given or inferred) → labels |
| ``scene_infer`` | robot_motion → scene file |
| ``quality`` | labels files → label statistics (``wmlabel info``) |
| ``batch`` | checks before a batch (``--out`` in the inputs, clip-id collisions), one-line failure text |
| ``output`` | output folder checks, report files, write failures as one line |
"""
