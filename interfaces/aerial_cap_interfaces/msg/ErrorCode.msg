# Outcome of a plan or an execution (in the spirit of moveit_msgs/MoveItErrorCodes): val is one of the constants.
int32 SUCCESS=1
# planning
int32 PLANNING_FAILED=-1     # the search ended without a path (iteration budget, or interrupted by shutdown)
int32 INVALID_GOAL=-2        # goal: frame, NaN/inf, outside the workspace, off the surface, in collision, no rest
int32 INVALID_START=-3       # start: the given start pose, or the current state, is not a valid start
int32 NO_STATE=-4            # no current state (no odom / joint_states yet, or older than state_timeout)
int32 TIMED_OUT=-5           # planning: time_limit reached without a path; execution: no progress in time
int32 BUSY=-6                # another request is being served (not queued: send it again later)
int32 INTERNAL_ERROR=-7      # an unexpected error in the node (the node goes on serving)
int32 INVALID_REQUEST=-8     # a request field other than goal / start is out of range (tolerance, time_limit, ...)
# execution
int32 INVALID_TRAJECTORY=-9  # the controller refused the trajectory (format, times, far from the current tip)
int32 CANCELED=-10           # canceled: the robot was brought to rest holding the tip where it was
int32 ABORTED=-11            # execution ended early (the reference was replaced, the state went stale, ...)
int32 CONTROLLER_LOST=-12    # the controller's action server went away during execution (crash, restart)

int32 val
