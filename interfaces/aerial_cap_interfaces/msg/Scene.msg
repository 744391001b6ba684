# The live planning scene (planner_node, latched on `scene`, and get_scene's answer): every object, operation ADD.
std_msgs/Header header
uint64 version                            # incremented by every applied change (0: the scenario YAML's scene)
string scenario                           # the scenario the scene was seeded from
CollisionObject[] objects
