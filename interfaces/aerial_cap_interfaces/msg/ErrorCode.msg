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
int32 MOTION_PLAN_INVALIDATED_BY_ENVIRONMENT_CHANGE=-13  # a scene change put an obstacle on the rest of the motion
# scene changes (apply_scene, collision_object, point clouds): refused, the scene unchanged
int32 INVALID_OBJECT=-20     # empty id, unknown operation, no shapes on ADD / APPEND, shapes on REMOVE / MOVE
int32 UNKNOWN_OBJECT=-21     # REMOVE / MOVE of an id the scene does not hold
int32 INVALID_POSE=-22       # NaN / inf position or orientation, a zero quaternion
int32 INVALID_SHAPE=-23      # a primitive's dimensions (count, NaN, <= 0), an unknown primitive type, a plane's normal
int32 INVALID_MESH=-24       # empty, indices out of range, NaN vertices, degenerate (no area)
int32 ROBOT_IN_COLLISION=-25 # the change would put the robot, at its current state, inside an object
int32 UNKNOWN_FRAME=-26      # a header.frame_id the scene does not know
int32 INVALID_INSPECTION=-27 # the inspection surface removed, a second one, or not a plane / cylinder
int32 INVALID_CLOUD=-28      # a point cloud refused (too many points, missing x/y/z fields, unknown frame)

int32 val
