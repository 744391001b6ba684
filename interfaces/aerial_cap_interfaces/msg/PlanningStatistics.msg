# The planner's statistics of one request (the columns of the paper's Table I and the search's counters).
float64 planning_time        # s, the search (Algorithm 1), wall clock
float64 shortcut_time        # s, control-aware shortcutting after a success
float64 core_time            # s, search + shortcutting, wall clock of the search thread
int64 iterations
int64 accepted_nodes
int64 rejected_nodes
int64 partial_extensions     # accepted up to shortly before a violation
float64 trajectory_time      # s of motion until the tip rests at the goal (0 on failure)
float64 path_length          # m, desired tip path (0 on failure)
# share of the search time spent in
float64 time_share_steering
float64 time_share_collision
float64 time_share_neighbor
float64 time_share_path
float64 time_share_guide       # the geometric lead (core/planning/guide.py), 0 with guide off
float64 closest_goal_distance  # m, NaN before the first extension
string rejections              # violation=count, comma separated
string enlargements            # flexible task: +components@iteration, semicolon separated
int64 shortcut_attempts
int64 shortcut_accepted
float64 clearance              # m, the safety margin the plan keeps from every obstacle
float64 min_clearance          # m, smallest obstacle distance of a robot shape along the plan (NaN on failure)
float64 settle_time            # s from the tip's arrival until the whole robot rests (NaN: not within the limit)
float64 final_speed            # largest generalized velocity at the plan's end, m/s or rad/s (NaN on failure)
uint64 scene_version          # the live scene's version the plan was made (and checked) in
