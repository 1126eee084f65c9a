# BUDS on the five-step kitchen task (stove on, pot on stove, butter in pot, pot to the serving area, stove off): the
# dissertation's settings for its Kitchen task. Discovery writes <episode>.skills-<run id>.mcap beside each episode.
#   reel discover DEMOS --config learn/configs/buds_kitchen.yaml
data:
  episodes: demos
  where: "outcome = 'success'"
  control_hz: 20.0
discovery:  # learn/skills/config.py
  features: lowdim
  obs_keys: [gripper, ee_pos, objects_rel]
  segmenter: agglomerative
  leaf: 10
  min_length: 35
  max_skills: 8
  skills: 0
  short_skill: 35
  gamma: 0.0
  seed: 0
