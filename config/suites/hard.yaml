# The hard-scene suite (docs/scenarios.md): scenes written from scratch as a user would, kept whatever the
# planner makes of them. `aerial-cap benchmark --suite hard --runs 20 --out out/suite` runs them all.
description: narrow passages, clutter, traps, a vertical wall, a large plant, a storage tank, an inside corner and an inclined pipe
scenarios: [two_rooms, window_slot, pipe_rack, pipe_mesh_valve, trap_start, vertical_wall, maze, forest, large_plant,
            storage_tank, inside_corner, tilted_pipe]
