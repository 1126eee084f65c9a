"""ORION: a plan of Open-world Object Graphs built from one RGB-D video (what moved, what touched what, when).

``keyframes`` cuts the video where the tracked keypoints' motion changes. The plan is built here and
executed in ``control.imitation``.
"""
