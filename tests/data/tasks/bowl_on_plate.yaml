# Our task format (control/tasks/loader.py); bowl_on_plate.toml is the same task in TOML.
name: bowl_on_plate
language: put the black bowl on the plate
fixtures:
  kitchen_table: kitchen_table
objects:
  akita_black_bowl_1: akita_black_bowl
  plate_1: plate
objects_of_interest: [akita_black_bowl_1, plate_1]
regions:
  akita_black_bowl_init_region:
    target: kitchen_table
    ranges: [[-0.025, -0.025, 0.025, 0.025]]
    yaw: [[0.0, 0.0]]
  plate_init_region:
    target: kitchen_table
    ranges: [[-0.025, 0.225, 0.025, 0.275]]
    yaw: [[-0.5, 0.5]]
init:
  - On(akita_black_bowl_1, kitchen_table_akita_black_bowl_init_region)
  - on( plate_1 ,kitchen_table_plate_init_region )
goal:
  - On(akita_black_bowl_1, plate_1)
