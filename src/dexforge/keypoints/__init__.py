"""IKER: keypoint proposal and tracking, overlay rendering, keypoint/pose programs, keypoint reward and task.

Modules (one idea each): ``camera`` (overlay camera, projection), ``proposal`` (keypoints from geometry),
``tracking`` (``[N, K, 3]`` through the batched sim), ``overlay`` (numbered image), ``grammar`` (relation
grammar), ``writer`` / ``planner`` / ``responders`` (the offline expert), ``programs`` (ask, sandbox,
validate, re-ask), ``pose`` (pose-baseline helpers), ``reward`` (named terms), ``task`` (the VecTask).
"""
