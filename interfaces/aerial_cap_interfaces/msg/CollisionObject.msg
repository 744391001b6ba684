# One change of the live planning scene (planner_node), in the spirit of moveit_msgs/CollisionObject.
# ADD puts the object in the scene (replacing one with the same id); REMOVE takes it out; APPEND adds the given
# shapes to an existing object (to a new one: ADD); MOVE sets the pose of an existing object (no shapes).
uint8 ADD=0
uint8 REMOVE=1
uint8 APPEND=2
uint8 MOVE=3
# shape_msgs/SolidPrimitive has no capsule: this type value is one, dimensions [height, radius] as CYLINDER's.
uint8 CAPSULE=100

std_msgs/Header header                    # frame_id: `world` (empty: world)
string id                                 # the object's name (obstacles are `id`, or `id/k` for several shapes)
uint8 operation
geometry_msgs/Pose pose                   # the object's pose in header.frame_id
shape_msgs/SolidPrimitive[] primitives    # BOX, SPHERE, CYLINDER, CAPSULE
geometry_msgs/Pose[] primitive_poses      # one per primitive, in the object's frame (missing: the identity)
shape_msgs/Mesh[] meshes
geometry_msgs/Pose[] mesh_poses           # one per mesh, in the object's frame (missing: the identity)
shape_msgs/Plane[] planes                 # the solid half-space a x + b y + c z + d <= 0, in the object's frame
bool inspection                           # the object is the inspection surface (a plane or a cylinder)
float64 voxel_size                        # > 0: the object also holds an OcTree of `voxels` (a point cloud's)
geometry_msgs/Point[] voxels              # centres of the occupied voxels (side voxel_size), in the object's frame
